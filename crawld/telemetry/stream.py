"""Rerun telemetry of the control loop, kept off the control thread.

``Telemetry.log(rec)`` runs on the control thread every tick and only counts, decimates and
appends the record to a bounded queue (a full queue drops and counts, never blocks). The queue
is a ``collections.deque`` with a length check: append is one atomic C call with no lock to
contend for, where ``queue.Queue.put_nowait`` takes a mutex and a condition (≈ 1 µs against
≈ 8 µs per call measured on the 2-core box). A background thread polls it and sends each batch
to Rerun column-wise (``send_columns``, one call per entity), so Rerun's cost never lands on
the loop.

Ownership: a TickRecord and its arrays belong to Telemetry once logged; the caller passes
fresh arrays (copies) and never mutates them afterwards. Entity paths are listed in
docs/telemetry.md; crawld.telemetry.report reads them back by the names below.
"""

from __future__ import annotations

import logging
import math
import os
from collections import deque
import threading
import time
import uuid
from dataclasses import dataclass

import numpy as np

from crawld.core import gaits
from crawld import robots
from crawld.telemetry.sink import add_footer, open_sink, parse_spec

log = logging.getLogger("crawld.telemetry")

# Entity paths (crawld.telemetry.report and docs/telemetry.md use the same names).
CPG_X = "/cpg/x"  # Scalars, 4 series in LIMBS order
CPG_Y = "/cpg/y"
PHASE = "/cpg/phase/{limb}"  # LineStrips2D: one (x, y) segment per logged tick
JOINT = "/joints/{joint}"  # Scalars [target, measured], rad, every Body joint
JOINT_TF = "/robot/joints/{joint}"  # Transform3D from the URDF joint at q_meas
POSE = "/robot/pose"  # Transform3D world ← torso link
TORSO = "/world/torso"  # Points3D torso position (valid poses only)
ROLL, PITCH, YAW = "/torso/roll", "/torso/pitch", "/torso/yaw"  # Scalars, deg
PITCH_ROLL = "/torso/pitch_roll"  # LineStrips2D (pitch, roll) deg segments
SPEED, TURN = "/cmd/speed", "/cmd/turn"  # Scalars [command, ramped]
HEADING = "/steering/heading_deg"  # Scalars [estimate, cycle mean], deg (gyro, not ground truth)
YAW_RATE = "/steering/yaw_rate_dps"  # Scalars [set-point, measured cycle mean], °/s
EFFORT = "/steering/effort"  # Scalars: turn effort u (|u| > 1: stride asymmetry too)
JITTER, COMPUTE = "/loop/jitter_us", "/loop/compute_us"
DROPS = "/telemetry/drops"  # Scalars, one row per batch
# Scalars, °C, one series per Body joint (NaN: unknown), at most every TEMPERATURE_S of robot
# time: 10 Hz, below the state rate (daemon.state_hz 20) and the protection's judgement rate;
# heat builds over seconds, and 26 more series per tick would double the recording
TEMPERATURE = "/health/temperature"
TEMPERATURE_S = 0.1
EVENTS = "/events"  # TextLog
WORLD_FRAME = "tf#/"  # the 3D view's root frame (entity "/")

_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40)]  # LArm RArm LLeg RLeg


@dataclass(slots=True)
class TickRecord:
    tick: int
    t: float  # robot/sim time, s
    x: np.ndarray  # (4,) CPG x of LArm, RArm, LLeg, RLeg
    y: np.ndarray  # (4,)
    q_target: np.ndarray  # (26,) Body order (crawld.robots.Robot.names)
    q_meas: np.ndarray  # (26,)
    imu: np.ndarray  # (3,) roll, pitch, yaw rad
    pose: np.ndarray  # (7,) torso world x, y, z, qx, qy, qz, qw
    pose_valid: bool
    speed_cmd: float
    turn_cmd: float
    speed: float  # ramped value in effect
    turn: float
    jitter_us: float
    compute_us: float
    mode: str
    steering: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)  # heading, heading mean (deg), set-point,
    #                                              measured yaw rate (°/s), effort
    temperature: np.ndarray | None = None  # (26,) °C, NaN unknown; None: the robot has none


