"""The crawling tick compiled: measured x (eq 7), the CPG (eq 1–7, crawld.core.cpg's kernel),
the extended map (Fig 4 right, eq 8), the `engage` blend, the joint range and the slew limit,
written into preallocated arrays: `crawl_step` does all of it in one call.

The readable reference is crawld.core.extended (joint_targets, measured_x) and crawld.core.safety
(limit, slew_step); tests/test_tick_kernel.py checks these kernels against them over random
cell states, postures, Al/Ar, strides and knee-lift settings. They agree bit for bit except
where eq 8's exponential enters: NumPy evaluates np.exp on arrays with its own SIMD code
(AVX-512 on this machine), numba calls libm's exp, and the two differ by one ulp in a few per
cent of arguments (≤ 1 ulp of the Gaussian, ≈ 1e-16 rad of ElbowRoll/KneePitch). The commands
go out as float32, which hides that difference.

Why compiled: the same work in NumPy on 26-element vectors is ≈ 25 small array operations per
tick, each a few µs of interpreter and allocation (docs/benchmarks.md "Control tick"); the
kernels do it in a fraction of a µs, and numba's dispatch (≈ 0.1–0.25 µs per argument) is then
the cost, so arguments are grouped: constants of the map in one float64 array, joint indices in
one int64 array, the per-joint vectors passed as they are.

numba freezes globals into its cache and does not see changes in other files (numba#1833), so
nothing here reads a robot or crawld.config inside a kernel: joint indices (the robot's
map_index), limits and parameters are arguments, built from them at run time (`map_params`,
`cpg_params`). `crawl_step` calls crawld.core.cpg.integrate, so a cached crawl_step would
keep a stale copy of it after cpg.py changes: cpg.py's source hash is compiled in, and a
mismatch at import recompiles (`_fresh`).
"""

from __future__ import annotations

import hashlib
import inspect
import math

import numpy as np
from crawld.core.jit import njit

from crawld.config import CpgConfig, ExtendedConfig, FeedbackConfig
from crawld.core import cpg, extended
from crawld.core.cpg import OK, integrate

# Rows of a robot's map_index (L then R of each of extended.ROLES). Literals, not imported:
# a cached kernel would not see a change made in another file (numba#1833); checked below.
SHOULDER_PITCH, HIP_PITCH, ELBOW_ROLL, SHOULDER_ROLL, HIP_ROLL, KNEE_PITCH = 0, 2, 4, 6, 8, 10
assert (SHOULDER_PITCH, HIP_PITCH, ELBOW_ROLL, SHOULDER_ROLL, HIP_ROLL, KNEE_PITCH) == tuple(
    getattr(extended, n).start for n in ("SHOULDER_PITCH", "HIP_PITCH", "ELBOW_ROLL",
                                         "SHOULDER_ROLL", "HIP_ROLL", "KNEE_PITCH"))

# Slots of the map's parameter array, built by `map_params`.
(P_SHOULDER_AMP, P_HIP_AMP, P_GAMMA, P_TAU, P_ELBOW_GAIN, P_SHOULDER_ROLL_AMP,
 P_SHOULDER_ROLL_PHASE, P_HIP_ROLL_PHASE, P_KNEE_LIFT_ROLL, P_KNEE_LIFT_KNEE,
 P_KNEE_LIFT_TAU) = range(11)
PHASES = {"swing": 0.0, "x": 1.0, "y": 2.0}  # extended.roll_signal's phases, as numbers
# Slots of the CPG's array (`cpg_params`; the first four are set each tick) and of the
# per-tick map inputs (`crawl_step`'s m).
C_STEPS, C_OMEGA_STANCE, C_OMEGA_SWING, C_MEASURE, C_DT, C_A, C_B, C_C, C_F, C_FAST, C_STOP, \
    C_STOP_X = range(12)
M_OMEGA, M_MU, M_AL, M_AR, M_K_LEFT, M_K_RIGHT, M_SWEEP, M_ENGAGE = range(8)


P_SIGN = 11  # p[P_SIGN + row]: the robot's role_sign of map_index row `row` (12 rows)


def map_params(cfg: ExtendedConfig, role_sign: np.ndarray | None = None) -> np.ndarray:
    """The extended map's constants as the kernels read them (slots P_*), and the robot's
    role_sign (crawld.robots.Robot; default all +1, NAO's senses)."""
    p = np.zeros(11 + 12)
    p[P_SIGN:] = 1.0 if role_sign is None else role_sign
    p[P_SHOULDER_AMP], p[P_HIP_AMP] = cfg.shoulder_amp, cfg.hip_amp
    p[P_GAMMA], p[P_TAU], p[P_ELBOW_GAIN] = cfg.gamma, cfg.tau, cfg.elbow_gain
    p[P_SHOULDER_ROLL_AMP] = cfg.shoulder_roll_amp
    p[P_SHOULDER_ROLL_PHASE] = PHASES[cfg.shoulder_roll_phase]
    p[P_HIP_ROLL_PHASE] = PHASES[cfg.hip_roll_phase]
    p[P_KNEE_LIFT_ROLL], p[P_KNEE_LIFT_KNEE] = cfg.knee_lift_roll, cfg.knee_lift_knee
    p[P_KNEE_LIFT_TAU] = cfg.knee_lift_tau
    return p


