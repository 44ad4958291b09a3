"""`crawld bridge lola [--socket PATH]`: a NAO V6 through LoLA, at its native 83 Hz.

LoLA (the V6's low-level interface, as the RoboCup SPL teams and nao_lola use it) writes one
MessagePack map of sensor arrays every 12 ms on a SOCK_STREAM Unix socket and reads back one map
with `Position` and `Stiffness` (25 each, LoLA's joint order). The frame drives this bridge: each
one is published as a sensor sample and answered at once with the latest daemon command, shaped
as the NAOqi bridge shapes it (bridges/shaper.py: stiffness ramp before the first motion, which
starts from the measured angles; watchdog hold → relax). How the rates meet: the daemon ticks at
its own 100 Hz on the latest 83 Hz sample (robot time is the frame count × 12 ms, so a tick that
finds the same sample again integrates nothing and resends), and each frame carries the newest
command. A malformed frame is counted and never acted on (the stream is resynchronised by
reconnecting); a silent or closed socket is a lost LoLA: status disconnected, reconnect with
backoff. SIGTERM/SIGINT: stiffness ramped to 0 over lola.stiffness_ramp_s, still answering
frames, then exit 0.
"""

from __future__ import annotations

import collections
import logging
import socket
import sys
import threading
import time

import msgpack
import numpy as np

from bridges.common import BridgeServer, Reconnect, refuse_other_models, serve
from bridges.lola.frames import (FRAME_S, JOINTS, LOLA_HAS, R_HYP, FrameError,  # noqa: F401
                                 command_frame, parse_frame)
from bridges.shaper import Shaper
from crawld.link import protocol
from crawld.robots import NAO as robot
from crawld.config import Config

log = logging.getLogger("crawld.bridge.lola")

class StreamError(Exception):
    """Bytes on the socket that are not a MessagePack stream."""


