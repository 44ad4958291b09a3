"""The extended NAO CPG architecture (Fig 4 right, §II-D): the four cells → every joint. Pure.

ShoulderPitch / HipPitch follow their cell's x (x = +1 limb forward; on NAO a lower pitch
moves the hand / knee forward). ShoulderRoll and HipRoll are driven by their main joint's
cell. The elbow follows the Gaussian of eq 8 in the cell's y, so the hand lifts in swing.
Knees, ankles and head hold the crawl posture.
"""

from __future__ import annotations

import math

import numpy as np

from crawld import robot
from crawld.config import ExtendedConfig

_I = robot.INDEX
ARM = (0, 1)  # cells LArm, RArm
LEG = (2, 3)  # cells LLeg, RLeg
SHOULDER_PITCH = np.array([_I["LShoulderPitch"], _I["RShoulderPitch"]])
HIP_PITCH = np.array([_I["LHipPitch"], _I["RHipPitch"]])
ELBOW_ROLL = np.array([_I["LElbowRoll"], _I["RElbowRoll"]])
SHOULDER_ROLL = np.array([_I["LShoulderRoll"], _I["RShoulderRoll"]])
HIP_ROLL = np.array([_I["LHipRoll"], _I["RHipRoll"]])
SIDE = np.array([1.0, -1.0])  # left/right mirror of roll joints


def elbow_gaussian(y: np.ndarray, omega: float, mu: float, gamma: float, tau: float) -> np.ndarray:
    """eq 8: γ·exp(−√ω (y − y_swing)² / τ), centred on the middle of swing y_swing = −√μ."""
    return gamma * np.exp(-math.sqrt(omega) * (y + math.sqrt(mu)) ** 2 / tau)


def swing(y: np.ndarray) -> np.ndarray:
    """How far into swing a cell is (0 in stance, up to √μ at mid-swing)."""
    return np.maximum(0.0, -y)


def joint_targets(
    x: np.ndarray,
    y: np.ndarray,
    posture: np.ndarray,
    cfg: ExtendedConfig,
    omega_swing: float,
    mu: float = 1.0,
    al: float | None = None,
    ar: float | None = None,
    stride: tuple[float, float] = (1.0, 1.0),
) -> np.ndarray:
    """Body-order joint targets (rad) for cell states x, y (order LArm, RArm, LLeg, RLeg)."""
    q = posture.copy()
    k = np.asarray(stride)
    q[SHOULDER_PITCH] = posture[SHOULDER_PITCH] - cfg.shoulder_amp * k * x[list(ARM)]
    q[HIP_PITCH] = posture[HIP_PITCH] - cfg.hip_amp * k * x[list(LEG)]
    lift = cfg.elbow_gain * elbow_gaussian(y[list(ARM)], omega_swing, mu, cfg.gamma, cfg.tau)
    q[ELBOW_ROLL] = posture[ELBOW_ROLL] - SIDE * lift  # L bends negative, R positive
    q[SHOULDER_ROLL] = posture[SHOULDER_ROLL] + SIDE * cfg.shoulder_roll_amp * swing(y[list(ARM)])
    a = np.array([cfg.hip_roll_amp if al is None else al, cfg.hip_roll_amp if ar is None else ar])
    q[HIP_ROLL] = posture[HIP_ROLL] + SIDE * a * swing(y[list(LEG)])  # Al, Ar (eq 9)
    return robot.clip_to_limits(q)


def measured_x(q_meas: np.ndarray, posture: np.ndarray, cfg: ExtendedConfig,
               stride: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Invert the pitch map: the cells' x as read from the measured main-joint angles (eq 7
    "x_i obtained via the angle sensor")."""
    k = np.asarray(stride)
    xa = (posture[SHOULDER_PITCH] - q_meas[SHOULDER_PITCH]) / np.maximum(cfg.shoulder_amp * k, 1e-6)
    xl = (posture[HIP_PITCH] - q_meas[HIP_PITCH]) / np.maximum(cfg.hip_amp * k, 1e-6)
    return np.array([xa[0], xa[1], xl[0], xl[1]])
