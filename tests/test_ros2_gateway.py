"""The ROS 2 gateway in one process, on real zenoh and real DDS (Cyclone on loopback, a domain
of its own): a real Daemon object answers the relayed commands with its own validation (its
control loop is not run, so no physics); the daemon's state and the bridge's sensor samples
are fed as the daemon and a lockstep sim bridge put them on zenoh."""

import json
import math
import re
import time

import numpy as np
import pytest

from crawld import config, robots
from crawld.daemon.service import Daemon
from crawld.link import protocol
from crawld.link.zsession import open_session, query_json
from crawld.ros2 import convert, dds, gateway, msgs

from .conftest import endpoint, wait_for
from .ros2_peer import free_domain

ROBOT = "gw"
NS = "nao1"


class Stack:
    """Daemon (not ticking) + gateway on one zenoh link, a test-side DDS participant."""

    def __init__(self):
        ep = endpoint()
        self.cfg = config.Config()
        self.dsess = open_session([ep])
        self.daemon = Daemon(self.cfg, self.dsess, ROBOT)
        self.gsess = open_session([], [ep])
        self.domain = free_domain()
        self.gw = gateway.Gateway(self.cfg, self.gsess, ROBOT, dds.Participant(self.domain, NS),
                                  robots.get("nao"))
        self.peer = dds.Participant(self.domain, NS)  # the "ROS side"
        self.cmd = self.peer.writer("cmd_vel", msgs.Twist)
        self.mode = self.peer.writer("crawld/mode", msgs.String)
        self.diag = self.peer.reader("diagnostics", msgs.DiagnosticArray)
        wait_for(lambda: self.cmd.get_matched_subscriptions(), 20, what="cmd_vel matched")
        wait_for(lambda: self.mode.get_matched_subscriptions(), 20, what="mode matched")
        # the gateway reaches the daemon (a query answered) before the tests start
        wait_for(lambda: query_json(self.gsess, f"crawl/{ROBOT}/status", timeout=0.5), 20,
                 what="daemon status over zenoh")

    def twist(self, vx, wz, vy=0.0):
        self.cmd.write(msgs.Twist(linear=msgs.Vector3(x=vx, y=vy), angular=msgs.Vector3(z=wz)))

    def close(self):
        self.gw.close()
        self.daemon.close()
        self.gsess.close()
        self.dsess.close()


@pytest.fixture(scope="module")
def stack():
    s = Stack()
    yield s
    s.close()


def diagnostics_until(stack, cond, timeout=10.0):
    def seen():
        for d in stack.diag.take(32):
            for st in d.status:
                if cond(st):
                    return st
        return None
    return wait_for(seen, timeout, every=0.05, what="a matching /diagnostics entry")


def test_cmd_vel_drives_the_daemons_velocity_and_other_axes_are_ignored_and_counted(stack):
    ignored = stack.gw.counts["axes_ignored"]
    stack.twist(0.1, 0.02, vy=0.05)
    wait_for(lambda: stack.daemon.ctl.speed_cmd > 0 and stack.daemon.ctl.turn_cmd > 0, 10,
             what="the daemon's speed and turn from the Twist")
    assert stack.gw.counts["axes_ignored"] == ignored + 1


def test_no_cmd_vel_for_cmd_timeout_s_stops_the_robot(stack):
    stack.twist(0.1, 0.0)
    wait_for(lambda: stack.daemon.ctl.speed_cmd > 0, 10, what="moving")
    timeouts, sent = stack.gw.counts["cmd_timeouts"], time.monotonic()
    wait_for(lambda: stack.daemon.ctl.speed_cmd == 0.0, 10, what="vx 0 after the timeout")
    # at the earliest after ros2.cmd_timeout_s (0.5 s); how late on a loaded box is not bounded
    assert time.monotonic() - sent >= stack.cfg.ros2.cmd_timeout_s - 0.05
    assert stack.gw.counts["cmd_timeouts"] == timeouts + 1


def test_nan_twist_and_unknown_mode_are_refused_counted_and_reported_and_change_nothing(stack):
    stack.twist(0.1, 0.0)
    wait_for(lambda: stack.daemon.ctl.speed_cmd > 0, 10, what="moving")
    before = (stack.daemon.ctl.speed_cmd, stack.daemon.ctl.turn_cmd, stack.daemon.ctl.mode)
    refused = dict(stack.gw.counts)
    stack.twist(math.nan, 0.0)
    stack.mode.write(msgs.String(data="explode"))
    wait_for(lambda: stack.gw.counts["mode_refused"] == refused["mode_refused"] + 1, 10,
             what="the mode refused")
    wait_for(lambda: stack.gw.counts["cmd_vel_refused"] == refused["cmd_vel_refused"] + 1, 10,
             what="the NaN refused")
    assert (stack.daemon.ctl.speed_cmd, stack.daemon.ctl.turn_cmd, stack.daemon.ctl.mode) == before
    st = diagnostics_until(stack, lambda st: st.name == f"crawld/{ROBOT}/ros2"
                           and st.level == msgs.WARN)
    values = {kv.key: kv.value for kv in st.values}
    assert int(values["mode_refused"]) >= 1 and int(values["cmd_vel_refused"]) >= 1


