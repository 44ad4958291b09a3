"""The config's sections as typed pydantic models: one per concern, each field with its
default, its range and the equation or reason behind it (config/default.toml restates them)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

PI = math.pi


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class RobotConfig(_Section):
    name: str = Field("nao", pattern=r"^[A-Za-z0-9_-]+$", description="key prefix crawl/{name}/")
    model: str = Field("nao", description="the robot driven: a folder of crawld/robots/")

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        if v not in robot_models():
            raise ValueError(f"allowed: {', '.join(robot_models())}")
        return v


ROBOTS_DIR = Path(__file__).resolve().parent.parent / "robots"


def robot_models() -> list[str]:
    """The robot folders shipped with crawld (crawld/robots/<name>/__init__.py), read from the
    file tree: the config names them without importing the robots package (which imports the
    core, which imports the config)."""
    return sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / "__init__.py").is_file())


def robot_defaults(model: str) -> dict:
    """The robot folder's own config defaults (crawld/robots/<model>/defaults.toml, if any): a
    TOML of sections and keys like config/default.toml, laid under the user's file and --set."""
    f = ROBOTS_DIR / model / "defaults.toml"
    return tomllib.loads(f.read_text()) if f.is_file() else {}


class CpgConfig(_Section):
    """Modified Hopf cells (eq 1–3) in the 4-cell network (eq 4–6); see docs/cpg.md."""

    a: float = Field(2.0, gt=0, le=1000, description="eq 4: convergence rate of x")
    b: float = Field(5.0, gt=0, le=1000, description="eq 5: convergence rate of y")
    c: float = Field(100.0, gt=0, le=10000, description="eq 6: sigmoid steepness (f in eq 3)")
    mu: float = Field(1.0, gt=0, le=100, description="eq 4–5: amplitude squared (u)")
    omega_stance: float = Field(5.372, gt=0, le=200, description="eq 6: rad/s while y > 0")
    omega_swing: float = Field(13.734, gt=0, le=200, description="eq 6: rad/s while y < 0")
    # 1.25, not 1: from 300 random starts k = 1 left one run 10.6° off the crawl after 3
    # cycles; 1.25 keeps all within 1.2°. Larger k stops the network at lower speeds.
    k: float = Field(1.25, ge=0, le=50, description="eq 5: coupling weight |k_ij|")
    dt: float = Field(0.001, gt=0, le=0.01, description="fixed integration step, s (RK4)")
    gait: Literal["crawl", "trot", "pace", "bound", "walk"] = "crawl"


class FeedbackConfig(_Section):
    """Sensory feedback f1, f2 of eq 7."""

    fast: bool = Field(True, description="eq 7 fast transition (−sign(x)F on ẋ)")
    stop: bool = Field(True, description="eq 7 stop transition (ẏ cancelled)")
    stop_x: bool = Field(True, description="stop transition also holds x (§II-C: no pitch)")
    F: float = Field(4.71, ge=0, le=1000, description="eq 7: fast-transition gain (paper: 50)")
    measured: bool = Field(True, description="x for eq 7 from measured joint angles")


class ExtendedConfig(_Section):
    """The extended NAO map (Fig 4 right, eq 8): CPG cells → all joints."""

    shoulder_amp: float = Field(0.165, ge=0, le=1.0, description="ShoulderPitch rad per unit x")
    hip_amp: float = Field(0.329, ge=0, le=1.0, description="HipPitch rad per unit x")
    gamma: float = Field(0.1, ge=0, le=10, description="eq 8: elbow Gaussian amplitude")
    tau: float = Field(2.47, gt=0, le=100, description="eq 8: elbow Gaussian width")
    elbow_gain: float = Field(7.42, ge=0, le=100, description="rad of ElbowRoll per unit eq 8")
    shoulder_roll_amp: float = Field(0.0, ge=0, le=0.5, description="ShoulderRoll amplitude, rad")
    shoulder_roll_phase: Literal["swing", "x", "y"] = Field(
        "swing", description="ShoulderRoll follows max(0,−y), x or y of its arm cell")
    hip_roll_amp: float = Field(0.141, ge=0, le=0.25, description="HipRoll amplitude (Al=Ar)")
    hip_roll_phase: Literal["swing", "x", "y"] = Field(
        "x", description="HipRoll follows max(0,−y), x or y of its leg cell")
    # Knee lift in swing: eq 8's Gaussian in the leg cell's y (as the elbow's in its arm
    # cell's), on the leg joints Fig 4 (right) couples to HipPitch; 0 = off, the knee drags.
    knee_lift_roll: float = Field(0.0, ge=0, le=0.5, description="Fig 4 / eq 8: HipRoll "
                                  "abduction at mid-swing, rad")
    knee_lift_knee: float = Field(0.0, ge=0, le=0.5, description="Fig 4 / eq 8: KneePitch "
                                  "extra flexion at mid-swing, rad")
    knee_lift_tau: float = Field(2.47, gt=0, le=100, description="eq 8: τ of the leg Gaussian")


