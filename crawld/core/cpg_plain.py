"""crawld.core.cpg.integrate for `daemon.jit = false`: the same RK4 steps on Python floats and
lists. Interpreted, the kernel's indexing of numpy arrays (a numpy scalar per element read) is
most of its cost: ≈ 6 ms per 10-step tick at load 15, this a fraction of it. The operations
and their order are the kernel's, so the result is the same to the bit (tests/test_memory.py).
Used only when crawld.core.jit.ENABLED is false; the compiled path never calls it."""

from __future__ import annotations

import math

OK, BAD_MEASURED, NOT_FINITE = 0, 1, 2  # crawld.core.cpg's status codes
OPP = (1, 0, 3, 2)  # crawld.core.cpg.OPP


def _derivatives(x, y, a, b, c, mu, omega_stance, omega_swing, kx, ky, f1, hold, hold_x, n):
    dx, dy = [0.0] * n, [0.0] * n
    for i in range(n):
        g = mu[i] - (x[i] * x[i] + y[i] * y[i])
        th = math.tanh(0.5 * c * y[i])
        w = 0.5 * (omega_stance * (1.0 + th) + omega_swing * (1.0 - th))
        if hold[i]:
            dy[i] = 0.0
            dx[i] = 0.0 if hold_x else a * g * x[i] - w * y[i]
        else:
            dx[i] = a * g * x[i] - w * y[i] + f1[i]
            s = 0.0
            kyi, kxi = ky[i], kx[i]
            for j in range(n):
                s += kyi[j] * y[j] + kxi[j] * x[j]
            dy[i] = b * g * y[i] + w * x[i] + s
    return dx, dy


def integrate(x, y, steps, dt, a, b, c, mu, omega_stance, omega_swing, kx, ky,
              F, fast, stop, stop_x, x_measured, measured):
    """crawld.core.cpg.integrate's contract: x, y advanced in place, a status returned."""
    n = x.shape[0]
    xm = x_measured.tolist()
    if measured:
        for i in range(n):
            if not math.isfinite(xm[i]):
                return BAD_MEASURED
    xs, ys, mus = x.tolist(), y.tolist(), mu.tolist()
    kxl, kyl = kx.tolist(), ky.tolist()
    a, b, c, dt = float(a), float(b), float(c), float(dt)
    omega_stance, omega_swing, F = float(omega_stance), float(omega_swing), float(F)
    h2 = 0.5 * dt
    args = (a, b, c, mus, omega_stance, omega_swing, kxl, kyl)
    for _ in range(int(steps)):
        f1, hold = [0.0] * n, [False] * n
        for i in range(n):
            xh = xm[i] if measured else xs[i]
            f1[i] = F if (fast and ys[i] < 0.0 and xh < 0.0) else 0.0
            hold[i] = bool(stop and ys[i] >= 0.0 and ys[OPP[i]] < 0.0)
        k0, k1 = _derivatives(xs, ys, *args, f1, hold, stop_x, n)
        xt = [xs[i] + h2 * k0[i] for i in range(n)]
        yt = [ys[i] + h2 * k1[i] for i in range(n)]
        k2, k3 = _derivatives(xt, yt, *args, f1, hold, stop_x, n)
        xt = [xs[i] + h2 * k2[i] for i in range(n)]
        yt = [ys[i] + h2 * k3[i] for i in range(n)]
        k4, k5 = _derivatives(xt, yt, *args, f1, hold, stop_x, n)
        xt = [xs[i] + dt * k4[i] for i in range(n)]
        yt = [ys[i] + dt * k5[i] for i in range(n)]
        k6, k7 = _derivatives(xt, yt, *args, f1, hold, stop_x, n)
        for i in range(n):
            xs[i] += dt / 6.0 * (k0[i] + 2.0 * k2[i] + 2.0 * k4[i] + k6[i])
            ys[i] += dt / 6.0 * (k1[i] + 2.0 * k3[i] + 2.0 * k5[i] + k7[i])
    x[:] = xs
    y[:] = ys
    for i in range(n):
        if not (math.isfinite(xs[i]) and math.isfinite(ys[i])):
            return NOT_FINITE
    return OK
