"""The extended NAO CPG architecture (Fig 4 right, §II-D): the four cells → every joint. Pure.

ShoulderPitch / HipPitch follow their cell's x (x = +1 limb forward; on NAO a lower pitch
moves the hand / knee forward). The map is written in NAO's joint senses; a robot whose joint
turns the other way (iCub: a higher hip pitch moves the knee forward) says so in its
role_sign, which multiplies that joint's displacement from the posture (×1 changes nothing). ShoulderRoll and HipRoll are driven by their main joint's
cell through a phase relation (config `*_roll_phase`). The elbow follows the Gaussian of eq 8
in the cell's y, so the hand lifts in swing; the same Gaussian in the leg cell's y abducts
HipRoll and folds KneePitch (`knee_lift_*`), so the knee pad leaves the floor in swing instead
of being dragged forward (it sticks on a grippy floor: docs/gait.md, "Floors"). Ankles and
head hold the crawl posture.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.config import ExtendedConfig

ARM = [0, 1]  # cells LArm, RArm
LEG = [2, 3]  # cells LLeg, RLeg
# The joints the map drives (Fig 4 right), each a left and a right one: a robot's map_index
# (crawld.robots.Robot) lists their body-order indices as L, R of each role in this order.
ROLES = ("ShoulderPitch", "HipPitch", "ElbowRoll", "ShoulderRoll", "HipRoll", "KneePitch")
# (L, R) rows of map_index of each role
SHOULDER_PITCH, HIP_PITCH, ELBOW_ROLL, SHOULDER_ROLL, HIP_ROLL, KNEE_PITCH = (
    slice(2 * i, 2 * i + 2) for i in range(len(ROLES)))
SIDE = np.array([1.0, -1.0])  # left/right mirror of roll joints: + is outward on both sides


def elbow_gaussian(y: np.ndarray, omega: float, mu: float, gamma: float, tau: float) -> np.ndarray:
    """eq 8: γ·exp(−√ω (y − y_swing)² / τ), centred on the middle of swing y_swing = −√μ."""
    return gamma * np.exp(-math.sqrt(omega) * (y + math.sqrt(mu)) ** 2 / tau)


def roll_signal(x: np.ndarray, y: np.ndarray, phase: str, mu: float = 1.0) -> np.ndarray:
    """The main cell's oscillation a roll joint follows, in units of the amplitude √μ:
    `swing` max(0, −y) (outward only while the limb swings), `x` (outward when forward),
    `y` (outward in stance, inward in swing)."""
    r = math.sqrt(mu)
    if phase == "swing":
        return np.maximum(0.0, -y) / r
    if phase == "x":
        return x / r
    if phase == "y":
        return y / r
    raise ValueError(f"roll phase = {phase!r}: allowed: swing, x, y")


def joint_targets(
    robot,
    x: np.ndarray,
    y: np.ndarray,
    posture: np.ndarray,
    cfg: ExtendedConfig,
    omega_swing: float,
    mu: float = 1.0,
    al: float | None = None,
    ar: float | None = None,
    stride: tuple[float, float] = (1.0, 1.0),
    sweep: float = 0.0,
) -> np.ndarray:
    """Body-order joint targets (rad) for cell states x, y (order LArm, RArm, LLeg, RLeg) of
    robot (a crawld.robots.Robot: which joints play each role, their range).
    al, ar: hip-roll amplitudes (eq 9; default cfg.hip_roll_amp); stride: (left, right)
    multipliers of the pitch strokes (the `stride` turning method); sweep: rad of ShoulderRoll
    per unit x on both arms in the same sense (+ = left), so the hands sweep sideways in stance
    and turn the body (the steering loop's actuator in the slow crawl, crawld.core.turning)."""
    q = posture.copy()
    m, g = robot.map_index, robot.role_sign  # g: each joint's sense against NAO's (±1)
    sp, hp, er = m[SHOULDER_PITCH], m[HIP_PITCH], m[ELBOW_ROLL]
    sr, hr, kp = m[SHOULDER_ROLL], m[HIP_ROLL], m[KNEE_PITCH]
    gsp, ghp, ger = g[SHOULDER_PITCH], g[HIP_PITCH], g[ELBOW_ROLL]
    gsr, ghr, gkp = g[SHOULDER_ROLL], g[HIP_ROLL], g[KNEE_PITCH]
    k = np.asarray(stride, dtype=float)
    q[sp] = posture[sp] + gsp * -(cfg.shoulder_amp * k * x[ARM])
    q[hp] = posture[hp] + ghp * -(cfg.hip_amp * k * x[LEG])
    lift = cfg.elbow_gain * elbow_gaussian(y[ARM], omega_swing, mu, cfg.gamma, cfg.tau)
    q[er] = posture[er] + ger * -(SIDE * lift)  # NAO: L bends negative, R positive
    q[sr] = posture[sr] + gsr * (SIDE * cfg.shoulder_roll_amp * roll_signal(
        x[ARM], y[ARM], cfg.shoulder_roll_phase, mu)) + gsr * (sweep * x[ARM] / math.sqrt(mu))
    a = np.array([cfg.hip_roll_amp if al is None else al, cfg.hip_roll_amp if ar is None else ar])
    q[hr] = posture[hr] + ghr * (SIDE * a * roll_signal(x[LEG], y[LEG], cfg.hip_roll_phase, mu))
    if cfg.knee_lift_roll or cfg.knee_lift_knee:
        knee = knee_lift(y[LEG], omega_swing, mu, cfg.knee_lift_tau)
        q[hr] += ghr * (SIDE * cfg.knee_lift_roll * knee)  # abduct: outward on both sides
        q[kp] += gkp * (cfg.knee_lift_knee * knee)  # shin folded up (HipPitch left alone:
        # measured_x reads it back as the leg cell's x for eq 7)
    return robot.clip(q)


def knee_lift(y: np.ndarray, omega: float, mu: float, tau: float) -> np.ndarray:
    """The leg's swing gate, 0 … 1: eq 8's Gaussian (γ = 1) in the leg cell's y, centred on
    mid-swing. With the thigh near vertical under the hip the knee pad is the leg's lowest
    point through the whole stroke, so only a swing-gated term takes it off the floor."""
    return elbow_gaussian(y, omega, mu, 1.0, tau)


def measured_x(robot, q_meas: np.ndarray, posture: np.ndarray, cfg: ExtendedConfig,
               stride: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Invert the pitch map: the cells' x as read from the measured main-joint angles (eq 7
    "x_i obtained via the angle sensor")."""
    k = np.asarray(stride, dtype=float)
    sp, hp = robot.map_index[SHOULDER_PITCH], robot.map_index[HIP_PITCH]
    g = robot.role_sign
    xa = g[SHOULDER_PITCH] * (posture[sp] - q_meas[sp]) / np.maximum(cfg.shoulder_amp * k, 1e-6)
    xl = g[HIP_PITCH] * (posture[hp] - q_meas[hp]) / np.maximum(cfg.hip_amp * k, 1e-6)
    return np.array([xa[0], xa[1], xl[0], xl[1]])
