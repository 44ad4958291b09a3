"""Is the yaw-rate set-point being reached? (`steering_saturated` in status and the sim summary.)
Pure.

Decided from what the controller knows, never the simulator's pose: the gyro heading's cycle
means (crawld.core.heading) and whether the steering loop's effort is at its bound
(crawld.core.steering). Over the last `window_s` of steady steering at one set-point r (the
first `settle_s` after a change left out: the loop is still catching up), with ρ the
least-squares slope of the cycle-mean heading and f the fraction of ticks the effort was at its
bound, the steering is saturated when

    ρ·sign(r) < |r| − max(TOL_FRAC·|r|, TOL_DPS)    (short of the set-point, or the wrong way)
    or  ρ·sign(r) > |r| + max(OVER_FRAC·|r|, OVER_DPS)  (well over: a loop bouncing between its
                                                    bounds at the slow cadences)
    or  f > LIMIT_FRAC and ρ·sign(r) < |r|          (pinned at the bound and still short)

and at turn 0, when f > LIMIT_FRAC (it cannot hold the heading). Short of the set-point the bar
is tighter than the tracking acceptance's (25 % or 0.3 °/s, ground truth) by what the estimate
and the ground truth differ on a 40 s run (median 0.03 °/s, 90 % within 0.12, at most 0.24 on
the issue-26 grid); over it, the acceptance's own 25 %: 0.4 let a run 28 % over go unreported
(speed 1.4, turn −1, seed 1: estimate 28 % over too), and the 0.3 °/s floor keeps the slow
cadences' spread (up to 0.22 °/s at speed 0.35) from being called saturation. The estimate's
error is not hidden by widening the bars: a run near the bar can be judged either way, so the
controller has to track well inside it (docs/gait.md). It says nothing (False) until `min_s`
of such steering has been seen.
With the default 20 s window, a 40 s `crawld sim` ends judging exactly its second half, the
span its `yaw_rate_dps` is measured over.
"""

from __future__ import annotations

from collections import deque

TOL_FRAC = 0.2  # of |set-point|
TOL_DPS = 0.2  # °/s, the floor of the bar (slow set-points)
OVER_FRAC, OVER_DPS = 0.25, 0.3  # the bar over the set-point
LIMIT_FRAC = 0.5  # of the window's ticks with the effort at its bound
BLOCK_S = 0.5  # the heading is sampled once a block, with the block's at-bound fraction


class SaturationMonitor:
    def __init__(self, window_s: float = 20.0, settle_s: float = 4.0, min_s: float = 8.0):
        self.window_s, self.settle_s, self.min_s = window_s, settle_s, min_s
        self._blocks: deque = deque(maxlen=max(2, int(round(window_s / BLOCK_S))))
        self.saturated = False
        self.rate_est_dps: float | None = None  # ρ over the window, °/s (None: not judged yet)
        self.limit_frac: float | None = None  # f over the window
        self._cmd = None
        self.reset()

    def reset(self) -> None:
        self._blocks.clear()
        self._t = self._bt = 0.0
        self._n = self._lim = 0
        self.saturated, self.rate_est_dps, self.limit_frac = False, None, None

    def update(self, dt: float, steering: bool, rate_cmd_dps: float, heading_mean_deg: float,
               at_limit: bool) -> bool:
        """One control tick. steering: the loop ran this tick (crawling at its commanded speed,
        closed loop); at_limit: its effort was at the bound."""
        if not steering or self._cmd is None or abs(rate_cmd_dps - self._cmd) > 1e-9:
            self.reset()
            self._cmd = rate_cmd_dps if steering else None
            if not steering:
                return False
        self._t += dt
        if self._t < self.settle_s:
            return self.saturated
        self._n += 1
        self._lim += bool(at_limit)
        self._bt += dt
        if self._bt >= BLOCK_S - 1e-9:
            self._blocks.append((self._t, heading_mean_deg, self._lim / self._n))
            self._bt, self._n, self._lim = 0.0, 0, 0
            if len(self._blocks) * BLOCK_S >= self.min_s - 1e-9:
                self._judge(rate_cmd_dps)
        return self.saturated

    def _judge(self, r: float) -> None:
        b = self._blocks
        n = len(b)
        tm = sum(t for t, _, _ in b) / n
        hm = sum(h for _, h, _ in b) / n
        stt = sum((t - tm) ** 2 for t, _, _ in b)
        rho = sum((t - tm) * (h - hm) for t, h, _ in b) / stt if stt > 0 else 0.0
        f = sum(x for _, _, x in b) / n
        self.rate_est_dps, self.limit_frac = rho, f
        self.saturated = judge(r, rho, f)


def judge(rate_cmd_dps: float, rate_est_dps: float, limit_frac: float) -> bool:
    """The rule above, on a window's set-point r, estimated rate ρ and at-bound fraction f."""
    want = abs(rate_cmd_dps)
    if want == 0:
        return limit_frac > LIMIT_FRAC
    along = rate_est_dps if rate_cmd_dps > 0 else -rate_est_dps
    return (along < want - max(TOL_FRAC * want, TOL_DPS)
            or along > want + max(OVER_FRAC * want, OVER_DPS)
            or (limit_frac > LIMIT_FRAC and along < want))