class LolaBridge:
    """The bridge loop, driven by LoLA's frames. All socket I/O happens on the run() thread."""

    def __init__(self, server: BridgeServer, cfg: Config):
        self.server, self.cfg, self.c = server, cfg, cfg.lola
        # hold at the last target (not the measured angles): the hold itself must not move one
        self.shaper = Shaper.from_config(cfg.bridge, self.c.stiffness_ramp_s,
                                         self.c.start_interp_s, hold_measured=False)
        self.sock: socket.socket | None = None
        self.unpacker: msgpack.Unpacker | None = None  # one per connection: a fresh stream
        self.reconnect = Reconnect(self.c.reconnect_min_s, self.c.reconnect_max_s)
        self.counters = collections.Counter()
        self.frames = 0  # since start: robot time = frames × 12 ms
        self.q_out: np.ndarray | None = None  # what LoLA was last told
        self.s_out: np.ndarray | None = None
        self._q_prev = None
        self._ack = 0
        self._logged = 0

    @property
    def connected(self) -> bool:
        return self.sock is not None

    def _connect(self, now: float) -> None:
        self.counters["connect_attempts"] += 1
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(self.c.socket)
        except OSError as e:
            sock.close()
            return self._retry(now, f"cannot connect to LoLA at {self.c.socket}", e)
        sock.settimeout(self.c.frame_timeout_ms / 1000.0)
        self.sock, self.unpacker = sock, msgpack.Unpacker(raw=False, max_buffer_size=1 << 16)
        self.reconnect.succeeded()
        self.shaper.reset()  # the robot's state is unknown until measured again
        self.q_out = self.s_out = self._q_prev = None
        self.server.last_error = ""
        self.counters["connects"] += 1
        self._log(logging.INFO, f"connected to LoLA at {self.c.socket}")

    def _retry(self, now: float, what: str, e: Exception) -> None:
        delay = self.reconnect.failed(now)
        self.server.last_error = f"{what}: {e} (retry in {delay:g} s)"
        self._log(logging.WARNING, self.server.last_error)

    def _log(self, level: int, msg: str) -> None:
        """The first ten connection events, then every hundredth: a hostile LoLA must not fill
        the log (or a pipe nobody reads)."""
        self._logged += 1
        if self._logged <= 10 or self._logged % 100 == 0:
            log.log(level, "%s (connection event %d)", msg, self._logged)

    def _lost(self, now: float, why: str, e: Exception) -> None:
        self.counters["disconnects"] += 1
        self.sock.close()
        self.sock = None
        self._retry(now, why, e)

    def _frames(self):
        """The objects one socket read completes, in order (a generator: the read happens on
        iteration). Bytes that are not MessagePack raise StreamError after the objects before
        them: a stream cannot be resynchronised, the caller reconnects."""
        data = self.sock.recv(1 << 14)
        if not data:
            raise ConnectionError("socket closed by LoLA")
        try:
            self.unpacker.feed(data)  # BufferFull: one object larger than max_buffer_size
            yield from self.unpacker
        except (ValueError, TypeError, msgpack.UnpackException) as e:
            raise StreamError(f"{type(e).__name__}: {e}"[:200]) from None

    def _on_frame(self, obj, now: float) -> None:
        try:
            f = parse_frame(obj, self.c.fsr_contact_kg)
        except FrameError as e:
            self.counters["frames_refused"] += 1
            self.server.last_error = str(e)
            return  # never acted on: no sample, no reply
        self.frames += 1
        self.counters["frames"] += 1
        t = self.frames * FRAME_S
        dq = np.zeros(robot.n_joints) if self._q_prev is None else (f["q"] - self._q_prev) / FRAME_S
        self._q_prev = f["q"]
        self.server.publish(protocol.Sensor(
            seq=0, stamp_ns=0, sim_time=t, ack=self._ack, q=f["q"], dq=dq,
            stiffness=f["stiffness"], imu_angle=f["imu_angle"], gyro=f["gyro"], acc=f["acc"],
            contacts=f["contacts"], battery=f["battery"], temperature=f["temperature"],
            current=f["current"], temp_status=f["status"], battery_current=f["battery_current"],
            battery_temperature=f["battery_temperature"], has=LOLA_HAS))
        q, s = self.shaper.step(now, self.server.latest(), f["q"], f["stiffness"])
        self._answer(q, s, f)

    def _answer(self, q, s, f) -> None:
        """Every frame gets a reply: what the shaper sent last (or the measured state when it
        has sent nothing yet: change nothing)."""
        if q is not None:
            q = robot.clip(q)
            q[R_HYP] = q[robot.index["LHipYawPitch"]]
            self.q_out = q
            if self.shaper.cmd is not None:
                self._ack = self.shaper.cmd.seq
        if s is not None:
            self.s_out = np.clip(s, 0.0, 1.0)
        q_send = self.q_out if self.q_out is not None else f["q"]
        s_send = self.s_out if self.s_out is not None else f["stiffness"]
        self.sock.sendall(command_frame(q_send, s_send))
        self.counters["replies"] += 1

    def step(self, now: float) -> None:
        """One socket read and the frames it completed; connection faults handled."""
        if self.server.daemon_gone():
            # the daemon's liveliness token is gone (killed, crashed, link cut): hold now rather
            # than after the watchdog, and never apply a command that came in after the last frame
            self.shaper.daemon_lost(now, self.server.latest())
            self.counters["daemon_lost"] += 1
        try:
            for obj in self._frames():
                self._on_frame(obj, now)
        except socket.timeout as e:
            return self._lost(now, f"no LoLA frame in {self.c.frame_timeout_ms:g} ms", e)
        except OSError as e:  # ConnectionError included
            return self._lost(now, "LoLA lost", e)
        except StreamError as e:  # not MessagePack: resynchronise by reconnecting
            self.counters["frames_refused"] += 1
            self.counters["stream_errors"] += 1
            return self._lost(now, "malformed LoLA stream", e)

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            now = time.monotonic()
            if not self.connected:
                if self.reconnect.due(now):
                    self._connect(now)
                if not self.connected:
                    stop.wait(min(0.05, self.reconnect.wait_s(now)))
                continue
            self.step(now)

    def safe_stop(self) -> None:
        """Exit: stiffness ramped to 0 over stiffness_ramp_s from what LoLA was told, frames
        still answered (LoLA expects a reply to each)."""
        if not self.connected or self.s_out is None or self.s_out.max() <= 0:
            return
        s0, t0 = self.s_out.copy(), time.monotonic()
        span = self.c.stiffness_ramp_s * float(s0.max())
        self.shaper.cmd = None
        try:
            while True:
                u = min(1.0, (time.monotonic() - t0) / span)
                for obj in self._frames():
                    try:
                        f = parse_frame(obj, self.c.fsr_contact_kg)
                    except FrameError:
                        self.counters["frames_refused"] += 1
                        continue
                    self.s_out = s0 * (1.0 - u)
                    self._answer(None, None, f)
                if u >= 1.0:
                    break
            log.info("stiffness ramped to 0")
        except (OSError, StreamError) as e:
            log.warning("safe stop: %s", e)

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def status(self) -> dict:
        now = time.monotonic()
        return {
            "bridge": "lola",
            "socket": self.c.socket,
            "connected": self.connected,
            "frame_hz": round(1.0 / FRAME_S, 1),
            **self.shaper.status(now, self.cfg.bridge),
            "reconnect_in_s": None if self.connected else round(self.reconnect.wait_s(now), 3),
            "counters": dict(self.counters),
        }


def main(args, cfg: Config) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    why = refuse_other_models(cfg, "lola")
    if why:
        print(f"config error: {why}", file=sys.stderr)
        return 2
    if args.socket:
        cfg = cfg.model_copy(update={"lola": cfg.lola.model_copy(update={"socket": args.socket})})
    from crawld.rt import realtime_setup

    # every frame must be answered within its 12 ms: the robot's real-time loop, as the sim
    # bridge's; set before the session opens so zenoh's threads share the policy
    log.info(realtime_setup(cfg.loop))
    return serve(args, cfg, "lola", "lola", lambda server: LolaBridge(server, cfg),
                 ready=f"socket={cfg.lola.socket}", describe=f"socket {cfg.lola.socket}",
                 gc_freeze=cfg.loop.gc_freeze)