def cpg_params(c: CpgConfig, fb: FeedbackConfig) -> np.ndarray:
    """The CPG's constants as crawl_step reads them (slots C_*); C_STEPS … C_MEASURE are the
    tick's own: RK4 steps, ω_stance and ω_swing scaled by speed, measured x̂ on or off."""
    cp = np.zeros(12)
    cp[C_DT], cp[C_A], cp[C_B], cp[C_C], cp[C_F] = c.dt, c.a, c.b, c.c, fb.F
    cp[C_FAST], cp[C_STOP], cp[C_STOP_X] = fb.fast, fb.stop, fb.stop_x
    return cp


# np.maximum / np.minimum exactly, NaN included (a NaN target must stay NaN, so the protocol
# refuses it, rather than be silently replaced by a limit).
@njit(cache=True, inline="always")
def _max(a, b):
    return a if (a >= b or a != a) else b


@njit(cache=True, inline="always")
def _min(a, b):
    return a if (a <= b or a != a) else b


@njit(cache=True, inline="always")
def _roll_signal(x, y, phase, r):
    """extended.roll_signal for one cell: 0 swing, 1 x, 2 y."""
    if phase == 0.0:
        return _max(0.0, -y) / r
    if phase == 1.0:
        return x / r
    return y / r


@njit(cache=True)
def measured_x(q_meas, posture, p, idx, k_left, k_right, out):
    """extended.measured_x into out (LArm, RArm, LLeg, RLeg): the cells' x read back from the
    measured ShoulderPitch / HipPitch through the pitch map's inverse."""
    for s in range(2):
        k = k_left if s == 0 else k_right
        j = idx[SHOULDER_PITCH + s]
        out[s] = p[P_SIGN + SHOULDER_PITCH + s] * (posture[j] - q_meas[j]) / _max(
            p[P_SHOULDER_AMP] * k, 1e-6)
        j = idx[HIP_PITCH + s]
        out[2 + s] = p[P_SIGN + HIP_PITCH + s] * (posture[j] - q_meas[j]) / _max(
            p[P_HIP_AMP] * k, 1e-6)


@njit(cache=True)
def crawl_command(x, y, posture, p, idx, omega, mu, al, ar, k_left, k_right, sweep, engage,
                  q_prev, max_step, lower, upper, out):
    """One crawling tick's joint command into out (must not be q_prev):
    q = extended.joint_targets(x, y, posture, …, omega, mu, al, ar, (k_left, k_right)),
    blended posture + engage·(q − posture), then safety.limit(·, q_prev, max_step): at most
    max_step from q_prev and inside [lower, upper]. Same operations in the same order as the
    readable functions, so the same rounding."""
    n = posture.shape[0]
    for j in range(n):
        out[j] = posture[j]
    r = math.sqrt(mu)
    sw = math.sqrt(omega)
    knee_on = p[P_KNEE_LIFT_ROLL] != 0.0 or p[P_KNEE_LIFT_KNEE] != 0.0
    for s in range(2):  # left, right; SIDE = +1, −1 mirrors the roll joints
        side = 1.0 if s == 0 else -1.0
        k = k_left if s == 0 else k_right
        a = al if s == 0 else ar
        xa, ya, xl, yl = x[s], y[s], x[2 + s], y[2 + s]
        g = P_SIGN + s  # + role row: the robot's sense of that joint (x 1.0 is exact)
        j = idx[SHOULDER_PITCH + s]
        out[j] = posture[j] + p[g + SHOULDER_PITCH] * -(p[P_SHOULDER_AMP] * k * xa)
        j = idx[HIP_PITCH + s]
        out[j] = posture[j] + p[g + HIP_PITCH] * -(p[P_HIP_AMP] * k * xl)
        d = ya + r  # eq 8, centred on mid-swing y = −√μ
        lift = p[P_ELBOW_GAIN] * (p[P_GAMMA] * math.exp(-sw * (d * d) / p[P_TAU]))
        j = idx[ELBOW_ROLL + s]
        out[j] = posture[j] + p[g + ELBOW_ROLL] * -(side * lift)
        j = idx[SHOULDER_ROLL + s]
        gs = p[g + SHOULDER_ROLL]
        out[j] = posture[j] + gs * (side * p[P_SHOULDER_ROLL_AMP] * _roll_signal(
            xa, ya, p[P_SHOULDER_ROLL_PHASE], r)) + gs * (sweep * xa / r)
        j = idx[HIP_ROLL + s]
        gh = p[g + HIP_ROLL]
        out[j] = posture[j] + gh * (side * a * _roll_signal(xl, yl, p[P_HIP_ROLL_PHASE], r))
        if knee_on:
            d = yl + r
            knee = 1.0 * math.exp(-sw * (d * d) / p[P_KNEE_LIFT_TAU])
            out[j] += gh * (side * p[P_KNEE_LIFT_ROLL] * knee)
            j = idx[KNEE_PITCH + s]
            out[j] += p[g + KNEE_PITCH] * (p[P_KNEE_LIFT_KNEE] * knee)
    for j in range(n):
        qj = _min(_max(out[j], lower[j]), upper[j])  # robot.clip
        qj = posture[j] + engage * (qj - posture[j])
        step = _min(_max(qj - q_prev[j], -max_step[j]), max_step[j])  # safety.limit
        out[j] = _min(_max(q_prev[j] + step, lower[j]), upper[j])