def test_a_twist_the_gait_cannot_reach_is_refused_with_the_daemons_range(stack):
    n = stack.gw.counts["cmd_vel_refused"]
    stack.twist(5.0, 0.0)
    wait_for(lambda: stack.gw.counts["cmd_vel_refused"] == n + 1, 10, what="refused")
    assert "vel.vx" in stack.gw.last_error and "[" in stack.gw.last_error, stack.gw.last_error


def test_a_mode_the_daemon_refuses_comes_back_as_a_refusal(stack):
    n = stack.gw.counts["mode_refused"]
    stack.mode.write(msgs.String(data="start"))  # no bridge sample yet: the daemon says no
    wait_for(lambda: stack.gw.counts["mode_refused"] == n + 1, 10, what="refused by the daemon")
    assert "no sensor sample" in stack.gw.last_error, stack.gw.last_error


def test_state_odom_becomes_odom_and_tf_in_the_namespace(stack):
    odom_r = stack.peer.reader("odom", msgs.Odometry)
    tf_r = stack.peer.reader("tf", msgs.TFMessage, qos="tf")
    pub = stack.dsess.declare_publisher(f"crawl/{ROBOT}/state")
    state = {"mode": "crawling", "odom": {"x": 0.5, "y": 0.25, "yaw_deg": 90.0, "vx": 0.1,
                                          "wz": 0.03}}

    def odom():
        pub.put(json.dumps(state))
        got = odom_r.take(8)
        return got[-1] if got else None

    od = wait_for(odom, 20, every=0.05, what="rt/nao1/odom")
    assert od.header.frame_id == "nao1/odom" and od.child_frame_id == "nao1/base_link"
    assert (od.pose.pose.position.x, od.pose.pose.position.y) == (0.5, 0.25)
    assert od.pose.pose.orientation.z == pytest.approx(math.sqrt(0.5))
    tf = wait_for(lambda: tf_r.take(8), 10, every=0.05, what="rt/nao1/tf")[-1]
    assert tf.transforms[0].child_frame_id == "nao1/base_link"
    # a daemon without odometry (no `odom` in its state): nothing made up
    def handled(heading):  # samples of one publisher arrive in order: the earlier are done
        pub.put(json.dumps({"mode": "crawling", "heading_deg": heading}))
        wait_for(lambda: (stack.gw._state or {}).get("heading_deg") == heading, 10)

    handled(3.0)
    n = stack.gw.counts["odom"]
    handled(4.0)
    assert stack.gw.counts["odom"] == n
    pub.undeclare()


def test_robot_description_is_latched_for_a_reader_that_comes_late(stack):
    r = stack.peer.reader("robot_description", msgs.String, qos="latched")
    got = wait_for(lambda: r.take(1), 20, every=0.05, what="the latched URDF")
    urdf = got[0].data
    assert '<link name="base_link"/>' in urdf and '<child link="torso"/>' in urdf
    shipped = open(robots.get("nao").urdf).read()
    assert urdf.count("<joint ") == shipped.count("<joint ") + 1  # and base_link's fixed one
    # every moving joint of the model is one /joint_states names (the hands' open/close joints
    # are in /joint_states and not in this URDF: robot_state_publisher skips those)
    assert set(re.findall(r'<joint name="([^"]+)" type="revolute"', urdf)) <= set(
        robots.get("nao").names)


def test_lockstep_sensor_samples_become_joint_states_imu_and_clock_in_sim_time(stack):
    nao = robots.get("nao")
    js_r = stack.peer.reader("joint_states", msgs.JointState)
    imu_r = stack.peer.reader("imu/data", msgs.Imu)
    clock_r = stack.peer.reader("clock", msgs.Clock, qos="clock")
    keys = protocol.keys(ROBOT)
    status = stack.dsess.declare_queryable(
        keys["status"], lambda q: q.reply(keys["status"], json.dumps({"mode": "lockstep"})))
    pub = stack.dsess.declare_publisher(keys["sensors"])
    wait_for(lambda: stack.gw.lockstep, 10, every=0.05, what="the bridge's lockstep seen")
    q = np.linspace(-0.5, 0.5, nao.n_joints)
    seq = [100]

    def sample():
        seq[0] += 1
        s = protocol.Sensor(seq=seq[0], stamp_ns=time.monotonic_ns(), sim_time=seq[0] * 0.01,
                            ack=0, q=q, dq=np.zeros(nao.n_joints),
                            stiffness=np.ones(nao.n_joints), imu_angle=np.array([0.0, 1.0, 0.0]),
                            gyro=np.array([0.0, 0.0, 0.1]), acc=np.array([0.0, 0.0, 9.81]))
        pub.put(protocol.encode_sensor(s))
        return js_r.take(8)

    js = wait_for(sample, 20, every=0.02, what="rt/nao1/joint_states")[-1]
    assert js.name == list(nao.names)
    assert np.allclose(js.position, q, atol=1e-6)  # float32 on the bridge link
    t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
    assert t == pytest.approx(round(t / 0.01) * 0.01) and t < 10  # sim time, not the epoch
    im = wait_for(lambda: imu_r.take(8), 10, every=0.02, what="rt/nao1/imu/data")[-1]
    assert im.header.frame_id == "nao1/torso" and im.angular_velocity.z == pytest.approx(0.1)
    ck = wait_for(lambda: clock_r.take(8), 10, every=0.02, what="rt/nao1/clock")[-1]
    assert 1.0 < ck.clock.sec + ck.clock.nanosec * 1e-9 < 10
    status.undeclare()
    pub.undeclare()


