"""`crawld virtual-lola --socket PATH`: a stand-in for a NAO V6's LoLA, for development and tests
(there is no V6 here). A real Unix socket (SOCK_STREAM) at 83 Hz: every 12 ms one MessagePack
map with every documented key (bridges/lola/bridge.py), and every reply map read back: while a joint is
stiff it follows its Position command with a first-order lag, limp it stays where it is. The
torso is held on hands and knees (IMU angles of the crawl posture). What it received is recorded
as JSON lines (--record). Faults on demand, to test the bridge: --garbage-at N sends bytes that
are not MessagePack as frame N, --short-at N a map with a short Position array, --drop-at N
closes the connection at frame N (and takes the next one). --yaw-rate-dps D: while its joints
move, the body turns about the vertical at D °/s in the gyroscope, a crawl's drift for the steering
loop to see (still, it does not turn: a constant rate then would be the gyro's bias). --fuzz N plays a hostile LoLA: N
malformed frames (bridges/lola/fuzz.py, seeded by --fuzz-seed), --fuzz-burst of them around
each good frame until all are sent; each recorded reply says how many good and malformed frames
its connection had carried by then, so a test can tell that only good frames were answered.

Health: Temperature, Current and Status per joint and the Battery come from the sim's heat and
battery models (crawld/core/thermal.py, the default config sim.*: no --set here). The joint
torque is a position servo's estimate (there is no physics here): stiffness × effort × the
tracking error over SERVO_RAD, clipped to the rated torque (an estimate, not NAO's servo).
Test hook: the environment variable CRAWLD_VIRTUAL_LOLA_STATUS names a JSON file
{"JointName": status} (LoLA joint names); while it exists, those joints report that Status
(any value, 7 included) instead of the model's. It is read again whenever it changes, so a test
can raise and clear a status on a running virtual LoLA.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import socket
import threading
import time

import msgpack
import numpy as np

from bridges.lola import fuzz as lola_fuzz
from bridges.lola.frames import FRAME_S, JOINTS
from crawld.config import Config
from crawld.core import thermal
from crawld.robots import NAO as robot

TAU_S = 0.05  # joint lag at full stiffness
SERVO_RAD = 0.2  # tracking error at which the servo estimate reaches the rated torque
STATUS_ENV = "CRAWLD_VIRTUAL_LOLA_STATUS"
EFFORT = robot.effort[[robot.index[n] for n in JOINTS]]
MOVING = 0.1  # rad/s: a joint faster than this, and the body is crawling (it turns, if asked)
PITCH = 1.0  # rad: the crawl posture's torso pitch


def sensor_map(q: np.ndarray, stiffness: np.ndarray, yaw_rate: float = 0.0,
               health: dict | None = None) -> dict:
    """The sensor frame; yaw_rate (rad/s, left +) is the body turning about the vertical, seen in
    the pitched torso's gyroscope as R_y(PITCH)ᵀ·(0, 0, yaw_rate). health: Temperature, Current,
    Status, Battery to send instead of the fixed figures."""
    n = len(JOINTS)
    g = 9.81
    return {**_fixed(q, stiffness, yaw_rate, n, g), **(health or {})}


def _fixed(q, stiffness, yaw_rate, n, g) -> dict:
    return {
        "Accelerometer": [-g * math.sin(PITCH), 0.0, g * math.cos(PITCH)],
        "Angles": [0.0, PITCH],
        "Battery": [0.9, 0.0, -1.0, 30.0],
        "Current": [0.1] * n,
        "FSR": [0.0] * 8,  # feet in the air: on hands and knees
        "Gyroscope": [-math.sin(PITCH) * yaw_rate, 0.0, math.cos(PITCH) * yaw_rate],
        "Position": [float(v) for v in q],
        "Sonar": [1.0, 1.0],
        "Stiffness": [float(v) for v in stiffness],
        "Temperature": [35.0] * n,
        "Touch": [0.0] * 14,
        "Status": [0.0] * n,
        "RobotConfig": ["P0000074A04S8C700011", "6.0.0", "P0000073A04S8C700011", "6.0.0"],
    }


class VirtualLola:
    def __init__(self, path: str, record: str | None, garbage_at=(), short_at=(), drop_at=(),
                 fuzz: int = 0, fuzz_seed: int = 0, fuzz_burst: int = 20,
                 yaw_rate_dps: float = 0.0, cfg=None):
        self.yaw_rate, self.moving = math.radians(yaw_rate_dps), False
        self.path, self.garbage_at, self.short_at = path, set(garbage_at), set(short_at)
        self.drop_at = set(drop_at)
        self.fuzz_left, self.fuzz_burst = fuzz, fuzz_burst
        self.rng = np.random.default_rng(fuzz_seed)
        self.conn_no = 0
        self.fuzz_sent = 0  # malformed frames the socket took, all connections
        self.conn_valid = 0  # good frames sent on this connection
        self.conn_replies = 0
        crawl = robot.crawl()
        self.q = np.array([crawl[robot.index[n]] for n in JOINTS])
        self.target, self.stiffness = self.q.copy(), np.zeros(len(JOINTS))
        self.record = open(record, "a", buffering=1) if record else None
        self.frame = 0
        self.thermal = thermal.from_sim((cfg or Config()).sim, JOINTS, EFFORT)
        self.forced: dict[int, object] = {}  # LoLA index → the Status the test hook forces
        self._forced_at = None  # the hook file's mtime when last read
        self._forced_next = 0.0  # time.monotonic() of the next look at it

    def serve(self, stop: threading.Event) -> None:
        if os.path.exists(self.path):
            os.unlink(self.path)
        srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        srv.bind(self.path)
        srv.listen(1)
        srv.settimeout(0.1)
        print(f"virtual lola ready socket={self.path}", flush=True)
        try:
            while not stop.is_set():
                try:
                    conn, _ = srv.accept()
                except socket.timeout:
                    continue
                self._session(conn, stop)
        finally:
            srv.close()
            if os.path.exists(self.path):
                os.unlink(self.path)

    def _session(self, conn: socket.socket, stop: threading.Event) -> None:
        conn.setblocking(False)
        unpacker = msgpack.Unpacker(raw=False)
        self.conn_no += 1
        self.conn_valid = self.conn_replies = 0
        deadline = time.monotonic()
        try:
            while not stop.is_set():
                self.frame += 1
                if self.frame in self.drop_at:
                    return
                if self.frame in self.garbage_at:
                    self._send(conn, unpacker, b"\xc1\xc1\xc1 not msgpack")  # 0xc1: never valid
                else:
                    m = sensor_map(self.q, self.stiffness, self.yaw_rate * self.moving,
                                   self.health())
                    if self.frame in self.short_at:
                        m["Position"] = m["Position"][:10]
                    self._send_frame(conn, unpacker, m, valid=self.frame not in self.short_at)
                deadline += FRAME_S
                while (left := deadline - time.monotonic()) > 0:
                    time.sleep(min(left, 0.002))
                    self._read(conn, unpacker)
                self._follow(FRAME_S)
        except (BrokenPipeError, ConnectionResetError):
            self._drain(conn, unpacker)  # the bridge's last replies, sent before it closed
        finally:
            conn.close()

    def _send_frame(self, conn, unpacker, m: dict, valid: bool) -> None:
        """The frame, with a burst of malformed ones around it while fuzzing."""
        n = min(self.fuzz_left, self.fuzz_burst)
        before = int(self.rng.integers(n + 1)) if n else 0
        for k in range(n):
            if k == before:
                self._send_good(conn, unpacker, m, valid)
            self._send(conn, unpacker, lola_fuzz.malformed(self.rng, m)[1])
            self.fuzz_left -= 1
            self.fuzz_sent += 1
        if before == n:
            self._send_good(conn, unpacker, m, valid)

    def _send_good(self, conn, unpacker, m: dict, valid: bool) -> None:
        self._send(conn, unpacker, msgpack.packb(m))
        self.conn_valid += valid

    def _send(self, conn: socket.socket, unpacker, data: bytes) -> None:
        """All of data on the non-blocking socket, reading replies while it is full (a bridge
        blocked on its reply to us would otherwise never drain it)."""
        view, deadline = memoryview(data), time.monotonic() + 1.0
        while view:
            try:
                view = view[conn.send(view):]
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise ConnectionResetError("bridge not reading") from None
                select.select([conn], [conn], [], 0.01)
                self._read(conn, unpacker)

    def _drain(self, conn: socket.socket, unpacker) -> None:
        conn.settimeout(0.05)
        try:
            while True:
                self._read(conn, unpacker)
        except (OSError, ValueError):
            return

    def _read(self, conn: socket.socket, unpacker) -> None:
        try:
            data = conn.recv(1 << 16)
        except BlockingIOError:
            return
        if not data:
            raise ConnectionResetError("bridge closed the socket")
        unpacker.feed(data)
        for obj in unpacker:
            pos, stiff = obj.get("Position"), obj.get("Stiffness")
            self.conn_replies += 1
            if self.record:
                self.record.write(json.dumps({
                    "frame": self.frame, "t": time.monotonic(), "Position": pos,
                    "Stiffness": stiff, "conn": self.conn_no, "conn_valid": self.conn_valid,
                    "conn_replies": self.conn_replies, "fuzz_sent": self.fuzz_sent}) + "\n")
            if isinstance(pos, list) and len(pos) == len(JOINTS):
                self.target = np.array(pos, float)
            if isinstance(stiff, list) and len(stiff) == len(JOINTS):
                self.stiffness = np.clip(np.array(stiff, float), 0.0, 1.0)

    def _follow(self, dt: float) -> None:
        stiff = self.stiffness > 0.05
        k = 1.0 - np.exp(-dt * self.stiffness / TAU_S)
        q = np.where(stiff, self.q + k * (self.target - self.q), self.q)
        self.moving = bool(np.max(np.abs(q - self.q)) > MOVING * dt)
        tau = EFFORT * self.stiffness * np.clip((self.target - self.q) / SERVO_RAD, -1.0, 1.0)
        self.thermal.step(dt, tau, (q - self.q) / dt)
        self.q = q

    def health(self) -> dict:
        """The frame's Temperature, Current, Status and Battery from the models (and the hook)."""
        th = self.thermal
        status = [int(v) for v in th.status()]
        for i, v in self._forced().items():
            status[i] = v
        return {"Temperature": [float(v) for v in th.temperature],
                "Current": [float(abs(v)) for v in th.current], "Status": status,
                "Battery": [float(th.charge), 0.0, float(th.battery_current()), 30.0]}

    def _forced(self) -> dict:
        """The test hook's statuses (STATUS_ENV), read again when the file changes (looked at
        10 times a second, not at every 83 Hz frame)."""
        now = time.monotonic()
        if now < self._forced_next:
            return self.forced
        self._forced_next = now + 0.1
        path = os.environ.get(STATUS_ENV)
        try:
            at = os.stat(path).st_mtime_ns if path else None
        except OSError:
            at = None
        if at != self._forced_at:
            self._forced_at, self.forced = at, {}
            if at is not None:
                try:
                    with open(path) as f:
                        self.forced = {JOINTS.index(k): v for k, v in json.load(f).items()}
                except (OSError, ValueError) as e:
                    print(f"{STATUS_ENV}: {path}: {e}", flush=True)
        return self.forced


def main(args, cfg) -> int:
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    v = VirtualLola(args.socket, args.record, args.garbage_at or (), args.short_at or (),
                    args.drop_at or (), args.fuzz, args.fuzz_seed, args.fuzz_burst,
                    args.yaw_rate_dps, cfg)
    v.serve(stop)
    return 0
