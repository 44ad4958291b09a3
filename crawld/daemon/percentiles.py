"""p50 and p99 of the loop's stats rings without the GIL.

Status and the 20 Hz state message read the percentiles of 65 536-tick rings. np.percentile
partitions a copy while holding the GIL: ≈ 2 ms per ring on this box, 2 rings, 20 times a
second, and the SCHED_FIFO loop thread waits for the GIL meanwhile. This kernel releases the
GIL (nogil), works in a preallocated scratch array and selects instead of sorting; its
result is np.percentile's (method "linear"), the same arithmetic (tests/test_loop_ticker.py).
"""

from __future__ import annotations

import math

import numpy as np
from crawld.core.jit import njit


@njit(cache=True, nogil=True)
def _select(a, n, k):
    """Reorder a[:n] so that a[k] is its k-th smallest, a[:k] ≤ a[k] ≤ a[k + 1:n] (Hoare)."""
    lo, hi = 0, n - 1
    while hi > lo:
        mid = (lo + hi) // 2
        if a[mid] < a[lo]:
            a[mid], a[lo] = a[lo], a[mid]
        if a[hi] < a[lo]:
            a[hi], a[lo] = a[lo], a[hi]
        if a[hi] < a[mid]:
            a[hi], a[mid] = a[mid], a[hi]
        pivot = a[mid]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return


@njit(cache=True, nogil=True)
def _percentiles(ring, n, scratch, qs, out):
    for i in range(n):
        scratch[i] = ring[i]
    for j in range(qs.shape[0]):
        q = qs[j] / 100.0
        vi = (n - 1) * q  # numpy's virtual index of method "linear"
        lo = min(max(int(math.floor(vi)), 0), n - 1)
        gamma = vi - math.floor(vi)
        _select(scratch, n, lo)
        a = scratch[lo]
        b = a
        if lo + 1 < n:  # the next order statistic: the smallest of what lies above a[lo]
            b = scratch[lo + 1]
            for i in range(lo + 2, n):
                if scratch[i] < b:
                    b = scratch[i]
        d = float(b - a)
        # numpy's _lerp: from the nearer end
        out[j] = b - d * (1.0 - gamma) if gamma >= 0.5 else a + d * gamma


P50_P99 = np.array([50.0, 99.0])


def p50_p99(ring: np.ndarray, n: int, scratch: np.ndarray) -> tuple[float, float]:
    """np.percentile(ring[:n], [50, 99]) for n ≥ 1; scratch: n or more of ring's dtype."""
    out = np.empty(2)
    _percentiles(ring, n, scratch, P50_P99, out)
    return float(out[0]), float(out[1])