class GripConfig(_Section):
    """Knee lift on demand (crawld.core.grip): the lift that keeps the crawl up on grippy floors
    blurs the limit cycle on the others, so it is switched in only when the torso's pitch range
    per gait cycle says the knee sticks."""

    auto: bool = Field(True, description="switch the knee lift in on a gripping floor")
    pitch_range_rad: float = Field(0.13, gt=0, le=1.5, description="IMU pitch range within one "
                                   "gait cycle above which the knee sticks, rad")
    cycles: int = Field(2, ge=1, le=20, description="that many cycles in a row switch the lift in")
    lift_roll: float = Field(0.5, ge=0, le=0.5, description="extended.knee_lift_roll then, rad")
    lift_knee: float = Field(0.25, ge=0, le=0.5, description="extended.knee_lift_knee then, rad")
    lift_tau: float = Field(3.5, gt=0, le=100, description="extended.knee_lift_tau then")
    hip_pitch: float = Field(-0.87, ge=-1.53, le=0.48, description="the crawl posture's HipPitch "
                             "then (thigh vertical), rad")


class TurnConfig(_Section):
    """Turning (eq 9) and the closed steering loop (crawld.core.steering): turn ∈ [−1, 1] is a
    yaw-rate set-point turn × max_rate_dps, tracked from the gyroscope; "open" is the paper's
    eq 9 mapping of turn to Al, Ar (and/or stride asymmetry, by `method`)."""

    control: Literal["closed", "open"] = Field(
        "closed", description="closed: yaw-rate loop on the gyro; open: the paper's eq 9 map")
    # open loop: hiproll (the paper's) turns ±50° in 30 s at speed 1; stride/both spin near in
    # place. Closed loop: the channel the effort drives (crawld.core.turning.allocate): hiproll
    # then stride beyond one unit (NAO), stride alone (the iCub: its hip rolls turn it the wrong
    # way), or both
    method: Literal["hiproll", "stride", "both"] = Field(
        "hiproll", description="what turns: hip-roll amplitudes (eq 9), stride asymmetry, or both")
    diff_max: float = Field(0.1, ge=0.02, le=0.2, description="eq 9: |Al − Ar| at |turn| = 1")
    stride_gain: float = Field(0.4, ge=0, le=1, description="stride shortening at |turn| = 1, "
                               "and per unit of closed-loop effort")
    # yaw-rate set-point at |turn| = 1, °/s, by speed: [[speed, °/s], ...] interpolated; a single
    # number = every speed. At most 80 % of the worst seed's measured reach (the effort pinned at
    # its bound, docs/gait.md "Reach") and of what the tracking runs verified.
    max_rate_dps: float | list[tuple[float, float]] = Field(
        [(0.3, 0.6), (0.4, 1.3), (0.45, 1.2), (0.5, 2.0), (1.3, 2.0), (1.6, 1.5)],
        description="°/s at |turn| = 1 by speed")
    kp: float = Field(0.35, ge=0, le=10, description="effort per ° of heading error")
    # the feedback gains kp, ki times this, by speed: [[speed, factor], ...] interpolated, or one
    # number (every speed); the set-point feed-forward kff is not scaled
    # (speed 1.6 lurches: its cycle-mean heading jumps ±5° cycle to cycle, and the full gains
    # chase that; 0.6 there halves the tracking misses, docs/gait.md; at 1.1–1.15 the full gains
    # break into a limit cycle, the effort bang-bang between its bounds and the rate 23 % short)
    gain_by_speed: float | list[tuple[float, float]] = Field(
        [(1.05, 1.0), (1.1, 0.6), (1.15, 0.6), (1.2, 1.0), (1.3, 1.0), (1.6, 0.6)],
        description="factor on kp and ki by speed")
    ki: float = Field(0.1, ge=0, le=10, description="effort per °·s of heading error")
    kff: float = Field(0.3, ge=0, le=10, description="effort per °/s of set-point")
    lead_deg: float = Field(10.0, gt=0, le=90, description="the reference leads the heading by "
                            "at most this (no wind-up while saturated), °")
    # hiproll: effort |u| ≤ 1 moves Al/Ar (eq 9, up to diff_max); beyond, up to
    # 1 + stride_max/stride_gain, the inner strokes shorten too (where hip roll alone cannot reach
    # the rate); stride: they shorten from the first unit, up to stride_max/stride_gain
    stride_max: float = Field(0.4, ge=0, le=1, description="largest stride shortening the loop "
                              "uses (by hiproll beyond hip roll, 0 = hip roll only)")
    # below this speed stride asymmetry turns the crawl right whatever its side (open-loop
    # table in docs/gait.md): the loop steers by hip roll alone there
    stride_min_speed: float = Field(0.5, ge=0, le=10, description="no stride steering below")
    # where neither hip roll nor stride steers (the slow crawl) or the lurch drowns them (1.6):
    # the arms sweep sideways in stance, ShoulderRoll += sweep·x on both arms in the same sense
    # (extended.joint_targets); rad at |effort| = 1 by speed, [[speed, rad], ...] interpolated,
    # or one number (every speed)
    sweep_max: float | list[tuple[float, float]] = Field(
        [(0.45, 0.05), (0.5, 0.0), (1.5, 0.0), (1.6, 0.01)],
        description="ShoulderRoll sweep at |effort| = 1 by speed, rad")

    # steering_saturated (status, sim summary) judges the last this-many seconds of steady
    # steering at one set-point (crawld.core.saturation): at 20 s, a 40 s run's second half
    saturation_window_s: float = Field(20.0, ge=2, le=600, description="steering_saturated "
                                       "judges this much steady steering, s")

    @model_validator(mode="after")
    def _curves(self):
        if self.method == "stride" and (self.stride_gain <= 0 or (
                self.control == "closed" and self.stride_max <= 0)):
            raise ValueError(f"stride_gain = {self.stride_gain}, stride_max = {self.stride_max} "
                             "with method = stride: allowed: > 0 (the stride is what turns)")
        for name, unit, top in (("max_rate_dps", "°/s", 90.0), ("gain_by_speed", "factor", 10.0),
                                ("sweep_max", "rad", 0.2)):
            pts = getattr(self, name)
            if isinstance(pts, list):
                if not pts or any(not (math.isfinite(s) and math.isfinite(r) and 0 <= r <= top)
                                  for s, r in pts):
                    raise ValueError(f"{name}: expected [[speed, {unit} in 0..{top:g}], ...], "
                                     "non-empty")
                if any(b[0] <= a[0] for a, b in zip(pts, pts[1:])):
                    raise ValueError(f"{name}: speeds must increase")
            elif not (math.isfinite(pts) and 0 <= pts <= top):
                raise ValueError(f"{name}: expected 0..{top:g} {unit} or [[speed, {unit}], ...]")
        return self


