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
import signal
import socket
import threading
import time

import msgpack
import numpy as np

from bridges.common import BridgeServer, Reconnect
from bridges.shaper import Shaper
from crawld import protocol, robot
from crawld.config import Config

log = logging.getLogger("crawld.bridge.lola")

FRAME_S = 0.012
# LoLA's joint order (LoLA RoboCupper documentation, as nao_lola's lola_enums.hpp lists it): one
# HipYawPitch motor, the left name, drives both sides
JOINTS = ("HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
          "LWristYaw", "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch",
          "LAnkleRoll", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
          "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "LHand",
          "RHand")
TO_BODY = np.array([robot.INDEX[n] for n in JOINTS])  # LoLA index → Body index
R_HYP = robot.INDEX["RHipYawPitch"]
SIZES = {"Accelerometer": 3, "Angles": 2, "Battery": 4, "FSR": 8, "Gyroscope": 3, "Position": 25,
         "Stiffness": 25}  # what we read; the other keys (Current, Sonar, Touch, ...) are ignored
FOOT_BITS = {"LFoot": 1 << protocol.CONTACT_BITS.index("LFoot"),
             "RFoot": 1 << protocol.CONTACT_BITS.index("RFoot")}


class FrameError(ValueError):
    """A LoLA frame we will not act on."""


def parse_frame(obj, fsr_contact_kg: float) -> dict:
    """Validate one decoded LoLA sensor map; Body-order arrays and our units out."""
    if not isinstance(obj, dict):
        raise FrameError(f"frame: expected a map, got {type(obj).__name__}")
    out = {}
    for key, n in SIZES.items():
        v = obj.get(key)
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise FrameError(f"frame.{key}: expected {n} numbers, got {v!r:.60}")
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise FrameError(f"frame.{key}: expected {n} numbers") from None
        if not np.all(np.isfinite(a)):
            raise FrameError(f"frame.{key}: NaN or inf")
        out[key] = a
    q, s = np.zeros(robot.N_JOINTS), np.zeros(robot.N_JOINTS)
    q[TO_BODY], s[TO_BODY] = out["Position"], out["Stiffness"]
    q[R_HYP], s[R_HYP] = q[robot.INDEX["LHipYawPitch"]], s[robot.INDEX["LHipYawPitch"]]
    fsr = out["FSR"]
    contacts = ((FOOT_BITS["LFoot"] if fsr[:4].sum() > fsr_contact_kg else 0)
                | (FOOT_BITS["RFoot"] if fsr[4:].sum() > fsr_contact_kg else 0))
    x, y = out["Angles"]
    return {"q": q, "stiffness": np.clip(s, 0.0, 1.0), "imu_angle": np.array([x, y, 0.0]),
            "gyro": out["Gyroscope"], "acc": out["Accelerometer"], "contacts": contacts,
            "battery": float(min(1.0, max(0.0, out["Battery"][0])))}


def command_frame(q: np.ndarray, s: np.ndarray) -> bytes:
    """Body-order positions and stiffness → LoLA's reply map (its joint order)."""
    return msgpack.packb({"Position": [float(v) for v in q[TO_BODY]],
                          "Stiffness": [float(v) for v in s[TO_BODY]]})