def quat_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """(N, 3) roll, pitch, yaw (Z-Y-X) → (N, 4) quaternions x, y, z, w."""
    h = 0.5 * np.asarray(rpy, dtype=float)
    cr, sr = np.cos(h[:, 0]), np.sin(h[:, 0])
    cp, sp = np.cos(h[:, 1]), np.sin(h[:, 1])
    cy, sy = np.cos(h[:, 2]), np.sin(h[:, 2])
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)


def _segments(prev: np.ndarray | None, pts: np.ndarray) -> np.ndarray:
    """(N, 2, 2) line segments joining consecutive points, the first from `prev`."""
    start = np.vstack([pts[:1] if prev is None else prev[None], pts[:-1]])
    return np.stack([start, pts], axis=1)


class _Model:
    """The robot's URDF as Rerun sees it: static geometry, then joint transforms per tick."""

    def __init__(self, path: str, names: tuple[str, ...]):
        import rerun as rr

        self.tree = rr.urdf.UrdfTree.from_file_path(path, "robot")
        self.root = self.tree.root_link().name
        self.joints = []  # (Body index, name, UrdfJoint) for the URDF's moving robot joints
        for i, name in enumerate(names):
            j = self.tree.get_joint_by_name(name)
            if j is not None and j.joint_type != "fixed":
                self.joints.append((i, name, j))
        self.hidden = (f"/robot/{self.tree.name}/collision_geometries",)