class ImuConfig(_Section):
    """Heading and yaw-rate estimation (crawld.core.heading) from the gyroscope and IMU angles."""

    bias_tau_s: float = Field(5.0, gt=0, le=3600, description="gyro bias averaging while still, s")
    calibrate_s: float = Field(2.0, ge=0, le=60, description="the crawl posture is held still "
                               "until the bias has been averaged this long, s (0 = no wait)")
    still_dq: float = Field(0.05, gt=0, le=10, description="still: every |joint velocity| below, rad/s")
    still_gyro_dps: float = Field(3.0, gt=0, le=100, description="still: |gyro − bias| below, °/s")
    window_cycles: int = Field(1, ge=1, le=10, description="gait cycles the means span, at least")
    window_min_s: float = Field(1.0, ge=0, le=30, description="... and whole cycles at least this long, s")
    window_max_s: float = Field(6.0, gt=0, le=60, description="longest window of the means, s")


class CommandConfig(_Section):
    """Allowed ranges and ramps of the zenoh commands."""

    # The stable range measured with `crawld sweep` (docs/gait.md): below 0.3 the CPG stops
    # oscillating, above 1.6 the crawl stalls while turning. 0 (hold still) is always allowed.
    speed_min: float = Field(0.3, ge=0, le=10, description="lowest non-zero cmd/speed")
    speed_max: float = Field(1.6, ge=0, le=10, description="highest cmd/speed")
    # cmd/vel vx → speed: the measured steady speed of the straight crawl (m/s) at each speed
    # multiplier, interpolated; regenerate with `crawld sweep` (docs/gait.md)
    # (closed steering loop, turn 0, 40 s, seeds 1-3; above 1.3 the crawl gets no faster)
    speed_curve: list[tuple[float, float]] = Field(
        [(0.3, 0.035), (0.6, 0.072), (1.0, 0.124), (1.3, 0.156)],
        description="[[speed, m/s], ...], both increasing")
    speed_rate: float = Field(0.5, gt=0, le=100, description="ramp of speed, 1/s")
    turn_rate: float = Field(1.0, gt=0, le=100, description="ramp of turn, 1/s")
    gait_blend_s: float = Field(2.0, gt=0, le=60, description="coupling blend time on gait change")

    @model_validator(mode="after")
    def _range(self):
        if self.speed_min > self.speed_max:
            raise ValueError("speed_min must be <= speed_max")
        c = self.speed_curve
        if len(c) < 2 or any(b[0] <= a[0] or b[1] <= a[1] for a, b in zip(c, c[1:])):
            raise ValueError("speed_curve: expected [[speed, m/s], ...], 2 or more, both increasing")
        return self


