"""The CPG: four modified Hopf cells (eq 1–6) with the sensory feedback of eq 7. Pure: no I/O,
no clock; the caller says how much time passes.

Equations (cell i, cells in crawld.core.gaits.LIMBS order LArm, RArm, LLeg, RLeg):

    ẋ_i = a(μ_i − r_i²)x_i − ω_i y_i + f1                                   (eq 4)
    ẏ_i = b(μ_i − r_i²)y_i + ω_i x_i + Σ_j (ky_ij y_j + kx_ij x_j) + f2      (eq 5)
    ω_i = ω_stance/(1 + e^(−c y_i)) + ω_swing/(1 + e^(c y_i))               (eq 6)

Readings taken where the paper is ambiguous (details in docs/cpg.md):
- eq 2 writes ẏ = … − ωx, eq 5 writes + ωx: we take eq 5, so (x, y) turns counter-clockwise.
- The sigmoid steepness is f in eq 3/6 and c in Fig 6: one parameter `c`. It is evaluated as
  ½(1 ± tanh(c·y/2)), which equals 1/(1 + e^(∓c y)) and cannot overflow at c = 100.
- "r = 2.0" in Fig 6 is read as a typo: r is the radius, fixed by μ (√μ = 1).
- Coupling: eq 5's k_ij y_j generalised with kx for lags other than 0/180° (crawld.core.gaits).
- "contralateral" in eq 7's stop transition is read as the left/right counterpart.

Sign conventions: y > 0 is stance (ω → ω_stance), y < 0 swing (ω → ω_swing); x = +1 is the
limb fully forward, so in stance x runs +1 → −1 (the limb pushes back) and in swing −1 → +1.
Period ≈ π/ω_stance + π/ω_swing, stance fraction ω_swing/(ω_stance + ω_swing).

Sensory feedback (eq 7), gates sampled once per sub-step from the state at its start (a
zero-order hold, like a sampled sensor; it keeps RK4 smooth inside each step):
- fast transition: in swing (y_i < 0) with x̂_i < 0, f1 = −sign(x̂_i)·F = +F, which speeds the
  start of swing. x̂ is the measured x (held over the control period) when a robot is attached,
  else the cell's own x.
- stop transition: in own stance (y_i ≥ 0) while the counterpart swings (y_opp < 0),
  f2 cancels the rest of eq 5 so ẏ_i = 0. Gating on own stance means two cells never hold
  each other. With feedback.stop_x (default) x is held too, so the supporting limb stops in
  pitch as §II-C asks; eq 7 alone lets x run on and the crawl drifts ~38° off antiphase.

Integration: classic RK4 at the fixed step cfg.dt, as many sub-steps as fit the control period
(10 at 100 Hz, 2 at 500 Hz), so accuracy and results do not depend on the control rate.
"""

from __future__ import annotations

import math

import numpy as np
from crawld.core.jit import ENABLED as _JIT, njit

from crawld.core import gaits
from crawld.config import CpgConfig, FeedbackConfig
from crawld.core.gaits import LIMBS

N_CELLS = 4
# numba freezes globals into its cache and does not see changes in other files (numba#1833),
# so the kernels live in this one file and the cell order they assume is checked here.
if LIMBS != ("LArm", "RArm", "LLeg", "RLeg"):
    raise RuntimeError(f"crawld.core.cpg assumes LIMBS = LArm, RArm, LLeg, RLeg, got {LIMBS}")
# eq 7's y_opp: the left/right counterpart, half a period away in the crawl.
OPP = np.array([1, 0, 3, 2], dtype=np.int64)  # LArm↔RArm, LLeg↔RLeg

OK, BAD_MEASURED, NOT_FINITE = 0, 1, 2  # kernel status codes


@njit(cache=True)
def derivatives(x, y, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, hold_x, dx, dy):
    """Right-hand side of eq 4–6 into dx, dy, given the fast-transition term f1 per cell and
    the stop mask `hold` (eq 7; with hold_x the held cell's x stops too)."""
    n = x.shape[0]
    for i in range(n):
        g = mu[i] - (x[i] * x[i] + y[i] * y[i])  # μ − r²
        th = math.tanh(0.5 * c * y[i])  # 1/(1+e^{∓cy}) = ½(1 ± th)      (eq 6, overflow-free)
        w = 0.5 * (omega_stance * (1.0 + th) + omega_swing * (1.0 - th))  # eq 6
        if hold[i]:
            dy[i] = 0.0  # eq 7 stop transition: f2 = −(rest of eq 5)
            dx[i] = 0.0 if hold_x else a * g * x[i] - w * y[i]  # §II-C: stop in pitch
        else:
            dx[i] = a * g * x[i] - w * y[i] + f1[i]  # eq 4
            s = 0.0
            for j in range(n):
                s += ky[i, j] * y[j] + kx[i, j] * x[j]
            dy[i] = b * g * y[i] + w * x[i] + s  # eq 5