class Telemetry:
    """Rerun sink for the control loop; see the module docstring. spec: sink.SPEC_FORMS."""

    def __init__(self, spec: str, cfg, robot: str = "nao", lossless: bool = False,
                 model: robots.Robot | None = None):
        """robot: its name (the recording's); model: the robot itself (default the NAO)."""
        self.kind, self.target = parse_spec(spec)
        # lossless: a full queue makes log() wait instead of dropping. Only for lockstep sims,
        # whose time is virtual: waiting slows the wall clock, not the robot.
        self.lossless = lossless
        self.gate = None  # optional callable run before each Rerun call (drain thread)
        self.cfg = cfg
        self.robot = robot
        self.model = model or robots.get("nao")
        self.drops = 0  # records/events not enqueued (queue full)
        self.errors = 0  # bad records seen by log(), failed batches in the drain thread
        self.sent = 0  # records sent to Rerun
        self.url: str | None = None  # serve: web viewer; connect: the gRPC URL; save: the file
        self.grpc_url: str | None = None  # serve: endpoint for a native viewer
        self._every = cfg.decimation
        # entities = "default": the URDF joint transforms (/robot/joints/*, derived from
        # /joints/* anyway) and the /joints/* the default view does not plot (18 of 26) every
        # model_decimation-th logged tick: ≈ 40 % of a tick's bytes
        self._model_every = cfg.model_decimation if cfg.entities == "default" else 1
        self._model_k = 0  # logged records seen by the drain thread (model row selection)
        self._temp_t = -math.inf  # robot time of the last temperature row sent
        self._n = 0
        self._now = (0, 0.0)  # (tick, t) of the last log() call, stamps events
        self._queue: deque | None = None
        self._viewed: set[str] = set()
        if self.kind == "off":
            return  # before any import of rerun: off costs no memory (issue 30)
        import rerun as rr

        from crawld.telemetry import blueprint

        # ... and so are the /joints/* scalars the default blueprint does not plot
        self._viewed = {f"{side}{j}" for j in blueprint.MAIN_JOINTS for side in "LR"}

        self._rr = rr
        self._rec = rr.RecordingStream("crawld", recording_id=uuid.uuid4())
        self._model = self._load_model()
        hidden = self._model.hidden if self._model else ()
        self._open(blueprint.build(cfg, hidden))
        self._log_static()
        self._prev: dict[str, np.ndarray] = {}
        self._last_pos = np.array([0.0, 0.0, 0.3])
        self._queue = deque()
        self._cap = cfg.queue
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="crawld-telemetry", daemon=True)
        self._thread.start()

    # --- control-thread side: O(1), never blocks, never raises ----------------------------
    def log(self, rec: TickRecord) -> None:
        q = self._queue
        if q is None:
            return
        try:
            self._now = (rec.tick, rec.t)
            n = self._n
            self._n = n + 1
            if n % self._every == 0:
                while self.lossless and len(q) >= self._cap and self._thread.is_alive():
                    time.sleep(0.001)
                if len(q) < self._cap:
                    q.append(rec)
                else:
                    self.drops += 1
        except Exception:
            self.errors += 1

    def event(self, text: str) -> None:
        """A mode transition or other event, shown in the event log at the last tick's time."""
        q = self._queue
        if q is None:
            return
        if len(q) < self._cap:
            q.append((self._now, str(text)))
        else:
            self.drops += 1

    def close(self, timeout: float = 30.0) -> None:
        """Send what is queued, stop the thread, close the sink (save=: a complete .rrd)."""
        if self._queue is None:
            return
        self._queue = None
        self._stop.set()
        self._thread.join(timeout)
        self._rec.flush(timeout_sec=timeout)
        self._rec.disconnect()
        if self.kind == "save" and self.cfg.footer == "close":
            add_footer(self.target, timeout=max(timeout, 600.0))

    # --- setup ------------------------------------------------------------------------------
    def _load_model(self) -> _Model | None:
        path = self.cfg.urdf or self.model.urdf
        if not os.path.isfile(path):
            log.warning("telemetry: no URDF at %s, 3D view without the robot model", path)
            return None
        return _Model(path, self.model.names)

    def _open(self, bp) -> None:
        self.url, self.grpc_url = open_sink(self._rr, self._rec, self.kind, self.target,
                                            self.cfg, bp)

    def _log_static(self) -> None:
        rr, rec = self._rr, self._rec
        rec.send_recording_name(f"crawld {self.robot}")
        limbs = list(gaits.LIMBS)
        for path, unit in ((CPG_X, "x"), (CPG_Y, "y")):
            rec.log(path, rr.SeriesLines(names=[f"{unit} {l}" for l in limbs], colors=_COLORS),
                    static=True)
        for i, limb in enumerate(limbs):
            rec.log(PHASE.format(limb=limb), rr.LineStrips2D.from_fields(colors=[_COLORS[i]]),
                    static=True)  # colour only: static strips would shadow the temporal ones
        rec.log(PITCH_ROLL, rr.LineStrips2D.from_fields(colors=[(188, 80, 144)]), static=True)
        for name in self.model.names:
            rec.log(JOINT.format(joint=name), rr.SeriesLines(
                names=[f"{name} target", f"{name} measured"], widths=[1.0, 2.0]), static=True)
        for path, name in ((ROLL, "roll"), (PITCH, "pitch"), (YAW, "yaw"), (JITTER, "jitter µs"),
                           (COMPUTE, "compute µs"), (DROPS, "drops")):
            rec.log(path, rr.SeriesLines(names=[name]), static=True)
        for path, name in ((SPEED, "speed"), (TURN, "turn")):
            rec.log(path, rr.SeriesLines(names=[f"{name} command", f"{name} ramped"]), static=True)
        rec.log(TEMPERATURE, rr.SeriesLines(names=[f"{n} °C" for n in self.model.names]),
                static=True)
        for path, names in ((HEADING, ["heading (gyro)", "heading, cycle mean"]),
                            (YAW_RATE, ["yaw rate set-point", "yaw rate, cycle mean"]),
                            (EFFORT, ["turn effort"])):
            rec.log(path, rr.SeriesLines(names=names), static=True)
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self._model is not None:
            self._model.tree.log_urdf_to_recording(rec)

    # --- drain thread -----------------------------------------------------------------------
    def _drain(self) -> None:
        q, batch, due = self._queue, [], math.inf
        saving = self.kind == "save"
        size = self.cfg.save_batch if saving else self.cfg.batch
        flush_s = self.cfg.save_flush_s if saving else self.cfg.flush_s
        poll = min(0.05, flush_s)
        while True:
            stopping = self._stop.wait(poll)
            while True:
                try:
                    item = q.popleft()
                except IndexError:
                    break
                if isinstance(item, TickRecord):
                    if not batch:
                        due = time.monotonic() + flush_s
                    batch.append(item)
                    if len(batch) >= size:
                        self._send(batch)
                        batch, due = [], math.inf
                else:  # an event: the ticks before it go first
                    self._send(batch)
                    batch, due = [], math.inf
                    self._send_event(*item)
            if stopping or time.monotonic() >= due:
                self._send(batch)
                batch, due = [], math.inf
            if stopping:
                return

    def _send_event(self, now: tuple[int, float], text: str) -> None:
        rr, rec = self._rr, self._rec
        try:
            rec.set_time("tick", sequence=int(now[0]))
            rec.set_time("sim_time", duration=float(now[1]))
            rec.log(EVENTS, rr.TextLog(text, level=rr.TextLogLevel.INFO))
        except Exception:
            self.errors += 1
            log.exception("telemetry: event not logged")

    def _send(self, recs: list[TickRecord]) -> None:
        if not recs:
            return
        try:
            self._send_columns(recs)
            self.sent += len(recs)
        except Exception:
            self.errors += 1
            log.exception("telemetry: batch of %d ticks not logged", len(recs))

    def _send_columns(self, recs: list[TickRecord]) -> None:
        rr, rec = self._rr, self._rec
        n = len(recs)
        tick = np.fromiter((r.tick for r in recs), np.int64, n)
        t = np.fromiter((r.t for r in recs), float, n)
        X = np.stack([r.x for r in recs])
        Y = np.stack([r.y for r in recs])
        QT = np.stack([r.q_target for r in recs])
        QM = np.stack([r.q_meas for r in recs])
        IMU = np.stack([r.imu for r in recs])
        P = np.stack([r.pose for r in recs])
        valid = np.fromiter((bool(r.pose_valid) for r in recs), bool, n)
        idx = [rr.TimeColumn("tick", sequence=tick), rr.TimeColumn("sim_time", duration=t)]

        def scalars(path, values):
            self._put(path, idx, rr.Scalars.columns(scalars=np.asarray(values).reshape(n, -1)))

        scalars(CPG_X, X)
        scalars(CPG_Y, Y)
        for i, limb in enumerate(gaits.LIMBS):
            self._strips(PHASE.format(limb=limb), idx, np.stack([X[:, i], Y[:, i]], axis=1))
        k0, m = self._model_k, self._model_every
        self._model_k = k0 + n
        rows = np.flatnonzero((k0 + np.arange(n)) % m == 0) if m > 1 else slice(None)
        thin = [rr.TimeColumn("tick", sequence=tick[rows]),
                rr.TimeColumn("sim_time", duration=t[rows])] if m > 1 else idx
        some = m == 1 or rows.size > 0
        for i, name in enumerate(self.model.names):
            if m == 1 or name in self._viewed:
                scalars(JOINT.format(joint=name), np.stack([QT[:, i], QM[:, i]], axis=1))
            elif some:  # not in the default view: thinned like the model
                self._put(JOINT.format(joint=name), thin, rr.Scalars.columns(
                    scalars=np.stack([QT[rows, i], QM[rows, i]], axis=1)))
        deg = np.degrees(IMU)
        scalars(ROLL, deg[:, 0])
        scalars(PITCH, deg[:, 1])
        scalars(YAW, deg[:, 2])
        self._strips(PITCH_ROLL, idx, deg[:, [1, 0]])
        scalars(SPEED, [[r.speed_cmd, r.speed] for r in recs])
        scalars(TURN, [[r.turn_cmd, r.turn] for r in recs])
        st = np.array([r.steering for r in recs], dtype=float)
        scalars(HEADING, st[:, 0:2])
        scalars(YAW_RATE, st[:, 2:4])
        scalars(EFFORT, st[:, 4])
        scalars(JITTER, [r.jitter_us for r in recs])
        scalars(COMPUTE, [r.compute_us for r in recs])
        self._put(DROPS, [rr.TimeColumn("tick", sequence=tick[-1:]),
                                 rr.TimeColumn("sim_time", duration=t[-1:])],
                         rr.Scalars.columns(scalars=[float(self.drops)]))
        self._send_pose(tick, t, P, IMU, valid)
        self._send_temperature(recs, tick, t)
        if self._model is not None and some:
            qm = QM[rows]
            for i, name, joint in self._model.joints:
                self._put(JOINT_TF.format(joint=name), thin,
                          joint.compute_transform_columns(qm[:, i], clamp=False))

    def _send_temperature(self, recs: list[TickRecord], tick: np.ndarray, t: np.ndarray) -> None:
        """The rows at least TEMPERATURE_S of robot time apart (time back: a new robot)."""
        rows, last = [], self._temp_t
        for k, r in enumerate(recs):
            if r.temperature is not None and not last <= r.t < last + TEMPERATURE_S - 1e-9:
                rows.append(k)
                last = r.t
        self._temp_t = last
        if rows:
            rr = self._rr
            self._put(TEMPERATURE, [rr.TimeColumn("tick", sequence=tick[rows]),
                                    rr.TimeColumn("sim_time", duration=t[rows])],
                      rr.Scalars.columns(scalars=np.stack([recs[k].temperature for k in rows])))

    def _put(self, path: str, idx, columns) -> None:
        if self.gate is not None:
            self.gate()  # stay out of the control loop's busy window (crawld.daemon.loop.quiet_gate)
        self._rec.send_columns(path, idx, columns)
        # Hand the GIL over between entities: a control thread waiting for it then waits at
        # most one send_columns call, not the interpreter's 5 ms switch interval.
        time.sleep(0)

    def _strips(self, path: str, idx, pts: np.ndarray) -> None:
        self._put(path, idx, self._rr.LineStrips2D.columns(
            strips=_segments(self._prev.get(path), pts)))
        self._prev[path] = pts[-1]

    def _send_pose(self, tick: np.ndarray, t: np.ndarray, P: np.ndarray, IMU: np.ndarray,
                   valid: np.ndarray) -> None:
        """The model follows the measured pose; without one (a real NAO) it stays where it last
        was, tilted by the IMU, so the 3D view still shows the attitude."""
        rr, rec, n = self._rr, self._rec, len(P)
        trans, quat = P[:, :3].copy(), P[:, 3:7].copy()
        if not valid.all():
            last = np.maximum.accumulate(np.where(valid, np.arange(n), -1))  # last valid row
            trans[~valid] = np.where((last[~valid] >= 0)[:, None], P[np.maximum(last[~valid], 0), :3],
                                     self._last_pos)
            quat[~valid] = quat_from_rpy(IMU[~valid])
        self._last_pos = trans[-1].copy()
        root = self._model.root if self._model is not None else "torso"
        self._put(POSE, [rr.TimeColumn("tick", sequence=tick), rr.TimeColumn("sim_time", duration=t)],
                         rr.Transform3D.columns(translation=trans, quaternion=quat,
                                                parent_frame=[WORLD_FRAME] * n, child_frame=[root] * n))
        if valid.any():
            self._put(TORSO, [rr.TimeColumn("tick", sequence=tick[valid]),
                                     rr.TimeColumn("sim_time", duration=t[valid])],
                             rr.Points3D.columns(positions=P[valid, :3]))


def start(spec: str | None, cfg, robot: str = "nao",
          lossless: bool = False, model: robots.Robot | None = None) -> Telemetry | None:
    """Telemetry for a --rerun SPEC (None/"off" → None), printing where a user can watch."""
    if not spec or spec == "off":
        return None
    t = Telemetry(spec, cfg, robot, lossless, model)
    if t.url:
        print(f"rerun: web viewer {t.url}", flush=True)
    if t.grpc_url:
        print(f"rerun: native viewer: rerun {t.grpc_url}", flush=True)
    return t