class LoopConfig(_Section):
    """The control loop's clock and its real-time set-up (crawld.daemon.loop, crawld.rt)."""

    rate_hz: float = Field(100.0, ge=10, le=1000)
    # 300 µs covers this box's clock_nanosleep wake-up latency under load (p99 ~140 µs,
    # max ~270 µs measured); see docs/benchmarks.md "Control loop".
    spin_us: float = Field(300.0, ge=0, le=5000, description="busy-wait before each deadline")
    # Asked for by default and used when the OS allows it: under load, SCHED_OTHER wakes the
    # loop milliseconds late (p99 3 ms here), SCHED_FIFO keeps it within the spin.
    rt_priority: int = Field(10, ge=0, le=99, description="SCHED_FIFO priority, 0 = don't ask")
    # The loop needs the GIL; a helper thread (zenoh's callbacks, state, telemetry) holding it
    # and preempted by another process stalls the loop however high its priority. At SCHED_FIFO
    # below the loop, a GIL holder is preempted only by real-time threads above it.
    helper_rt_priority: int = Field(0, ge=0, le=98, description=(
        "SCHED_FIFO priority of the process's other threads, below rt_priority; 0 = SCHED_OTHER "
        "(as with rt_priority 0)"))
    cpu: int = Field(-1, ge=-1, le=1023, description="pin the loop to this CPU, -1 = no")
    mlockall: bool = False
    gc_freeze: bool = Field(True, description="freeze and disable the GC inside the loop")
    gil_switch_us: float = Field(200.0, ge=50, le=5000, description=(
        "Python thread switch interval: how long the loop may wait for the GIL (default 5 ms)"))

    @model_validator(mode="after")
    def _helpers_below_the_loop(self):
        # (with rt_priority 0 the loop is not real-time and the helpers stay SCHED_OTHER too)
        if self.rt_priority > 0 and self.helper_rt_priority >= self.rt_priority:
            top = (f"1 … rt_priority − 1 = {self.rt_priority - 1}" if self.rt_priority > 1
                   else "nothing else while rt_priority = 1")
            raise ValueError(f"helper_rt_priority = {self.helper_rt_priority}: allowed: 0, or {top}")
        return self


class DaemonConfig(_Section):
    bridge_timeout_ms: float = Field(100.0, ge=5, le=10000)
    posture_s: float = Field(2.0, gt=0, le=60, description="interpolate to the crawl posture")
    # rest and getting up play the keyframes of crawld/robots/nao/posture.py (REST, GETUP) over these
    rest_s: float = Field(5.0, gt=0, le=60, description="lower from hands and knees to the "
                          "belly (robot.rest), s")
    rest_relax_s: float = Field(1.0, gt=0, le=30, description="then ramp stiffness to 0, s")
    getup_s: float = Field(10.0, gt=0, le=120, description="`start` lying prone: back up to "
                           "hands and knees (robot.getup), s")
    state_hz: float = Field(20.0, ge=1, le=200, description="rate of crawl/{robot}/state")
    autostart: bool = Field(False, description="start crawling once the bridge is up")
    jit: bool = Field(True, description="numba-compiled kernels; false: the same kernels "
                      "interpreted, without numba's LLVM in memory (crawld.core.jit)")


