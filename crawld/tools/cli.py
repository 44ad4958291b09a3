"""`crawld` command line: the contract of DESIGN.md. Each command lives in its own module and is
imported only when used, so `crawld ctl` stays quick and never loads PyBullet."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys

from crawld import config as cfgmod

# command → "module:function"; the function takes (args, cfg) and returns an exit code.
TARGETS = {
    "sim": "crawld.tools.simrun:main",
    "run": "crawld.daemon.run:main",
    "bridge.sim": "bridges.sim.bridge:main",
    "bridge.mujoco": "bridges.sim.bridge:main",
    "bridge.naoqi": "bridges.naoqi.bridge:main",
    "bridge.lola": "bridges.lola.bridge:main",
    "virtual-lola": "bridges.lola.virtual:main",
    "ctl": "crawld.tools.ctl:main",
    "ros2": "crawld.ros2.gateway:main",
    "view": "crawld.tools.view:main",
    "acl": "crawld.tools.acl:main",
    "cpg": "crawld.tools.cpgtool:main",
    "report": "crawld.telemetry.report:main",
    "sweep": "crawld.tools.sweep:main",
    "tune": "crawld.tools.tune.command:main",
    "compare": "crawld.tools.compare:main",
    "bench.cpg": "crawld.tools.benches.cpg:main",
    "bench.fleet": "crawld.tools.benches.fleet:main",
    "bench.loop": "crawld.tools.benches.loop:main",
    "bench.memory": "crawld.tools.benches.memory:main",
    "bench.latency": "crawld.tools.benches.latency:main",
    "bench.lola": "crawld.tools.benches.lola:main",
    "bench.sim": "crawld.tools.benches.sim:main",
    "bench.soak": "crawld.tools.benches.soak:main",
    "bench.tick": "crawld.tools.benches.tick:main",
}

ENGINES = ("pybullet", "mujoco")
TRANSPORTS = ("tcp", "unixsock")  # crawld.link.zsession's, not imported here: zenoh loads slowly
LINKS = ("zenoh", "inproc")  # crawld.tools.simrun's


def _common(p: argparse.ArgumentParser, model: bool = True) -> None:
    p.add_argument("--config", metavar="F", help="TOML config file")
    p.add_argument("--set", metavar="K=V", action="append", default=[],
                   help="override section.key=value (repeatable)")
    if model:  # compare names its robots in --models: a --model there was silently ignored
        p.add_argument("--model", metavar="NAME",
                       help="robot model (nao, icub): shorthand for --set robot.model=NAME")


def _sets(args) -> list[str]:
    """--set, with --model NAME as robot.model=NAME before them (an explicit --set wins).
    main() stores it back in args.set, so what passes --set on (crawld sim to its bridge
    process, sweep to its runs) passes the model too."""
    model = getattr(args, "model", None)
    return ([f"robot.model={model}"] if model else []) + list(getattr(args, "set", []))


def _endpoints(p: argparse.ArgumentParser, robot: bool = True) -> None:
    if robot:
        p.add_argument("--robot", metavar="R", help="robot name (keys crawl/R/...)")
    p.add_argument("--listen", metavar="EP", action="append", help="zenoh listen endpoint")
    p.add_argument("--connect", metavar="EP", action="append", help="zenoh connect endpoint")


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {n}")
    return n


def _yaw_rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected °/s in [-90, 90], got {text!r}") from None
    if not -90.0 <= v <= 90.0:  # NaN fails too
        raise argparse.ArgumentTypeError(f"expected °/s in [-90, 90], got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="crawld", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("sim", help="simulated NAO + daemon in one command (the main job)")
    _common(p)
    p.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--speed", type=float)
    p.add_argument("--turn", type=float)
    p.add_argument("--vx", type=float, help="forward speed set-point, m/s (cmd/vel)")
    p.add_argument("--wz", type=float, help="yaw-rate set-point, rad/s, CCW + (cmd/vel)")
    p.add_argument("--gait")
    p.add_argument("--seed", type=int)
    p.add_argument("--realtime", action="store_true", help="wall-clock paced (default lockstep)")
    p.add_argument("--transport", choices=TRANSPORTS, default="tcp",
                   help="daemon ↔ bridge link: tcp/127.0.0.1 or unixsock-stream/ sockets")
    p.add_argument("--link", choices=LINKS, default="zenoh",
                   help="zenoh: the bridge a child process (the deployed path); inproc: the "
                        "bridge in this process, same messages, lockstep at the engine's speed")
    p.add_argument("--rerun", metavar="SPEC", help="off|spawn|serve|connect=URL|save=FILE.rrd")
    p.add_argument("--json", action="store_true", help="last stdout line is the JSON summary")
    p.add_argument("--checkpoints", type=float, metavar="S",
                   help="also summarize the first S, 2S, ... s (the summary's checkpoints)")

    p = sub.add_parser("run", help="the control daemon")
    _common(p)
    _endpoints(p)
    p.add_argument("--bridge", choices=["sim", "naoqi", "lola"], default="sim")
    p.add_argument("--lockstep", action="store_true", help="tick on each sensor sample (sim)")
    p.add_argument("--rerun", metavar="SPEC")

    p = sub.add_parser("bridge", help="robot-side bridge process")
    bsub = p.add_subparsers(dest="bridge_kind", required=True)
    for kind, what in (("sim", "PyBullet NAO"), ("mujoco", "MuJoCo NAO (same protocol)")):
        b = bsub.add_parser(kind, help=what)
        _common(b)
        _endpoints(b)
        mode = b.add_mutually_exclusive_group()
        mode.add_argument("--realtime", action="store_true", help="wall-clock paced (default)")
        mode.add_argument("--lockstep", action="store_true", help="one period per command")
        b.add_argument("--gui", action="store_true", help="PyBullet GUI (needs a display)")
        b.add_argument("--seed", type=int)
    b = bsub.add_parser("naoqi", help="real NAO through libqi")
    _common(b)
    _endpoints(b)
    b.add_argument("--url", help="NAOqi endpoint, e.g. tcp://nao.local:9559")
    b.add_argument("--backend", choices=["auto", "almotion", "dcm"])
    b = bsub.add_parser("lola", help="NAO V6 through LoLA (83 Hz, Unix socket)")
    _common(b)
    _endpoints(b)
    b.add_argument("--socket", metavar="PATH", help="LoLA's socket (default lola.socket)")

    p = sub.add_parser("virtual-lola", help="a stand-in NAO V6 LoLA socket, for tests")
    p.add_argument("--socket", metavar="PATH", required=True)
    p.add_argument("--record", metavar="FILE.jsonl", help="append every reply received")
    for flag, what in (("--garbage-at", "send bytes that are not MessagePack as frame N"),
                       ("--short-at", "send a frame with a short Position array as frame N"),
                       ("--drop-at", "close the connection at frame N")):
        p.add_argument(flag, metavar="N", type=int, action="append", help=what)
    p.add_argument("--fuzz", metavar="N", type=_count, default=0,
                   help="hostile LoLA: N malformed frames around the good ones")
    p.add_argument("--fuzz-seed", metavar="S", type=_count, default=0)
    p.add_argument("--fuzz-burst", metavar="K", type=_count, default=20,
                   help="malformed frames around each good frame while fuzzing")
    p.add_argument("--yaw-rate-dps", metavar="D", type=_yaw_rate, default=0.0,
                   help="the body turns about the vertical at D °/s (left +), in the gyroscope")

    p = sub.add_parser("ctl", help="command a running daemon")
    _common(p)
    p.add_argument("--robot", metavar="R", default="nao")
    p.add_argument("--connect", metavar="EP", action="append")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for the daemon")
    p.add_argument("--wait", type=float, metavar="S",
                   help="first wait up to S s for the daemon and its bridge's first sample")
    p.add_argument("verb", choices=["speed", "turn", "gait", "start", "stop", "rest", "status",
                                    "mode", "vel", "fleet"])
    p.add_argument("value", nargs="?")
    p.add_argument("value2", nargs="?", metavar="WZ", help="vel VX WZ: m/s and rad/s")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("ros2", help="ROS 2 gateway: cmd_vel in; odom, tf, joint_states, imu, "
                       "diagnostics out, over DDS (docs/ros2.md)")
    _common(p)
    p.add_argument("--robot", metavar="R", help="robot name (keys crawl/R/...)")
    p.add_argument("--namespace", metavar="NS", help="prefix of topics and frames (nao1/odom)")
    p.add_argument("--domain", metavar="N", help="DDS domain (default: ROS_DOMAIN_ID, else 0)")
    p.add_argument("--connect", metavar="EP", action="append",
                   help="zenoh endpoint (default: zenoh.connect, else the daemon's and the "
                        "bridge's listen endpoints)")

    p = sub.add_parser("view", help="draw the robots' state from zenoh in Rerun (operator side)")
    _common(p)
    p.add_argument("--robot", metavar="R", default="*", help="a robot name, or '*' for all")
    p.add_argument("--connect", metavar="EP", action="append")
    p.add_argument("--rerun", metavar="SPEC", help="spawn (default)|serve|connect=URL|save=FILE.rrd")
    p.add_argument("--seconds", type=float, metavar="S", help="stop after S s (default: Ctrl-C)")

    p = sub.add_parser("acl", help="a lab router config: credentials and ACL per robot")
    _common(p)
    p.add_argument("--robots", required=True, metavar="R,R,...", help="robot names")
    p.add_argument("--operator", action="append", default=[], metavar="NAME=R,R|*",
                   help="an operator and the robots it may command (repeatable)")
    p.add_argument("--viewer", action="append", default=[], metavar="NAME",
                   help="a read-only user (repeatable)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--users-file", metavar="PATH",
                   help="where the router will read users.txt (default DIR/users.txt)")
    p.add_argument("--passwords", metavar="FILE",
                   help="keep the passwords here (user=password lines): reused, missing ones added")

    p = sub.add_parser("cpg", help="the CPG alone, open loop")
    _common(p)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--gait")
    p.add_argument("--out", metavar="FILE.csv")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("config", help="show or check configuration")
    csub = p.add_subparsers(dest="config_cmd", required=True)
    c = csub.add_parser("show")
    _common(c)
    c.add_argument("--json", action="store_true")
    c = csub.add_parser("check")
    c.add_argument("file")
    c.add_argument("--set", metavar="K=V", action="append", default=[])

    p = sub.add_parser("report", help="paper-style figures from a recording")
    p.add_argument("rrd")
    p.add_argument("--out", default="report")

    p = sub.add_parser("sweep", help="speed × turn grid in lockstep sim")
    _common(p)
    p.add_argument("--speeds", default="0.5,1.0,1.5,2.0")
    p.add_argument("--turns", default="-1,0,1")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--seeds", help="comma-separated seeds (default: sim.seed)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default="sweep")
    p.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")

    p = sub.add_parser("tune", help="tune config keys on Optuna (docs/tuning.md)")
    _common(p)
    p.add_argument("--param", action="append", default=[], metavar="KEY=LO:HI",
                   help="a config key and its range (repeatable)")
    p.add_argument("--objective", default="speed",
                   choices=("speed", "straight", "stability", "tracking"))
    p.add_argument("--trials", type=int, default=20, help="trials this tuner runs in all")
    p.add_argument("--workers", type=int, default=2, help="local worker processes")
    p.add_argument("--seconds", type=float, default=20.0, help="sim seconds per run")
    p.add_argument("--seeds", help="comma-separated seeds (default: sim.seed)")
    p.add_argument("--floor", action="append", default=[], metavar="KEY=V",
                   help="also run every trial with this override (repeatable: one floor each)")
    p.add_argument("--sampler", choices=("cmaes", "tpe"), default="cmaes")
    p.add_argument("--storage", metavar="URL", help="Optuna storage (default sqlite:///DIR/study.db)")
    p.add_argument("--study", default="crawld-tune", metavar="NAME")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")
    p.add_argument("--json", action="store_true", help="last stdout line is the JSON result")
    p = sub.add_parser("compare", help="the paper's robots side by side, from real runs",
                       allow_abbrev=False)  # --model would abbreviate --models
    _common(p, model=False)
    p.add_argument("--models", required=True, metavar="M,M", help="robot models, e.g. nao,icub")
    p.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")
    p.add_argument("--seconds", type=float, default=40.0, help="main run per robot, s")
    p.add_argument("--seed", type=int)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--json", action="store_true", help="last stdout line: models and files")

    p = sub.add_parser("bench", help="benchmarks (figures for docs/benchmarks.md)")
    bsub = p.add_subparsers(dest="bench_kind", required=True)
    for kind in ("cpg", "fleet", "loop", "latency", "lola", "memory", "sim", "soak",
                 "tick"):
        b = bsub.add_parser(kind)
        _common(b)
        b.add_argument("--seconds", type=float)
        b.add_argument("--minutes", type=float)
        b.add_argument("--json", action="store_true")
        if kind == "sim":
            b.add_argument("--engine", choices=(*ENGINES, "both"), default="pybullet",
                           help="both: the two engines side by side in one process")
            b.add_argument("--echo", choices=(*TRANSPORTS, "off"), default="tcp",
                           help="also the lockstep with a bare zenoh round trip per period over "
                                "this transport (one engine; off: skip)")
        if kind == "loop":
            b.add_argument("--rerun", metavar="SPEC",
                           help="also measure the loop with this telemetry against off")
        if kind == "fleet":
            b.add_argument("--robots", type=int, default=8, metavar="N",
                           help="robots crawling through one router (default 8)")
            b.add_argument("--rate", type=float, default=25.0, metavar="HZ",
                           help="the fleet robots' control rate (default 25: 8 pairs at "
                                "100 Hz need ~3 cores)")
        if kind == "latency":
            b.add_argument("--transport", choices=TRANSPORTS, default="tcp",
                           help="tcp/127.0.0.1 or a unixsock-stream/ socket (on-host only)")
    return ap


def _target(args) -> str:
    if args.command == "bridge":
        return f"bridge.{args.bridge_kind}"
    if args.command == "bench":
        return f"bench.{args.bench_kind}"
    return args.command


def _config_cmd(args) -> int:
    if args.config_cmd == "check":
        try:
            cfgmod.load(args.file, args.set)
        except cfgmod.ConfigError as e:
            for line in e.problems:
                print(f"{args.file}: {line}", file=sys.stderr)
            return 1
        print(f"{args.file}: ok")
        return 0
    cfg = cfgmod.load(args.config, _sets(args))
    if args.json:
        print(json.dumps(cfg.model_dump()))
    else:
        print(cfgmod.to_toml(cfg), end="")
    return 0


# The Rerun bindings' allocator (mimalloc) keeps freed memory a while before giving it back; a
# `--rerun serve` daemon frees old chunks all the time and its RSS crept for ten minutes. Purged
# at once it is flat from minute two, unless loop.mlockall pins the pages (docs/benchmarks.md,
# "mimalloc's purge delay"). mimalloc reads this when the bindings load, so it is set before
# anything imports rerun; a value in the environment wins.
ALLOCATOR_ENV = {"MIMALLOC_PURGE_DELAY": "0"}


def main(argv: list[str] | None = None) -> int:
    for k, v in ALLOCATOR_ENV.items():
        os.environ.setdefault(k, v)
    args = build_parser().parse_args(argv)
    if getattr(args, "model", None):
        args.set, args.model = _sets(args), None
    try:
        if args.command == "config":
            return _config_cmd(args)
        cfg = cfgmod.load(getattr(args, "config", None), _sets(args))
    except cfgmod.ConfigError as e:
        for line in e.problems:
            print(f"config error: {line}", file=sys.stderr)
        return 1
    if not cfg.daemon.jit:  # read by crawld.core.jit at import, here and in child processes
        os.environ["CRAWLD_JIT"] = "0"
    module, func = TARGETS[_target(args)].split(":")
    try:
        return int(getattr(importlib.import_module(module), func)(args, cfg) or 0)
    except cfgmod.ConfigError as e:  # zenoh.config_file, read when a session opens
        for line in e.problems:
            print(f"config error: {line}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