@njit(cache=True)
def feedback_gates(x, y, x_measured, measured, F, fast, stop, f1, hold):
    """Eq 7 from the current state, into f1 (fast-transition term of eq 4) and hold (stop mask).
    x̂ is x_measured if `measured`, else the cell's own x."""
    for i in range(x.shape[0]):
        xh = x_measured[i] if measured else x[i]
        f1[i] = F if (fast and y[i] < 0.0 and xh < 0.0) else 0.0  # swing, x̂ < 0: −sign(x̂)F
        hold[i] = stop and y[i] >= 0.0 and y[OPP[i]] < 0.0  # own stance, counterpart swings


@njit(cache=True)
def integrate(x, y, steps, dt, a, b, c, mu, omega_stance, omega_swing, kx, ky,
              F, fast, stop, stop_x, x_measured, measured):
    """Advance x, y in place by `steps` RK4 steps of dt. Feedback gates (eq 7) are held over
    each step from its starting state; x̂ is x_measured if `measured`, else the cell's own x;
    stop_x also holds the stopped cell's x.
    Returns OK, BAD_MEASURED (non-finite x_measured, state untouched) or NOT_FINITE."""
    n = x.shape[0]
    if measured:
        for i in range(n):
            if not math.isfinite(x_measured[i]):
                return BAD_MEASURED
    f1 = np.zeros(n)
    hold = np.zeros(n, dtype=np.bool_)
    k = np.empty((8, n))  # k1..k4 for x and y
    xt = np.empty(n)
    yt = np.empty(n)
    h2 = 0.5 * dt
    for _ in range(steps):
        feedback_gates(x, y, x_measured, measured, F, fast, stop, f1, hold)  # held over the step
        derivatives(x, y, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, stop_x, k[0], k[1])
        for i in range(n):
            xt[i] = x[i] + h2 * k[0, i]
            yt[i] = y[i] + h2 * k[1, i]
        derivatives(xt, yt, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, stop_x, k[2], k[3])
        for i in range(n):
            xt[i] = x[i] + h2 * k[2, i]
            yt[i] = y[i] + h2 * k[3, i]
        derivatives(xt, yt, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, stop_x, k[4], k[5])
        for i in range(n):
            xt[i] = x[i] + dt * k[4, i]
            yt[i] = y[i] + dt * k[5, i]
        derivatives(xt, yt, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, stop_x, k[6], k[7])
        for i in range(n):
            x[i] += dt / 6.0 * (k[0, i] + 2.0 * k[2, i] + 2.0 * k[4, i] + k[6, i])
            y[i] += dt / 6.0 * (k[1, i] + 2.0 * k[3, i] + 2.0 * k[5, i] + k[7, i])
    for i in range(n):
        if not (math.isfinite(x[i]) and math.isfinite(y[i])):
            return NOT_FINITE
    return OK


if not _JIT:  # interpreted (daemon.jit = false): the same steps on Python floats, far faster
    from crawld.core.cpg_plain import integrate  # noqa: F811


def _vec4(name: str, v) -> np.ndarray:
    a = np.array(v, dtype=np.float64).reshape(-1) if np.ndim(v) else np.full(N_CELLS, float(v))
    if a.shape != (N_CELLS,) or not np.isfinite(a).all():
        raise ValueError(f"{name} = {v!r}: allowed: {N_CELLS} finite numbers (one per {', '.join(LIMBS)})")
    return a


def _mat4(name: str, m) -> np.ndarray:
    a = np.ascontiguousarray(m, dtype=np.float64)
    if a.shape != (N_CELLS, N_CELLS) or not np.isfinite(a).all():
        raise ValueError(f"{name}: allowed: a finite {N_CELLS}×{N_CELLS} matrix, got shape {a.shape}")
    return a


