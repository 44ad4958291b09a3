"""The odometry on the simulated NAO, through the real `crawld sim` process (lockstep bridge
process + daemon over zenoh): from the joint encoders, the contact flags, the IMU and the gyro
alone, the torso's final position within a few per cent of the distance crawled, judged against
the simulator's pose (which the odometry never reads: tests/test_odometry_seam.py)."""

from __future__ import annotations

import math

from tests.test_gait_crawl import sim


def test_odometry_follows_the_crawl_within_a_few_per_cent_of_the_distance():
    r = sim("--seconds", "20", "--seed", "1")
    true = math.hypot(r["distance_m"], r["lateral_m"])
    assert true > 1.0 and not r["fell"]
    # measured: 4.4 % at 20 s, 4.6 % at 60 s (seed 1), 4.3–4.9 % on seeds 2–3 (docs/gait.md
    # "Odometry"); the bound leaves room for the physics and the gait to change a little, not
    # for a broken estimator (35 % short with the knees' swing drag counted, 8 % without the
    # stance window)
    assert r["odom_error_m"] <= 0.08 * true, r
    assert abs(r["odom_distance_m"] - true) <= 0.08 * true, r