class SafetyConfig(_Section):
    slew_scale: float = Field(1.0, gt=0, le=1.0, description="per-tick slew = scale·vmax·dt")
    # Tilts from the IMU angles (crawld.core.safety.tilts). The key keeps its old name: it is the
    # lateral tilt (the torso's left-right axis above/below horizontal), not the Euler roll.
    max_roll_deg: float = Field(40.0, gt=0, le=90, description="|lateral tilt| beyond this → "
                                "fall, ° (any posture, also lying prone)")
    min_pitch_deg: float = Field(-20.0, ge=-180, le=180, description="forward tilt below this → "
                                 "fall, ° (57° on hands and knees)")
    max_pitch_deg: float = Field(75.0, ge=-180, le=180, description="forward tilt above this → "
                                 "fall while on hands and knees; beyond it is lying prone, °")
    contact_fall: bool = Field(True, description="torso/head on the ground counts as a fall")




class ProtectConfig(_Section):
    """The daemon's protection (crawld/core/protect.py): below the robot's own thresholds."""
    warn_c: float = Field(60.0, ge=0, le=150, description="hottest joint shown, °C")
    slow_c: float = Field(65.0, ge=0, le=150, description="cadence reduced from here, °C")
    rest_c: float = Field(70.0, ge=0, le=150, description="controlled rest, then fault, °C")
    resume_c: float = Field(55.0, ge=0, le=150, description="start allowed below this, °C")
    hysteresis_c: float = Field(2.0, ge=0, le=20, description="a state is left this far below")
    slow_min: float = Field(0.4, gt=0, le=1, description="speed multiplier at rest_c")
    battery_rest: float = Field(0.1, ge=0, le=1, description="charge below this → rest")

    @model_validator(mode="after")
    def _order(self):
        if not self.resume_c < self.warn_c <= self.slow_c < self.rest_c:
            raise ValueError("need protect.resume_c < warn_c <= slow_c < rest_c")
        return self




class ZenohConfig(_Section):
    listen: list[str] = ["tcp/127.0.0.1:7447"]
    connect: list[str] = []
    bridge_listen: list[str] = ["tcp/127.0.0.1:7448"]
    config_file: str = Field("", description="zenoh json5 file, merged under the above")


class TelemetryConfig(_Section):
    """Rerun telemetry (crawld.telemetry.stream): off the control thread, bounded, dropping."""

    rerun: str = "off"
    decimation: int = Field(1, ge=1, le=1000, description="log every n-th tick")
    queue: int = Field(2048, ge=16, le=1_000_000, description="records held for the drain thread")
    batch: int = Field(100, ge=1, le=10_000, description="ticks per send_columns batch")
    flush_s: float = Field(1.0, gt=0, le=10, description="longest a logged tick waits to be sent")
    save_batch: int = Field(1000, ge=1, le=10_000, description="save=: ticks per batch (bigger "
                            "chunks: a smaller file and less CPU than a live view's batch)")
    save_flush_s: float = Field(10.0, gt=0, le=60, description="save=: longest a logged tick "
                                "waits to be written")
    urdf: str = Field("", description="URDF shown in 3D; empty = the robot model's own")
    grpc_port: int = Field(9876, ge=1, le=65535, description="--rerun serve: gRPC port")
    web_port: int = Field(9090, ge=1, le=65535, description="--rerun serve: web viewer port")
    trail_s: float = Field(3.0, gt=0, le=600, description="phase-portrait trail in the viewer, s")
    window_s: float = Field(20.0, gt=0, le=3600, description="time-series window in the viewer, s")
    entities: Literal["default", "full"] = Field(
        "default", description="default: /robot/joints/* and the /joints/* not in the default "
        "view every model_decimation-th logged tick; full: every entity every logged tick")
    model_decimation: int = Field(4, ge=1, le=1000, description="entities=default: "
                                  "/robot/joints/*, unviewed /joints/* every n-th logged tick")
    footer: Literal["close", "sink", "none"] = Field(
        "close", description="save=: close: stream without a footer (flat memory), add it at "
        "close with `rerun rrd filter`; sink: Rerun's file sink keeps a manifest of every "
        "chunk in memory (grows); none: no footer")
    serve_memory_mb: int = Field(16, ge=1, le=65536, description="--rerun serve: MiB of the "
                                 "run the gRPC server keeps for late viewers (oldest dropped)")


class Ros2Config(_Section):
    """`crawld ros2`, the ROS 2 gateway (crawld/ros2/, docs/ros2.md)."""

    # ros2_control's diff_drive_controller stops the base after 0.5 s without cmd_vel
    cmd_timeout_s: float = Field(0.5, gt=0, le=60, description="no cmd_vel this long: vx 0, "
                                 "wz 0, s")
