"""Optional real-time set-up of the control thread, each step only when configured and only as
far as the OS grants it, summed up in one log line. Nothing here raises on a refusal."""

from __future__ import annotations

import contextlib
import ctypes
import errno
import gc
import os
import sys
import threading

_MCL_CURRENT = 1
_MCL_FUTURE = 2
_MCL_ONFAULT = 4  # Linux ≥ 4.4


def _why(err: OSError) -> str:
    return errno.errorcode.get(err.errno, str(err.errno)) if err.errno else str(err)


def _fifo(priority: int) -> str:
    # pid 0 is the calling thread on Linux: only the loop thread becomes real-time.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as e:
        return f"SCHED_FIFO {priority} refused ({_why(e)})"
    except AttributeError:
        return f"SCHED_FIFO {priority} refused (not supported here)"
    return f"SCHED_FIFO {priority} granted"


def _pin(cpu: int) -> str:
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as e:
        return f"cpu {cpu} pin refused ({_why(e)})"
    except AttributeError:
        return f"cpu {cpu} pin refused (not supported here)"
    return f"cpu {cpu} pinned"


def _mlockall() -> str:
    # On fault: a page is locked once touched, never paged out after. Without MCL_ONFAULT
    # mlockall makes every mapping resident at once: the daemon's RSS went 245 MB → 2.9 GB
    # (all of libllvmlite, zenoh's and Rerun's libraries, each thread's 64 MB malloc arena),
    # more than a NAO V5 has. What the loop touches every tick is resident before it starts.
    try:
        libc = ctypes.CDLL(None, use_errno=True)  # the process image: libc included
        rc = libc.mlockall(_MCL_CURRENT | _MCL_FUTURE | _MCL_ONFAULT)
    except (OSError, AttributeError):
        return "mlockall refused (no libc)"
    if rc != 0:
        err = ctypes.get_errno()
        why = errno.errorcode.get(err, err)
        return f"mlockall refused ({why}{': kernel without MCL_ONFAULT' if why == 'EINVAL' else ''})"
    return "mlockall granted (on fault)"


def _helpers_fifo(priority: int) -> str:
    """Every other thread of the process (zenoh's, Rerun's, ours) to SCHED_FIFO `priority`;
    threads they start later inherit it."""
    me, moved, refused = threading.get_native_id(), 0, ""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return "helpers SCHED_OTHER (no /proc/self/task)"
    for tid in tids:
        if tid == me:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            moved += 1
        except ProcessLookupError:
            continue  # ended meanwhile
        except OSError as e:
            refused = _why(e)
    if refused:
        return f"helpers SCHED_FIFO {priority} refused ({refused}, {moved} moved)"
    return f"{moved} helper threads SCHED_FIFO {priority}"


def helper_priority(loop_cfg) -> int:
    """The helper threads' SCHED_FIFO priority, 0 for SCHED_OTHER: never real-time while the
    loop itself is not (rt_priority 0), which would put them above it."""
    return loop_cfg.helper_rt_priority if loop_cfg.rt_priority > 0 else 0


def realtime_setup(loop_cfg) -> str:
    """Apply `loop_cfg` (a config.LoopConfig) to the calling thread/process; call it from the
    loop thread. Returns one line, e.g. "realtime: SCHED_FIFO 50 granted, cpu 1 pinned,
    mlockall refused (ENOMEM), gc frozen in the loop"."""
    parts = []
    parts.append(_fifo(loop_cfg.rt_priority) if loop_cfg.rt_priority > 0 else "SCHED_OTHER (rt_priority 0)")
    if helper_priority(loop_cfg) > 0:  # only below a loop that got its own (never above it)
        fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
        parts.append(_helpers_fifo(loop_cfg.helper_rt_priority) if fifo
                     else "helpers SCHED_OTHER (the loop is not SCHED_FIFO)")
    if loop_cfg.cpu >= 0:
        parts.append(_pin(loop_cfg.cpu))
    if loop_cfg.mlockall:
        parts.append(_mlockall())
    parts.append("gc frozen in the loop" if loop_cfg.gc_freeze else "gc left on")
    # Other Python threads (zenoh callbacks, state, telemetry) hold the GIL for up to the
    # switch interval before the waiting loop thread gets it back.
    sys.setswitchinterval(loop_cfg.gil_switch_us / 1e6)
    parts.append(f"GIL switch {loop_cfg.gil_switch_us:g} µs")
    return "realtime: " + ", ".join(parts)


def leave_realtime(helper_priority: int = 0) -> None:
    """Back to SCHED_OTHER (or the helpers' SCHED_FIFO helper_priority, loop.helper_rt_priority)
    and all CPUs for the calling thread. Threads inherit the policy and affinity of the thread
    that starts them, so a helper thread started by the loop thread after realtime_setup calls
    this first (lowering one's own priority is always allowed)."""
    try:
        # (FIFO only if inherited from a FIFO loop: never above a loop that was refused it)
        if helper_priority > 0 and os.sched_getscheduler(0) == os.SCHED_FIFO:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(helper_priority))
        else:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except (OSError, AttributeError):
        pass


class GcGuard:
    """Handle of `gc_guard`: `collect()` runs a full collection at a moment the caller knows is
    safe (a mode change, not a tick) and freezes the survivors again."""

    def __init__(self, active: bool):
        self.active = active
        self.collections = 0

    def collect(self) -> int:
        if not self.active:
            return 0
        found = gc.collect()
        gc.freeze()
        self.collections += 1
        return found


@contextlib.contextmanager
def gc_guard(enabled: bool = True):
    """Keep the cyclic garbage collector out of the loop: collect once, move every live object
    to the permanent generation (gc.freeze) and disable automatic collection until exit.
    Reference counting still frees acyclic garbage; cycles wait for `guard.collect()`."""
    guard = GcGuard(enabled)
    if not enabled:
        yield guard
        return
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield guard
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()