def test_the_daemon_drops_its_velocity_when_the_gateways_token_goes():
    ep = endpoint()
    dsess = open_session([ep])
    d = Daemon(config.Config(), dsess, "tok")
    gsess = open_session([], [ep])  # stands for a `crawld ros2` process
    try:
        token = gsess.liveliness().declare_token("crawl/tok/alive/ros2")  # kept: dropped, it goes
        wait_for(lambda: d.status()["ros2_alive"], 10, what="the gateway's token seen")
        wait_for(lambda: d.handle("vel", b'{"vx": 0.1, "wz": 0}')[0], 10, what="vel accepted")
        assert d.ctl.speed_cmd > 0
        gsess.close()  # the process gone: its session, and the token, with it
        wait_for(lambda: d.ctl.speed_cmd == 0.0, 10, what="velocity dropped on the token's loss")
        assert not d.status()["ros2_alive"]
        assert not d.stop.is_set()  # the daemon itself carries on
    finally:
        d.close()
        dsess.close()


def test_topic_names_frames_and_bad_options():
    assert dds.topic_name("", "cmd_vel") == "rt/cmd_vel"
    assert dds.topic_name("nao1", "imu/data") == "rt/nao1/imu/data"
    assert dds.frame("nao1", "odom") == "nao1/odom"
    assert dds.namespace("/lab/nao1/") == "lab/nao1"
    for bad in ("1nao", "na-o", "a//b"):
        with pytest.raises(dds.Ros2Error, match="namespace"):
            dds.namespace(bad)
    assert dds.domain_id("7") == 7
    for bad in ("-1", "233", "x"):
        with pytest.raises(dds.Ros2Error, match=r"domain.*0\.\.232"):
            dds.domain_id(bad)


def test_rate_cap_passes_a_jittery_100_hz_stream_and_caps_a_faster_one():
    cap = gateway.RateCap(100.0)
    jitter = np.random.default_rng(1).uniform(-0.003, 0.003, 1000)
    assert sum(cap.allow(i * 0.01 + j) for i, j in enumerate(jitter)) >= 995
    cap = gateway.RateCap(100.0)
    assert sum(cap.allow(i * 0.002) for i in range(5000)) <= 1003  # 10 s at 500 Hz


def test_twist_and_mode_parsing():
    vx, wz, other = convert.twist_velocity(msgs.Twist(linear=msgs.Vector3(x=0.1),
                                                      angular=msgs.Vector3(x=0.2, z=0.03)))
    assert (vx, wz, other) == (0.1, 0.03, True)
    with pytest.raises(convert.Refused, match="angular.z not finite"):
        convert.twist_velocity(msgs.Twist(angular=msgs.Vector3(z=math.inf)))
    assert convert.mode_word(msgs.String(data=" rest\n")) == "rest"
    with pytest.raises(convert.Refused, match="start, stop, rest"):
        convert.mode_word(msgs.String(data="x" * 500))


def test_a_cmd_vel_stream_keeps_the_steering_loops_reference_and_integral():
    from crawld.daemon.controller import Controller

    ctl = Controller(config.Config())
    st = ctl.steering
    ctl.command("vel", (0.8, 0.5, 0.1, 0.02))  # hold → track: the loop (re)starts
    assert st._retarget and st.hold is None
    st._retarget, st.ref, st.integral = False, 12.5, 3.0  # as after some ticks of tracking
    for turn in (0.5, 0.5, 0.7):  # the same rate again, then another: no restart
        ctl.command("vel", (0.8, turn, 0.1, 0.02))
        assert (st._retarget, st.ref, st.integral) == (False, 12.5, 3.0)
    ctl.command("vel", (0.8, 0.0, 0.1, 0.0))  # track → hold: the heading then is held
    assert st._retarget and st.hold is not None
    st._retarget = False
    ctl.command("vel", (0.8, 0.0, 0.1, 0.0))  # holding, again: the same heading stays held
    assert not st._retarget


def test_the_cli_refuses_a_bad_domain_or_namespace_naming_it():
    from .conftest import run_cli

    r = run_cli("ros2", "--domain", "300", timeout=120)
    assert r.returncode == 2 and "domain" in r.stderr and "0..232" in r.stderr, r.stderr
    r = run_cli("ros2", "--namespace", "1nao", timeout=120)
    assert r.returncode == 2 and "namespace" in r.stderr, r.stderr
