"""Fixed-rate loop timing: absolute deadlines on the monotonic clock, sleep then spin to each
deadline, missed deadlines counted and skipped (never bunched), stats in preallocated rings.

No zenoh, no robot: the daemon calls `Ticker.wait()` at the top of each tick (or
`ExternalTicker.wait()` when a lockstep sim's sample is the clock).
"""

from __future__ import annotations

import ctypes
import math
import threading
import time

import numpy as np

from crawld.daemon.percentiles import p50_p99

_CLOCK_MONOTONIC = 1  # Linux <time.h>; time.monotonic_ns reads the same clock
_TIMER_ABSTIME = 1
_PR_SET_TIMERSLACK = 29


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _libc():
    try:
        lib = ctypes.CDLL(None, use_errno=True)  # the process image: libc included
        lib.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int,
                                        ctypes.POINTER(_Timespec), ctypes.c_void_p]
        return lib
    except (OSError, AttributeError):
        return None


_LIBC = _libc()


def minimise_timer_slack() -> bool:
    """Timer slack 1 ns for the calling thread (default 50 µs would be added to every sleep).
    Per-thread on Linux, so the loop thread calls it; False where not available."""
    if _LIBC is None:
        return False
    try:
        return _LIBC.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
    except AttributeError:
        return False


# Where a tick's compute goes (Daemon.tick): Controller.update, encoding the command, the zenoh
# put, and what runs after it (test hooks, telemetry's record). A shorter ring: four of them
# are read per status.
PARTS = ("update", "encode", "publish", "after")
PARTS_CAPACITY = 4096


class LoopStats:
    """Wake-up jitter and compute time in fixed rings of `capacity` samples (percentiles over
    the last `capacity` ticks, max over the whole run). Recording never allocates."""

    def __init__(self, rate_hz: float, capacity: int = 1 << 16):
        self.rate_hz = float(rate_hz)
        self.ticks = 0
        self.overruns = 0
        # np.full writes every page now; np.zeros (calloc) would map them as the ring first
        # fills, a page fault in the loop every 512 ticks for 11 minutes at 100 Hz
        self._jitter = np.full(capacity, 0, np.int64)
        self._compute = np.full(capacity, 0, np.int64)
        self._parts = np.full((len(PARTS), PARTS_CAPACITY), 0, np.int64)  # a row per part
        self._np = 0
        # the percentiles' work space; status queries and the state thread may ask at once
        self._scratch = np.full(max(capacity, PARTS_CAPACITY), 0, np.int64)
        self._summing = threading.Lock()
        self._pct, self._pct_at = None, 0.0  # the last percentiles and when they were taken
        p50_p99(self._jitter, 1, self._scratch)  # load the kernel now, not in the loop's life
        self._cap = capacity
        self._nj = 0
        self._nc = 0
        self._max_j = 0
        self._max_c = 0

    def record_jitter(self, ns: int) -> None:
        self._jitter[self._nj % self._cap] = ns
        self._nj += 1
        if ns > self._max_j:
            self._max_j = ns

    def record_compute(self, ns: int) -> None:
        self._compute[self._nc % self._cap] = ns
        self._nc += 1
        if ns > self._max_c:
            self._max_c = ns

    def record_parts(self, update_ns: int, encode_ns: int, publish_ns: int, after_ns: int) -> None:
        k, p = self._np % PARTS_CAPACITY, self._parts
        p[0, k], p[1, k], p[2, k], p[3, k] = update_ns, encode_ns, publish_ns, after_ns
        self._np += 1

    def _parts_us(self) -> dict | None:
        """p50/p99 µs of each part over the last PARTS_CAPACITY ticks (None: none recorded)."""
        if self._np == 0:
            return None
        n, out = min(self._np, PARTS_CAPACITY), {}
        for i, k in enumerate(PARTS):
            p50, p99 = p50_p99(self._parts[i], n, self._scratch)
            out[k] = {"p50": round(p50 / 1e3, 2), "p99": round(p99 / 1e3, 2)}
        return out

    def _us(self, ring: np.ndarray, n: int) -> dict:
        """p50/p99 in µs over the filled part of the ring; None when nothing was recorded
        (lockstep records no jitter). Off the loop thread, without the GIL (daemon.percentiles)."""
        if n == 0:
            return {"p50": None, "p99": None}
        p50, p99 = p50_p99(ring, min(n, self._cap), self._scratch)
        return {"p50": round(p50 / 1e3, 2), "p99": round(p99 / 1e3, 2)}

    def summary(self, max_age_s: float = 0.0) -> dict:
        """The `loop` object of DESIGN.md's sim summary and status. max_age_s: percentiles up
        to that old may be reused (the 20 Hz state message); counts and maxima are always live."""
        with self._summing:
            now = time.monotonic()
            if self._pct is None or now - self._pct_at > max_age_s:
                self._pct_at, self._pct = now, (
                    self._us(self._jitter, self._nj), self._us(self._compute, self._nc),
                    self._parts_us())
            jitter, compute, parts = self._pct
        return {
            "rate_hz": self.rate_hz,
            "ticks": self.ticks,
            "overruns": self.overruns,
            "jitter_us": {**jitter, "max": self._max_us(self._nj, self._max_j)},
            "compute_us": {**compute, "max": self._max_us(self._nc, self._max_c)},
            "parts_us": parts,
        }

    @staticmethod
    def _max_us(n: int, peak: int) -> float | None:
        return None if n == 0 else round(peak / 1e3, 2)