class LolaBridge:
    """The bridge loop, driven by LoLA's frames. All socket I/O happens on the run() thread."""

    def __init__(self, server: BridgeServer, cfg: Config):
        self.server, self.cfg, self.c = server, cfg, cfg.lola
        self.shaper = Shaper.from_config(cfg.bridge, self.c.stiffness_ramp_s,
                                         self.c.start_interp_s)
        self.sock: socket.socket | None = None
        self.unpacker: msgpack.Unpacker | None = None  # one per connection: a fresh stream
        self.reconnect = Reconnect(self.c.reconnect_min_s, self.c.reconnect_max_s)
        self.counters = collections.Counter()
        self.frames = 0  # since start: robot time = frames × 12 ms
        self.q_out: np.ndarray | None = None  # what LoLA was last told
        self.s_out: np.ndarray | None = None
        self._q_prev = None
        self._ack = 0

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
        log.info("connected to LoLA at %s", self.c.socket)

    def _retry(self, now: float, what: str, e: Exception) -> None:
        delay = self.reconnect.failed(now)
        self.server.last_error = f"{what}: {e} (retry in {delay:g} s)"
        log.warning("%s", self.server.last_error)

    def _lost(self, now: float, why: str, e: Exception) -> None:
        self.counters["disconnects"] += 1
        self.sock.close()
        self.sock = None
        self._retry(now, why, e)

    def _frames(self):
        """Decoded objects from the socket (at least one, or an exception)."""
        data = self.sock.recv(1 << 14)
        if not data:
            raise ConnectionError("socket closed by LoLA")
        self.unpacker.feed(data)
        return list(self.unpacker)  # raises on bytes that are not MessagePack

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
        dq = np.zeros(robot.N_JOINTS) if self._q_prev is None else (f["q"] - self._q_prev) / FRAME_S
        self._q_prev = f["q"]
        self.server.publish(protocol.Sensor(
            seq=0, stamp_ns=0, sim_time=t, ack=self._ack, q=f["q"], dq=dq,
            stiffness=f["stiffness"], imu_angle=f["imu_angle"], gyro=f["gyro"], acc=f["acc"],
            contacts=f["contacts"], battery=f["battery"]))
        q, s = self.shaper.step(now, self.server.latest(), f["q"], f["stiffness"])
        self._answer(q, s, f)

    def _answer(self, q, s, f) -> None:
        """Every frame gets a reply: what the shaper sent last (or the measured state when it
        has sent nothing yet: change nothing)."""
        if q is not None:
            q = robot.clip_to_limits(q)
            q[R_HYP] = q[robot.INDEX["LHipYawPitch"]]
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
        try:
            objs = self._frames()
        except socket.timeout as e:
            return self._lost(now, f"no LoLA frame in {self.c.frame_timeout_ms:g} ms", e)
        except (ConnectionError, OSError) as e:
            return self._lost(now, "LoLA lost", e)
        except (ValueError, msgpack.UnpackException) as e:  # not MessagePack: resynchronise
            self.counters["frames_refused"] += 1
            return self._lost(now, "malformed LoLA stream", e)
        for obj in objs:
            try:
                self._on_frame(obj, now)
            except OSError as e:
                return self._lost(now, "LoLA lost", e)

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
                objs = self._frames()
                for obj in objs:
                    f = parse_frame(obj, self.c.fsr_contact_kg)
                    self.s_out = s0 * (1.0 - u)
                    self._answer(None, None, f)
                if u >= 1.0:
                    break
            log.info("stiffness ramped to 0")
        except (OSError, ValueError, msgpack.UnpackException) as e:
            log.warning("safe stop: %s", e)

    def status(self) -> dict:
        now = time.monotonic()
        wd = self.shaper.watchdog
        return {
            "bridge": "lola",
            "socket": self.c.socket,
            "connected": self.connected,
            "frame_hz": round(1.0 / FRAME_S, 1),
            "phase": self.shaper.phase,
            "watchdog": wd.state(now),
            "watchdog_ms": self.cfg.bridge.watchdog_ms,
            "relax_after_s": self.cfg.bridge.relax_after_s,
            "stiffness_scale": wd.stiffness_scale(now),
            "reconnect_in_s": None if self.connected else round(self.reconnect.wait_s(now), 3),
            "counters": dict(self.counters),
        }


def main(args, cfg: Config) -> int:
    from crawld.zsession import open_session

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.socket:
        cfg = cfg.model_copy(update={"lola": cfg.lola.model_copy(update={"socket": args.socket})})
    robot_name = args.robot or cfg.robot.name
    listen = args.listen or cfg.zenoh.bridge_listen
    connect = args.connect or cfg.zenoh.listen
    from crawld.rt import gc_guard, realtime_setup

    # every frame must be answered within its 12 ms: the robot's real-time loop, as the sim
    # bridge's; set before the session opens so zenoh's threads share the policy
    log.info(realtime_setup(cfg.loop))
    session = open_session(listen, connect, cfg.zenoh.config_file)
    holder: dict = {}
    server = BridgeServer(session, robot_name, "lola", status_extra=lambda: holder["b"].status())
    bridge = LolaBridge(server, cfg)
    holder["b"] = bridge
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    log.info("lola bridge for %s: socket %s, listen %s, connect %s", robot_name, cfg.lola.socket,
             listen, connect)
    print(f"bridge lola ready robot={robot_name} socket={cfg.lola.socket}", flush=True)
    try:
        with gc_guard(cfg.loop.gc_freeze):
            bridge.run(stop)
        bridge.safe_stop()
    finally:
        if bridge.sock is not None:
            bridge.sock.close()
        server.close()
        session.close()
    return 0
