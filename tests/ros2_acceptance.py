"""Issue 29's `crawld ros2` acceptance run, as a measurement (not a test: its figures depend on
the box): a realtime sim bridge, the daemon and the gateway; the independent DDS peer sends
Twist(vx 0.1, wz 0.03) for S seconds (default 20), then goes quiet. Prints one JSON object:
the yaw rate over the run from /odom (and from the daemon's gyro heading), the /joint_states
and /odom rates the peer received, and how long vx took to reach 0 after the last Twist.

    PYTHONPATH=$PWD .venv/bin/python -m tests.ros2_acceptance [SECONDS]
"""

import json
import math
import sys
import time

import numpy as np

from .ros2_stack import Stack

WZ = 0.03


def slope(ts, ys) -> float | None:
    """Least-squares rate of ys (unwrapped radians) over ts."""
    if len(ts) < 10:
        return None
    return float(np.polyfit(np.asarray(ts) - ts[0], np.unwrap(ys), 1)[0])


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    s = Stack("ros2acc")
    try:
        s.wait_ready()
        s.peer.send(mode="start")
        s.wait_state(lambda st: st["mode"] == "crawling", 120, "crawling")
        s.peer.send(twist=[0.1, WZ, 0.0])
        s.wait_state(lambda st: abs(st["yaw_rate_cmd_dps"] - math.degrees(WZ)) < 0.01, 30,
                     "the set-point")
        t0 = time.monotonic()
        time.sleep(seconds)  # the measurement window itself (nothing is waited for here)
        t1 = time.monotonic()
        s.peer.send(quiet=True)
        st = s.wait_state(lambda st: st["speed"] == 0.0, 10, "vx 0")
        stop_s = next(t for t, x in s.states if t > t1 and x["speed"] == 0.0) - t1
        states = [(t, x) for t, x in s.states if t0 <= t <= t1]
        heading = slope([t for t, _ in states], [math.radians(x["heading_deg"]) for _, x in states])
        odom = [(t, o) for t, o in s.peer.events("odom", since=t0) if t <= t1]
        rates = [r for t, r in s.peer.events("rates", since=t0 + 1) if t <= t1]
        out = {
            "seconds": round(t1 - t0, 2), "twist": {"vx": 0.1, "wz": WZ},
            "odom_yaw_rate": slope([t for t, _ in odom], [o["yaw"] for _, o in odom]),
            "gyro_heading_rate": heading,
            "odom_hz": round(len(odom) / (t1 - t0), 2),
            "joint_states_hz": {"median": float(np.median([r["joint_states"] for r in rates])),
                                "min": min(r["joint_states"] for r in rates)},
            "imu_hz_median": float(np.median([r["imu"] for r in rates])),
            "joints": sorted({r["joints"] for r in rates}),
            "stop_after_quiet_s": round(stop_s, 3),
            "mode_at_end": st["mode"],
            "gateway": s.gateway_status(),
        }
        for k in ("odom_yaw_rate", "gyro_heading_rate"):
            if out[k] is not None:
                out[k + "_vs_cmd"] = round(out[k] / WZ, 3)
                out[k] = round(out[k], 5)
        print(json.dumps(out))
    finally:
        s.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