class Cpg:
    """The 4-cell network with feedback, advanced by control periods.

    x, y: state (shape (4,), LIMBS order); t: integrated time, s. Runtime knobs, cheap per tick:
    `speed` in advance() scales ω_stance and ω_swing together (§III-C1; 0 holds the state),
    set_mu() per cell, set_coupling() (the daemon blends matrices on a gait change).
    """

    def __init__(self, cpg: CpgConfig, feedback: FeedbackConfig, x0=None, y0=None, rng=None):
        self.cfg = cpg
        self.feedback = feedback
        rng = np.random.default_rng() if rng is None else rng
        # Small random start: off the unstable origin, symmetric so no gait is favoured.
        self._x = _vec4("x0", rng.uniform(-0.1, 0.1, N_CELLS) if x0 is None else x0)
        self._y = _vec4("y0", rng.uniform(-0.1, 0.1, N_CELLS) if y0 is None else y0)
        self._mu = np.full(N_CELLS, cpg.mu)
        self._kx, self._ky = gaits.coupling(cpg.gait, cpg.k)
        self._none = np.zeros(N_CELLS)
        self.t = 0.0
        self._debt = 0.0  # control time not yet integrated (< dt/2 in size)
        # Compile, or load from the numba cache, now rather than on the first control tick.
        self._integrate(0, 1.0, self._none, False)

    @property
    def x(self) -> np.ndarray:
        return self._x

    @property
    def y(self) -> np.ndarray:
        return self._y

    @property
    def mu(self) -> np.ndarray:
        return self._mu

    @property
    def coupling(self) -> tuple[np.ndarray, np.ndarray]:
        return self._kx, self._ky

    def copy_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x.copy(), self._y.copy()

    def set_state(self, x, y) -> None:
        self._x[:] = _vec4("x", x)
        self._y[:] = _vec4("y", y)

    def set_mu(self, mu) -> None:
        """μ of eq 4–5 per cell (scalar or 4 values), the squared amplitude."""
        m = _vec4("mu", mu)
        if not (m > 0).all():
            raise ValueError(f"mu = {mu!r}: allowed: > 0")
        self._mu[:] = m

    def set_coupling(self, kx, ky) -> None:
        """Replace the coupling matrices (see crawld.core.gaits), e.g. a blend of two presets."""
        self._kx = _mat4("kx", kx)
        self._ky = _mat4("ky", ky)

    def advance(self, period: float, speed: float = 1.0, x_measured: np.ndarray | None = None) -> None:
        """Integrate over one control period at fixed steps of cfg.dt. The part of the period
        that is not a whole number of steps is carried to the next call, so t follows the
        control clock within dt/2 at any rate. x_measured: x̂ of eq 7 from the joint sensors
        (held over the period); None uses each cell's own x."""
        steps = self.take(period, speed)
        if steps == 0:
            return
        if x_measured is None:
            measured, xm = False, self._none
        else:
            measured, xm = True, x_measured
            if xm.shape != (N_CELLS,) or xm.dtype != np.float64:
                raise ValueError(f"x_measured: allowed: float64 array of shape ({N_CELLS},), "
                                 f"got {xm.dtype} {xm.shape}")
        self.check(self._integrate(steps, speed, xm, measured), speed, xm)

    def take(self, period: float, speed: float) -> int:
        """advance()'s clock: the whole RK4 steps of dt due over this period (the rest carried
        to the next call), t moved on by them; 0 at speed 0, which holds the state still (the
        radial and coupling terms must not move it either). crawld.core.tick.crawl_step
        integrates what this returns."""
        if not (period >= 0.0 and math.isfinite(period)):
            raise ValueError(f"period = {period!r}: allowed: finite and >= 0")
        if not (speed >= 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed = {speed!r}: allowed: finite and >= 0")
        dt = self.cfg.dt
        self._debt += period
        steps = int(round(self._debt / dt))
        self._debt -= steps * dt
        self.t += steps * dt
        return 0 if speed == 0.0 else steps

    def check(self, status: int, speed: float, xm: np.ndarray) -> None:
        """Raise for an integrate status other than OK (the state is the kernel's to answer for)."""
        if status == BAD_MEASURED:
            raise ValueError(f"x_measured = {xm!r}: allowed: finite numbers")
        if status == NOT_FINITE:
            raise FloatingPointError(f"CPG state diverged at t = {self.t:.3f} s "
                                     f"(cpg.dt = {self.cfg.dt} too large for speed {speed}?)")

    def _integrate(self, steps: int, speed: float, xm: np.ndarray, measured: bool) -> int:
        c, fb = self.cfg, self.feedback
        return integrate(self._x, self._y, steps, c.dt, c.a, c.b, c.c, self._mu,
                         speed * c.omega_stance, speed * c.omega_swing, self._kx, self._ky,
                         fb.F, fb.fast, fb.stop, fb.stop_x, xm, measured)


def record(cpg: Cpg, seconds: float, every: float | None = None, speed: float = 1.0):
    """Run cpg open loop for `seconds`, sampling every `every` s (default: each step).
    Returns t (N+1,), x (N+1, 4), y (N+1, 4), the first row being the current state."""
    every = cpg.cfg.dt if every is None else every
    n = int(round(seconds / every))
    t = np.empty(n + 1)
    x = np.empty((n + 1, N_CELLS))
    y = np.empty((n + 1, N_CELLS))
    t[0], x[0], y[0] = cpg.t, cpg.x, cpg.y
    for k in range(1, n + 1):
        cpg.advance(every, speed)
        t[k], x[k], y[k] = cpg.t, cpg.x, cpg.y
    return t, x, y
