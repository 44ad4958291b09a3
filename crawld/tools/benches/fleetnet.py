"""The processes of `crawld bench fleet`: crawld-routers, robots (a real `crawld run` with a
real `crawld bridge mujoco --realtime`), bare echo peers, and their zenoh configs, all on
127.0.0.1 with free ports. `Procs` stops every process it started (SIGTERM, then SIGKILL),
error or not; each one's output goes to a log file in the run's directory."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from crawld.link.zsession import free_port, open_session, query_json
from crawld.tools import children

ROOT = Path(__file__).resolve().parents[3]
ROUTER = ROOT / "deploy" / "crawld-router"
ECHO_ROBOT = "echo"  # the bare echo serves crawl/echo/cmd/speed, beside crawl/R/cmd/speed
# As the tests run robots on a shared box: no SCHED_FIFO or mlockall asked for (16 processes
# at real-time priority would starve everything else), and a bridge may be late by up to 1 s
# before its daemon calls it lost (the default 100 ms faults robots on a loaded 2-core box).
COMMON = ("--set", "loop.rt_priority=0", "--set", "loop.mlockall=false",
          "--set", "daemon.bridge_timeout_ms=1000")
SHIPPED_ENDPOINTS = ("tcp/0.0.0.0:7447", "tcp/127.0.0.1:7447", "tcp/robot-host:7447")


def ep() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def cpu_s(pid: int) -> float:
    """utime + stime of a process so far, seconds (/proc/PID/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Procs:
    """Every process of a run; stop_all() ends them all, in reverse order of start."""

    def __init__(self, tmp: Path):
        self.tmp, self.started = tmp, []

    def start(self, name: str, cmd: list[str], env=None) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                             env={**os.environ, **(env or {})}, start_new_session=True)
        log.close()
        p.name = name
        self.started.append(p)
        return p

    def crawld(self, name: str, *args: str) -> subprocess.Popen:
        return self.start(name, [sys.executable, "-m", "crawld", *args])

    def check(self) -> None:
        """Fail with the log of any process that has ended on its own."""
        for p in self.started:
            if p.poll() is not None:
                tail = (self.tmp / f"{p.name}.log").read_text()[-2000:]
                raise RuntimeError(f"{p.name} exited {p.returncode}:\n{tail}")

    def stop_all(self) -> None:
        children.stop(reversed(self.started), timeout=15)


def router(procs: Procs, name: str, config: Path, timeout: float = 30.0) -> subprocess.Popen:
    """A crawld-router on config, returned once it has told its NOTIFY_SOCKET READY=1."""
    path = str(procs.tmp / f"{name}.notify")
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(path)
        sock.settimeout(0.2)
        p = procs.start(name, [sys.executable, str(ROUTER), "--config", str(config)],
                        env={"NOTIFY_SOCKET": path})
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            procs.check()
            try:
                if sock.recv(4096) == b"READY=1":
                    return p
            except TimeoutError:
                pass
    raise RuntimeError(f"{name}: no READY=1 within {timeout:g} s")


