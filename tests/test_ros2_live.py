"""`crawld ros2` beside a realtime sim bridge and the daemon, driven from an independent DDS
participant in another process with its own type definitions (tests/ros2_peer.py), the way a
ROS 2 node drives it. Short runs: the 20 s acceptance figures are measured by
tests/ros2_acceptance.py (docs/ros2.md). Times are bounded generously (a shared 2-core box);
what they measured is printed."""

import math
import signal
import time

import pytest

from .conftest import wait_for
from .ros2_stack import Stack

ROBOT = "ros2live"


@pytest.fixture(scope="module")
def stack():
    s = Stack(ROBOT)
    try:
        s.wait_ready()
        yield s
    finally:
        s.close()


def moving(st: dict) -> bool:
    return st["speed"] > 0 and st["turn"] > 0


def test_a_twist_from_another_process_turns_the_robot_and_odom_follows(stack):
    stack.peer.send(mode="start")
    # (the posture, the gyro's calibration; a first run on a fresh checkout compiles the kernels)
    stack.wait_state(lambda st: st["mode"] == "crawling", 180, "crawling after /crawld/mode start")
    stack.peer.send(twist=[0.1, 0.03, 0.0])
    stack.wait_state(moving, 20, "the Twist's speed and turn in the daemon's state")
    # the steering loop tracks the Twist's 0.03 rad/s (1.72 °/s) once the turn has ramped in
    st = stack.wait_state(lambda st: abs(st["yaw_rate_cmd_dps"] - 1.719) < 0.01, 20,
                          "a yaw-rate set-point of 0.03 rad/s")
    h0, t0 = st["heading_deg"], time.monotonic()
    # 0.03 rad/s is 1.7 °/s; the heading sways ±5° within a gait cycle: 10° is a turn
    end = stack.wait_state(lambda st: st["heading_deg"] > h0 + 10.0, 60, "the robot turning left")
    print(f"heading +{end['heading_deg'] - h0:.1f}° in {time.monotonic() - t0:.1f} s")
    rates = [r for _, r in stack.peer.events("rates", since=t0)]
    assert rates and all(r["joints"] == 26 for r in rates if r["joint_states"]), rates
    js = sorted(r["joint_states"] for r in rates)
    print(f"/joint_states per second: median {js[len(js) // 2]}, min {js[0]}")
    assert js[len(js) // 2] >= 10  # 100 Hz on an idle box, 35 seen at load 20: generous
    if "odom" not in end:
        pytest.skip("the daemon's state carries no odom yet (issue 29 deliverable 1): no /odom")
    od = wait_for(lambda: len(stack.peer.events("odom", since=t0)) > 20 and
                  stack.peer.events("odom", since=t0), 20, what="rt/odom samples")
    yaws = [o["yaw"] for _, o in od]
    assert od[0][1]["frame"] == "odom" and od[0][1]["child"] == "base_link"
    # odom's yaw is the gyro heading's: it rose with it (5°: half the 10° seen, for the sway)
    assert max(yaws) - yaws[0] > math.radians(5), yaws


def test_bad_dds_input_is_refused_and_counted_and_the_gateway_keeps_running(stack):
    before = stack.gateway_status()
    st0 = stack.state()
    stack.peer.send(nan=True)
    stack.peer.send(mode="explode")
    after = wait_for(lambda: (g := stack.gateway_status()) and
                     g["cmd_vel_refused"] > before["cmd_vel_refused"] and
                     g["mode_refused"] > before["mode_refused"] and g, 20, every=0.2,
                     what="both refusals counted")
    assert "explode" in after["last_error"] or "not finite" in after["last_error"]
    assert stack.gateway.p.poll() is None
    st = stack.state()
    assert (st["mode"], st["speed"], st["turn"]) == (st0["mode"], st0["speed"], st0["turn"])


def test_silence_on_cmd_vel_stops_the_robot_after_the_timeout(stack):
    stack.peer.send(twist=[0.1, 0.03, 0.0])
    stack.wait_state(moving, 20, "moving")
    t0 = time.monotonic()
    stack.peer.send(quiet=True)
    stack.wait_state(lambda st: st["speed"] == 0.0, 10, "vx 0 after ros2.cmd_timeout_s")
    took = time.monotonic() - t0
    print(f"no cmd_vel → speed 0 in the daemon's state after {took:.2f} s (0.5 s + a state period)")
    assert took >= 0.4


def test_sigkill_of_the_gateway_while_moving_drops_the_velocity_and_the_daemon_carries_on(stack):
    stack.peer.send(twist=[0.1, 0.03, 0.0])
    stack.wait_state(moving, 20, "moving")
    t0 = time.monotonic()
    stack.gateway.p.send_signal(signal.SIGKILL)
    stack.gateway.p.wait(10)
    stack.wait_state(lambda st: st["speed"] == 0.0, 5, "vx 0 once the gateway's token goes")
    print(f"SIGKILL → speed 0 in the daemon's state after {time.monotonic() - t0:.2f} s")
    assert stack.daemon.p.poll() is None and stack.status() is not None
    stack.peer.send(quiet=True)
    # a new gateway takes over where the old one left
    stack.gateway = stack.start_gateway()
    wait_for(stack.gateway_status, 120, every=0.5, what="the new gateway")
    stack.peer.send(twist=[0.1, 0.03, 0.0])
    stack.wait_state(moving, 30, "moving again through the new gateway")