@njit(cache=True)
def crawl_step(x, y, mu, kx, ky, cp, q_meas, posture, p, idx, m, q_prev, max_step, lower, upper,
               out, x_meas):
    """One crawling tick in one call, what Cpg.advance, measured_x and crawl_command do in turn:
    with cp[C_MEASURE] the cells' x̂ read back from q_meas into x_meas; the CPG (x, y in place)
    advanced cp[C_STEPS] RK4 steps of cp[C_DT] (cpg.integrate, x̂ = x_meas if measured); then
    the command into out. Returns cpg.integrate's status: anything but OK writes no command."""
    measured = cp[C_MEASURE] != 0.0
    k_left, k_right = m[M_K_LEFT], m[M_K_RIGHT]
    if measured:
        measured_x(q_meas, posture, p, idx, k_left, k_right, x_meas)
    steps = int(cp[C_STEPS])
    if steps > 0:
        status = integrate(x, y, steps, cp[C_DT], cp[C_A], cp[C_B], cp[C_C], mu,
                           cp[C_OMEGA_STANCE], cp[C_OMEGA_SWING], kx, ky, cp[C_F],
                           cp[C_FAST] != 0.0, cp[C_STOP] != 0.0, cp[C_STOP_X] != 0.0, x_meas,
                           measured)
        if status != OK:
            return status
    crawl_command(x, y, posture, p, idx, m[M_OMEGA], m[M_MU], m[M_AL], m[M_AR], k_left,
                  k_right, m[M_SWEEP], m[M_ENGAGE], q_prev, max_step, lower, upper, out)
    return OK


@njit(cache=True)
def limit(q_new, q_prev, max_step, lower, upper, out):
    """safety.limit into out: q_new moved at most max_step from q_prev, then into the range."""
    for j in range(q_new.shape[0]):
        step = _min(_max(q_new[j] - q_prev[j], -max_step[j]), max_step[j])
        out[j] = _min(_max(q_prev[j] + step, lower[j]), upper[j])


# crawl_step's copy of cpg.integrate is as fresh as this hash (see the module's docstring)
_CPG_SOURCE = int(hashlib.sha1(inspect.getsource(cpg).encode()).hexdigest()[:15], 16)


@njit(cache=True)
def _compiled_with():
    return _CPG_SOURCE


def _fresh() -> None:
    """Recompile the kernels that call into cpg.py if their cache predates its source."""
    if _compiled_with() != _CPG_SOURCE:
        for k in (_compiled_with, crawl_step):
            k.recompile()  # drops the stale cache entries; the next call compiles afresh


_fresh()


def warm_up(posture: np.ndarray, p: np.ndarray, idx: np.ndarray, lower: np.ndarray,
            upper: np.ndarray, cp: np.ndarray) -> None:
    """Compile, or load from numba's cache, every kernel now: the first crawling tick must not
    wait seconds for it (as crawld.core.cpg.Cpg does for the CPG). Touches no state."""
    n = posture.shape[0]
    out, x = np.zeros(n), np.zeros(4)
    measured_x(posture, posture, p, idx, 1.0, 1.0, x)
    crawl_command(x, x, posture, p, idx, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, posture, out,
                  lower, upper, out)
    limit(posture, posture, out, lower, upper, out)
    k, m = np.zeros((4, 4)), np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0])  # M_*, no steps
    crawl_step(x, x.copy(), x.copy(), k, k, np.zeros_like(cp), posture, posture, p, idx, m,
               posture, out, lower, upper, out, x.copy())


class Buffers:
    """Two preallocated command vectors used in turn, so the array a tick returns is never the
    one the next tick reads as q_prev and writes (a caller may keep the last two)."""

    def __init__(self, n: int):
        self._a, self._b = np.zeros(n), np.zeros(n)

    def other_than(self, q_prev: np.ndarray) -> np.ndarray:
        return self._b if q_prev is self._a else self._a