def router_config(path: Path, listen: str, connect: str | None = None) -> Path:
    """A plain router: no authentication or access control, no scouting, optionally linked."""
    path.write_text(json.dumps({
        "mode": "router", "listen": {"endpoints": [listen]},
        "connect": {"endpoints": [connect] if connect else []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}))
    return path


def client_config(path: Path, router_ep: str) -> Path:
    """A client of one router, as the shipped daemon/bridge/operator json5 (no credentials)."""
    path.write_text(json.dumps({
        "mode": "client",
        "connect": {"endpoints": [router_ep], "timeout_ms": -1, "exit_on_failure": False},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}))
    return path


def lab(tmp: Path, robots: list[str], operator: str) -> Path:
    """`crawld acl` for the robots, the echo and one `*` operator, pointed at a free port:
    the directory of router.json5, daemon-R.json5, bridge-R.json5, OPERATOR.json5."""
    out = tmp / "lab"
    r = subprocess.run([sys.executable, "-m", "crawld", "acl", "--robots",
                        ",".join([*robots, ECHO_ROBOT]), "--operator", f"{operator}=*",
                        "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"crawld acl: {r.stderr}")
    point_at(out, ep())
    return out


def point_at(zdir: Path, endpoint: str) -> str:
    """Every json5 file in zdir with the shipped endpoints (router listener, clients' connect)
    rewritten to endpoint (tcp/127.0.0.1:PORT); returns it."""
    for f in Path(zdir).glob("*.json5"):
        text = f.read_text()
        for shipped in SHIPPED_ENDPOINTS:
            text = text.replace(shipped, endpoint)
        f.write_text(text)
    return endpoint


def robot(procs: Procs, name: str, daemon_conf: Path | None = None,
          bridge_conf: Path | None = None, rate_hz: float | None = None) -> str:
    """A real robot pair: `crawld bridge mujoco --realtime` and `crawld run --bridge sim`,
    at the configured control rate or rate_hz (the daemon's loop and the bridge's period).
    With configs: both clients of a router (as the units run them). Without: peers, the
    daemon listening on the endpoint returned (the operator connects there)."""
    rate = () if rate_hz is None else ("--set", f"loop.rate_hz={rate_hz:g}",
                                       "--set", f"sim.control_hz={rate_hz:g}")
    if daemon_conf is None:
        d_ep, b_ep = ep(), ep()
        dz = ("--listen", d_ep, "--connect", b_ep)
        bz = ("--listen", b_ep, "--connect", d_ep)
    else:
        d_ep = ""
        client = ("--set", "zenoh.listen=[]", "--set", "zenoh.connect=[]",
                  "--set", "zenoh.bridge_listen=[]")
        dz = (*client, "--set", f"zenoh.config_file={daemon_conf}")
        bz = (*client, "--set", f"zenoh.config_file={bridge_conf}")
    procs.crawld(f"bridge-{name}", "bridge", "mujoco", "--realtime", "--robot", name, *COMMON,
                 *rate, *bz)
    procs.crawld(f"daemon-{name}", "run", "--bridge", "sim", "--robot", name, *COMMON, *rate,
                 *dz)
    return d_ep


def echo(procs: Procs, listen: str = "", conf: Path | None = None) -> None:
    args = ["--listen", listen] if listen else ["--config", str(conf)]
    procs.start("echo", [sys.executable, "-m", "crawld.tools.benches.fleetnet", *args])


def echo_main(argv: list[str]) -> None:
    """The baseline: a queryable on crawl/echo/cmd/speed that answers every query with its
    payload in a reply like the daemon's; same session as the daemon's, nothing else."""
    listen = argv[1] if argv[0] == "--listen" else ""
    s = open_session([listen] if listen else [], (), "" if listen else argv[1])

    def on_query(q):
        raw = q.payload.to_string() if q.payload is not None else ""
        q.reply(q.key_expr, '{"ok": true, "speed": ' + raw + "}")

    s.declare_queryable(f"crawl/{ECHO_ROBOT}/cmd/speed", on_query)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
    signal.sigwait({signal.SIGTERM, signal.SIGINT})
    s.close()


def crawling(session, robots: list[str], procs: Procs, timeout: float = 120.0) -> None:
    """Until every robot's daemon has its bridge's samples and has accepted `start` (what
    `crawld ctl --wait S start` does), failing with a log if a process dies meanwhile."""
    deadline = time.monotonic() + timeout
    for name in robots:
        while True:
            procs.check()
            if time.monotonic() > deadline:
                raise RuntimeError(f"robot {name} not crawling within {timeout:g} s")
            st = query_json(session, f"crawl/{name}/status", None, 1.0)
            if st and st[0] and st[1].get("bridge", {}).get("connected"):
                res = query_json(session, f"crawl/{name}/cmd/mode", "start", 1.0)
                if res and res[0]:
                    break
            threading.Event().wait(0.1)


if __name__ == "__main__":
    echo_main(sys.argv[1:])
