"""Coupling presets of the 4-cell network (Fig 2, eq 5) for the gaits of its symmetries.

A gait is a set of desired phase lags of RArm, LLeg, RLeg behind LArm (degrees, from swing-onset
timing). Cell phase θ_i is the angle of (x_i, y_i), turning counter-clockwise; a limb that
lags LArm by L degrees sits at θ_i = θ_LArm − L. The coupling of eq 5, generalised to any lag,
is

    ẏ_i += Σ_j (ky_ij·y_j + kx_ij·x_j),   ky_ij = k·cos φ_ij,  kx_ij = k·sin φ_ij,
    φ_ij = θ_i − θ_j (desired),

which is k·sin(θ_j + φ_ij): it pulls y_i toward the y cell j would have at i's target phase.
For lags of 0 or 180° it reduces to the paper's k_ij·y_j with k_ij = ±k (kx = 0): the crawl of
Fig 2 is +k between the diagonal pairs (LArm–RLeg, RArm–LLeg) and −k between the other four.

The gait sets only the coupling. The duty factor stays with ω_stance/ω_swing (and the speed
command scales both), so `trot` has the crawl's lags: set omega_stance = omega_swing for a
0.5-duty trot. Changing the duty with the gait would make a gait switch also change the
cadence, which the speed command owns.
"""

from __future__ import annotations

import math

import numpy as np

# The four CPG cells in the paper's order (Fig 2); a robot maps each to its joints
# (crawld.robots.Robot.main_joint, map_index).
LIMBS: tuple[str, ...] = ("LArm", "RArm", "LLeg", "RLeg")

# Lag of each limb behind LArm, degrees (LArm is 0).
LAGS: dict[str, dict[str, float]] = {
    # Fig 2: diagonals in phase, ipsilateral and left/right limbs half a period apart.
    "crawl": {"RArm": 180.0, "LLeg": 180.0, "RLeg": 0.0},
    # Same symmetry as crawl (the paper calls crawling trot-like); duty from the omegas.
    "trot": {"RArm": 180.0, "LLeg": 180.0, "RLeg": 0.0},
    # Ipsilateral limbs in phase, left/right half a period apart.
    "pace": {"RArm": 180.0, "LLeg": 0.0, "RLeg": 180.0},
    # Fore pair in phase, hind pair in phase, fore/hind half a period apart.
    "bound": {"RArm": 0.0, "LLeg": 180.0, "RLeg": 180.0},
    # Lateral-sequence 4-beat walk LArm → RLeg → RArm → LLeg, a quarter period apart.
    "walk": {"RArm": 180.0, "LLeg": 270.0, "RLeg": 90.0},
}

NAMES: tuple[str, ...] = tuple(LAGS)


def _check(name: str) -> None:
    if name not in LAGS:
        raise ValueError(f"gait = {name!r}: allowed: {', '.join(NAMES)}")


def expected_lags(name: str) -> dict[str, float]:
    """Desired lags of RArm, LLeg, RLeg behind LArm in degrees, in [0, 360)."""
    _check(name)
    return dict(LAGS[name])


def coupling(name: str, k: float) -> tuple[np.ndarray, np.ndarray]:
    """(kx, ky), 4×4 in LIMBS order, zero diagonal: eq 5's k_ij generalised to any lag."""
    _check(name)
    if not (math.isfinite(k) and k >= 0):
        raise ValueError(f"cpg.k = {k!r}: allowed: finite and >= 0")
    lag = np.radians([0.0] + [LAGS[name][limb] for limb in LIMBS[1:]])
    theta = -lag  # a limb lagging by L sits L behind in phase
    phi = theta[:, None] - theta[None, :]  # φ_ij = θ_i − θ_j
    kx = k * np.sin(phi)
    ky = k * np.cos(phi)
    # Exact zeros/±k for the 0/180° lags (sin π is 1.2e-16, not 0).
    kx = np.round(kx, 12) + 0.0
    ky = np.round(ky, 12) + 0.0
    np.fill_diagonal(kx, 0.0)
    np.fill_diagonal(ky, 0.0)
    return kx, ky
