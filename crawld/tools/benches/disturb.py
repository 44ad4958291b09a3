"""What disturbs a realtime process from outside its own code, read from /proc per window: the
hypervisor's steal (the vCPUs runnable but not run), the process's page faults, and how often
its SCHED_FIFO thread (the control loop) was switched out involuntarily. `crawld bench soak`
takes one `Counters` per sample period and names a cause for each window with overruns.

A vCPU the host takes away stalls a SCHED_FIFO thread however it is set up; the guest sees
that time as steal (/proc/stat, field 8). A major page fault waits on the disk; mlockall
(loop.mlockall) leaves none after start-up."""

from __future__ import annotations

import os

TICK_MS = 1000.0 / os.sysconf("SC_CLK_TCK")
SCHED_FIFO = 1


def _steal_ms() -> float:
    with open("/proc/stat") as f:
        return int(f.readline().split()[8]) * TICK_MS  # "cpu  user nice sys idle iowait irq softirq steal"


def _stat_fields(path: str) -> list[str]:
    with open(path) as f:
        s = f.read()
    return s[s.rindex(")") + 2:].split()  # after "pid (comm) ": field 3 is index 0


def _fifo_switches(pid: int) -> int | None:
    """Involuntary context switches of the process's SCHED_FIFO threads (the loop), or None."""
    total, found = 0, False
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return None
    for tid in tasks:
        try:
            if int(_stat_fields(f"/proc/{pid}/task/{tid}/stat")[38]) != SCHED_FIFO:  # field 41
                continue
            with open(f"/proc/{pid}/task/{tid}/status") as f:
                for line in f:
                    if line.startswith("nonvoluntary_ctxt_switches:"):
                        total, found = total + int(line.split()[1]), True
        except (OSError, ValueError, IndexError):
            continue
    return total if found else None


class Counters:
    """Cumulative counters of one process and the host; `window()` returns their change since
    the last call."""

    def __init__(self, pid: int):
        self.pid = pid
        self._last = self._read()

    def _read(self) -> dict:
        out = {"steal_ms": _steal_ms(), "minflt": None, "majflt": None,
               "loop_nvcsw": _fifo_switches(self.pid)}
        try:
            f = _stat_fields(f"/proc/{self.pid}/stat")
            out["minflt"], out["majflt"] = int(f[7]), int(f[9])  # fields 10 and 12
        except (OSError, ValueError, IndexError):
            pass
        return out

    def window(self) -> dict:
        now = self._read()
        d = {k: (None if now[k] is None or self._last[k] is None else now[k] - self._last[k])
             for k in now}
        d["steal_ms"] = None if d["steal_ms"] is None else round(d["steal_ms"], 1)
        self._last = now
        return d


def attribute(windows: list[dict], period_ms: float) -> dict:
    """Name a cause for each window with overruns (rows: t_s, overruns_new, steal_ms, majflt,
    loop_nvcsw). Steal is the cause when the window's steal exceeds the median of the windows
    without overruns by at least one control period per overrun: the vCPU was away for longer
    than the loop may be late. Major faults are named next; what is left stays unexplained."""
    quiet = sorted(w["steal_ms"] for w in windows if not w["overruns_new"] and w["steal_ms"] is not None)
    base = quiet[len(quiet) // 2] if quiet else 0.0
    rows, unexplained = [], 0
    for w in windows:
        n = w["overruns_new"]
        if not n:
            continue
        excess = (w["steal_ms"] or 0.0) - base
        if excess >= period_ms * n:
            cause = f"hypervisor steal {excess:.0f} ms above the quiet windows' median"
        elif w.get("majflt"):
            cause = f"{w['majflt']} major page faults"
        else:
            cause, unexplained = "unexplained", unexplained + n
        rows.append({"t_s": w["t_s"], "overruns": n, "steal_ms": w["steal_ms"],
                     "majflt": w.get("majflt"), "loop_nvcsw": w.get("loop_nvcsw"), "cause": cause})
    return {"quiet_steal_ms_median": base, "windows": rows, "unexplained_overruns": unexplained}
