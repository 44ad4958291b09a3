"""`crawld run`: the daemon as a process. Its session, telemetry and signals (SIGTERM rests the
robot, then ends), and `daemon.autostart`; the loop itself is crawld.daemon.service.Daemon."""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time

from crawld import robots
from crawld.config import Config
from crawld.daemon.service import Daemon
from crawld.link.zsession import open_session

log = logging.getLogger("crawld.daemon")

def main(args, cfg: Config) -> int:
    from crawld.rt import gc_guard, realtime_setup

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    why = robots.refuse_bridge(cfg.robot.model, args.bridge)
    if why:  # that bridge refuses the model too: the daemon would wait for it for ever
        print(f"config error: run --bridge {args.bridge}: {why}", file=sys.stderr)
        return 2
    # the signals first: a SIGTERM during start-up (its liveliness token is out before the loop
    # runs) ends the start-up with exit 0, it does not kill the process (-15)
    early = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: early.set())
    robot = args.robot or cfg.robot.name
    listen = args.listen or cfg.zenoh.listen
    connect = args.connect or (cfg.zenoh.connect or cfg.zenoh.bridge_listen)
    session = open_session(listen, connect, cfg.zenoh.config_file)
    from crawld.telemetry import stream as tm

    telemetry = tm.start(args.rerun or cfg.telemetry.rerun, cfg.telemetry, robot,
                         model=robots.get(cfg.robot.model))
    d = Daemon(cfg, session, robot, lockstep=bool(getattr(args, "lockstep", False)),
               telemetry=telemetry)
    if cfg.daemon.autostart:
        threading.Thread(target=_autostart, args=(d,), daemon=True).start()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: d.stop.set())
    if early.is_set():
        d.stop.set()
    if os.environ.get("CRAWLD_TEST_STALL_ON_USR1"):  # test hook, off unless asked for
        signal.signal(signal.SIGUSR1, lambda *_: setattr(d, "stalled", True))
    log.info(realtime_setup(cfg.loop))
    log.info("daemon %s: %s bridge, %g Hz, listen %s, connect %s", robot, args.bridge,
             cfg.loop.rate_hz, listen, connect)
    print(f"crawld daemon ready robot={robot}", flush=True)
    try:
        with gc_guard(cfg.loop.gc_freeze):
            d.run()
            d.shutdown()
    finally:
        d.close()
        session.close()
    return 0


def _autostart(d: Daemon) -> None:
    while not d.stop.is_set():
        if d.ctl.last_sensor is not None:
            ok, _ = d.handle("mode", b"start")
            if ok:
                return
        time.sleep(0.05)