class _Ticks:
    """What both tickers share: the stats and the per-tick compute-time marks."""

    def __init__(self, rate_hz: float, stats: LoopStats | None = None):
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"loop.rate_hz = {rate_hz!r}: must be a finite number > 0")
        self.period_ns = round(1e9 / rate_hz)
        self.stats = stats if stats is not None else LoopStats(rate_hz)
        self._k = 0
        self._compute_start = 0

    @property
    def ticks(self) -> int:
        return self.stats.ticks

    @property
    def overruns(self) -> int:
        return self.stats.overruns

    def mark_compute_start(self) -> None:
        self._compute_start = time.monotonic_ns()

    def mark_compute_end(self) -> None:
        self.stats.record_compute(time.monotonic_ns() - self._compute_start)

    def compute(self, ns: int) -> None:
        self.stats.record_compute(ns)

    def summary(self, max_age_s: float = 0.0) -> dict:
        return self.stats.summary(max_age_s)


class Ticker(_Ticks):
    """Tick k is due at t0 + k·period (k = 1, 2, ...), never at "now + period", so lateness
    does not accumulate. `wait()` sleeps (clock_nanosleep, absolute) until `spin_us` before the
    deadline and busy-spins the rest, trading a little CPU for wake-up precision."""

    def __init__(self, rate_hz: float, spin_us: float = 300.0, stats: LoopStats | None = None):
        super().__init__(rate_hz, stats)
        if not (math.isfinite(spin_us) and spin_us >= 0):
            raise ValueError(f"loop.spin_us = {spin_us!r}: must be a finite number >= 0")
        self.spin_ns = int(spin_us * 1000)
        self.t0_ns: int | None = None
        self.deadline_ns: int | None = None  # deadline of the tick last returned
        self.wake_ns = 0  # when wait() last returned
        self._ts = _Timespec()

    def start(self, t0_ns: int | None = None) -> None:
        """Anchor the schedule (wait() does it on first use). Call from the loop thread: the
        timer slack it lowers is per thread."""
        minimise_timer_slack()
        self.t0_ns = time.monotonic_ns() if t0_ns is None else t0_ns
        self.deadline_ns = self.t0_ns
        self._k = 0

    def _sleep_until(self, t_ns: int) -> None:
        if _LIBC is None:
            dt = t_ns - time.monotonic_ns()
            if dt > 0:
                time.sleep(dt / 1e9)
            return
        self._ts.tv_sec, self._ts.tv_nsec = divmod(t_ns, 1_000_000_000)
        # Returns early only on a signal (EINTR); the spin below absorbs that.
        _LIBC.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(self._ts), None)

    def wait(self) -> int:
        """Block until the next deadline; return its tick index. Deadlines already past are
        counted in `overruns` and skipped: the next wake is the next future slot of the grid."""
        if self.t0_ns is None:
            self.start()
        k = self._k + 1
        deadline = self.t0_ns + k * self.period_ns
        now = time.monotonic_ns()
        if now > deadline:
            missed = (now - deadline) // self.period_ns + 1
            self.stats.overruns += missed
            k += missed
            deadline += missed * self.period_ns
        if deadline - now > self.spin_ns:
            self._sleep_until(deadline - self.spin_ns)
        now = time.monotonic_ns()
        while now < deadline:
            now = time.monotonic_ns()
        self.stats.record_jitter(now - deadline)
        self.stats.ticks += 1
        self._k = k
        self.deadline_ns = deadline
        self.wake_ns = now
        return k


    def quiet_gate(self, before_us: float = 600.0, after_us: float = 800.0):
        """A function for helper threads to call before each slice of GIL-holding work: it
        returns at once in the quiet part of the period and otherwise sleeps (GIL released)
        past the loop's busy window [deadline − before_us, deadline + after_us]. Python runs one
        thread at a time, so this keeps telemetry from delaying the wake-up or the tick."""
        before, after = int(before_us * 1000), int(after_us * 1000)

        def gate() -> None:
            while True:
                last = self.deadline_ns
                now = time.monotonic_ns()
                if last is None or now - last > 3 * self.period_ns:
                    return  # loop not running (or stalled): nothing to protect
                nxt = last + self.period_ns
                if last + after <= now < nxt - before:
                    return
                wake = last + after if now < last + after else nxt + after
                time.sleep(max(0, wake - now) / 1e9)

        return gate


class ExternalTicker(_Ticks):
    """Lockstep: no deadlines, the caller ticks when its external event (the sim's sample)
    arrives, like use_sim_time. No jitter is recorded and overruns stay 0."""

    def wait(self) -> int:
        self._k += 1
        self.stats.ticks += 1
        return self._k

    tick = wait


MAX_TICK_PERIODS = 5  # one tick integrates at most this many periods of robot time (a stall)


def robot_dt(prev: float | None, now: float, period: float) -> float:
    """The robot clock's advance since the last tick in whole control periods: the CPG, the
    postures and the ramps keep the robot's time when our ticks are late or doubled (0 for the
    same sample again), while the slew limit never widens past MAX_TICK_PERIODS. A first
    sample, or a clock that went back (the robot side restarted), counts as one period."""
    if prev is None or now < prev:
        return period
    return min(round((now - prev) / period), MAX_TICK_PERIODS) * period
