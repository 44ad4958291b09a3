"""Fall limits as the torso's true tilt, and `rest` / `start` from prone in the controller, tick by
tick without I/O (the sim test is tests/reliability/test_rest.py)."""

import math

import numpy as np
import pytest

from crawld.core import keyframes
from crawld.robots import NAO as robot
from crawld.robots.nao import posture  # the keyframes themselves
from crawld.core import safety
from crawld.config import Config
from crawld.daemon.controller import Controller
from crawld.link.protocol import CONTACT_BITS, Sensor

CFG = Config()
DT = 0.01
TORSO = 1 << CONTACT_BITS.index("Torso")
HANDS_KNEES = sum(1 << CONTACT_BITS.index(n) for n in ("LHand", "RHand", "LKnee", "RKnee"))


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def imu_angles(r: np.ndarray) -> np.ndarray:
    """AngleX, AngleY (ZYX Euler roll, pitch) of a torso orientation, as the IMU reports them."""
    return np.array([math.atan2(r[2, 1], r[2, 2]), math.asin(-r[2, 0]), 0.0])


def deg(*a):
    return [math.radians(v) for v in a]


# --- the tilt maths -------------------------------------------------------------------------

def test_a_40_degree_euler_roll_at_the_crawl_pitch_is_20_degrees_of_lateral_tilt():
    lateral, forward = safety.tilts(deg(40, 57))
    assert lateral == pytest.approx(20.5, abs=0.1)  # asin(sin 40° · cos 57°)
    assert forward < CFG.safety.max_pitch_deg
    assert safety.fallen(np.array(deg(40, 57, 0)), CFG.safety) == ""  # 40° of Euler roll: no fall


def test_lateral_tilt_is_the_elevation_of_the_torsos_left_right_axis_for_any_orientation():
    rng = np.random.default_rng(3)
    for _ in range(200):
        r = rx(rng.uniform(-math.pi, math.pi)) @ ry(rng.uniform(-1.5, 1.5)) @ rx(rng.uniform(-3, 3))
        lateral, _ = safety.tilts(imu_angles(r))
        assert lateral == pytest.approx(math.degrees(math.asin(r[2, 1])), abs=1e-6)


def test_tipping_over_sideways_from_hands_and_knees_is_the_lateral_tilt_itself():
    for tip in (10, 30, 45):  # rolled about the world's forward axis, from the crawl's 57° pitch
        lateral, forward = safety.tilts(imu_angles(rx(math.radians(tip)) @ ry(math.radians(57))))
        assert lateral == pytest.approx(tip, abs=1e-6)
        assert forward == pytest.approx(57, abs=1e-6)


def test_lying_prone_the_lateral_tilt_is_defined_and_the_euler_roll_is_not():
    for roll in (0, 97, -108, 180):  # prone at 90° pitch: Euler roll is arbitrary
        assert safety.tilts(deg(roll, 90))[0] == pytest.approx(0, abs=1e-9)
    lateral, forward = safety.tilts(imu_angles(rx(math.radians(20)) @ ry(math.radians(90))))
    assert (lateral, forward) == (pytest.approx(20), pytest.approx(90))


def test_forward_tilt_carries_on_past_90_degrees_head_down():
    # 18° head-down beyond prone: the IMU reads pitch 72°, roll 180°
    assert safety.tilts(deg(180, 72))[1] == pytest.approx(108)
    assert safety.tilts(imu_angles(ry(math.radians(108))))[1] == pytest.approx(108)
    assert safety.tilts(deg(0, -90))[1] == pytest.approx(-90)  # on its back


def test_prone_pitch_is_a_fall_on_hands_and_knees_but_not_while_lying_down():
    prone = np.array(deg(0, 90, 0))
    assert "pitch" in safety.fallen(prone, CFG.safety)
    assert safety.fallen(prone, CFG.safety, lying=True) == ""
    assert safety.prone(prone, CFG.safety) and not safety.prone(np.array(deg(0, 57, 0)),
                                                                 CFG.safety)


def test_lying_down_the_lateral_limit_and_the_back_still_count():
    rolled = imu_angles(rx(math.radians(CFG.safety.max_roll_deg + 5)) @ ry(math.radians(90)))
    assert "lateral" in safety.fallen(rolled, CFG.safety, lying=True)
    assert "pitch" in safety.fallen(np.array(deg(0, -90, 0)), CFG.safety, lying=True)


# --- the controller ---------------------------------------------------------------------------

def sample(t, q=None, pitch=57.0, lateral=0.0, stiffness=1.0, contacts=HANDS_KNEES) -> Sensor:
    n = robot.n_joints
    r = rx(math.radians(lateral)) @ ry(math.radians(pitch))
    return Sensor(seq=1, stamp_ns=0, sim_time=t, ack=0,
                  q=np.array(robot.crawl() if q is None else q, float), dq=np.zeros(n),
                  stiffness=np.full(n, stiffness), imu_angle=imu_angles(r), gyro=np.zeros(3),
                  acc=np.array([0, 0, 9.81]), contacts=contacts)


class Robot:
    """A controller ticked against a robot that tracks its targets; pitch and contacts follow a
    scripted lowering (hands and knees → prone) or stay put."""

    def __init__(self, pitch=57.0, contacts=HANDS_KNEES, stiffness=1.0):
        self.c = Controller(CFG, np.random.default_rng(1))
        self.t, self.pitch, self.lateral, self.contacts = 0.0, pitch, 0.0, contacts
        self.q, self.stiffness = robot.crawl(), stiffness
        self.qs, self.stiff, self.modes = [], [], []
        self.tick(1)

    def tick(self, n, lowering=False):
        for _ in range(n):
            if lowering and self.c.mode == "resting":  # the sim's figures, roughly
                self.pitch = min(90.0, self.pitch + 33.0 * DT / CFG.daemon.rest_s)
                self.contacts |= TORSO if self.pitch > 80 else 0
            s = sample(self.t, self.q, self.pitch, self.lateral, self.stiffness, self.contacts)
            q, st = self.c.update(s, DT)
            self.q, self.stiffness = q.copy(), float(st.mean())
            self.qs.append(q.copy())
            self.stiff.append(st.copy())
            self.modes.append(self.c.mode)
            self.t += DT

    def seconds(self, s, **kw):
        self.tick(int(round(s / DT)), **kw)


def test_rest_plays_the_lowering_keyframes_at_full_stiffness_and_only_then_relaxes():
    r = Robot()
    r.c.command("mode", "start")
    r.seconds(CFG.daemon.posture_s + 1.0)
    assert r.c.mode == "crawling"
    r.c.command("mode", "rest")
    n0 = len(r.qs)
    r.seconds(CFG.daemon.rest_s + CFG.daemon.rest_relax_s + 0.2, lowering=True)
    qs, st = np.array(r.qs[n0:]), np.array(r.stiff[n0:])
    lower = int(CFG.daemon.rest_s / DT) - 1
    assert r.c.mode == "resting" and r.c.fault == ""  # prone pitch, torso down: no fall
    assert np.all(st[:lower] == 1.0)  # held stiff while lowering...
    np.testing.assert_allclose(qs[lower], robot.prone(), atol=1e-6)  # ...to the prone posture
    assert np.all(st[-5:] == 0.0) and r.c.rested  # then relaxed
    # through the keyframes (elbows out on the way down, then folded back), never faster than
    # the slew limit
    i = robot.index["LShoulderRoll"]
    assert qs[:, i].max() == pytest.approx(posture.ELBOWS_OUT["ShoulderRoll"], abs=1e-3)
    assert qs[-1, i] == pytest.approx(posture.PRONE_LEFT["ShoulderRoll"])
    assert np.all(np.abs(np.diff(qs, axis=0)) <= safety.slew_step(robot, DT, CFG.safety.slew_scale)
                  + 1e-12)


def test_rolling_onto_a_side_while_lying_down_is_a_fall():
    r = Robot()
    r.c.command("mode", "rest")
    r.seconds(1.0, lowering=True)
    r.lateral = CFG.safety.max_roll_deg + 5
    r.tick(1)
    assert (r.c.mode, r.c.fault) == ("fault", "fallen")


def test_rest_when_already_fallen_on_a_side_relaxes_where_it_lies():
    r = Robot()
    r.lateral = 80.0
    r.c.command("mode", "rest")
    q0 = r.q.copy()
    r.seconds(CFG.daemon.rest_relax_s + 0.1)
    assert r.c.mode == "resting" and r.c.rested
    np.testing.assert_allclose(r.qs[-1], q0)  # no keyframes on a robot lying on its side


def test_rest_when_already_prone_goes_straight_to_the_prone_posture():
    r = Robot(pitch=90.0, contacts=TORSO)
    r.c.command("mode", "rest")
    n0 = len(r.qs)
    r.seconds(CFG.daemon.rest_s + CFG.daemon.rest_relax_s)
    np.testing.assert_allclose(r.qs[-1], robot.prone(), atol=1e-6)
    assert r.c.rested and r.c.fault == ""
    roll = np.array(r.qs[n0:])[:, robot.index["LShoulderRoll"]]
    assert roll.max() <= robot.prone()[robot.index["LShoulderRoll"]] + 1e-9  # not via elbows-out


def test_start_from_prone_holds_the_heading_it_has_once_up_not_the_ill_defined_one_lying():
    lying = Robot(pitch=90.0, contacts=TORSO, stiffness=0.0)
    lying.c.command("mode", "start")
    assert lying.c.steering.hold is None  # at 90° pitch the torso's heading means nothing
    kneeling = Robot(pitch=57.0, contacts=HANDS_KNEES, stiffness=0.0)
    kneeling.c.command("mode", "start")
    assert kneeling.c.steering.hold == pytest.approx(0.0)  # the heading before the start


def test_start_from_prone_is_allowed_and_gets_up_through_the_getup_keyframes():
    r = Robot(pitch=90.0, contacts=TORSO, stiffness=0.0)
    assert r.c.upright() == ""  # lying on the belly is a posture to start from
    r.c.command("mode", "start")
    assert r.c.mode == "posture"
    frames = keyframes.timed(robot.getup, CFG.daemon.getup_s)
    n0 = len(r.qs)
    r.seconds(sum(d for _, d in frames) - 0.05)
    assert r.c.mode == "posture" and r.c.fault == ""  # prone pitch and torso contact: expected
    r.pitch, r.contacts = 57.0, HANDS_KNEES
    r.seconds(0.2 + CFG.imu.calibrate_s)  # up, then still while the gyro bias is learned
    assert r.c.mode == "crawling"
    up = r.modes.index("crawling", n0)  # the tick the get-up ended: on the crawl posture
    np.testing.assert_allclose(r.qs[up], robot.crawl(), atol=1e-6)
    knees = [q[robot.index["LHipYawPitch"]] for q in r.qs[n0:up]]
    assert min(knees) < -0.9  # through the keyframes (HipYawPitch brings the knees under)


def test_start_while_fallen_on_a_side_is_still_refused():
    r = Robot()
    r.c.command("mode", "start")
    r.seconds(CFG.daemon.posture_s + 0.5)
    r.lateral = 60.0
    r.tick(1)
    assert r.c.fault == "fallen"
    with pytest.raises(Exception, match="not back in posture"):
        r.c.command("mode", "start")


def getting_up(r: Robot) -> bool:
    """A second into `start`: the GETUP keyframes bring the knees under (HipYawPitch), the plain
    interpolation to the crawl posture does not."""
    r.seconds(1.5)
    return r.c.mode == "posture" and r.qs[-1][robot.index["LHipYawPitch"]] < -0.3


def test_start_from_the_rest_posture_after_a_bridge_loss_gets_up():
    r = Robot()
    r.c.command("mode", "rest")
    r.seconds(CFG.daemon.rest_s + CFG.daemon.rest_relax_s + 0.1, lowering=True)
    r.c.sensor_lost()
    r.tick(1)  # the bridge is back, the robot still lies prone
    assert (r.c.mode, r.c.fault) == ("fault", "bridge lost")
    assert r.c.upright() == ""
    r.c.command("mode", "start")
    assert getting_up(r)


def test_after_a_fall_onto_the_belly_start_needs_a_rest_first():
    r = Robot()
    r.c.command("mode", "start")
    r.seconds(CFG.daemon.posture_s + 0.5)
    r.pitch, r.contacts = 95.0, TORSO  # fell forward onto its front
    r.tick(1)
    assert r.c.fault == "fallen"
    with pytest.raises(Exception, match="not back in posture"):
        r.c.command("mode", "start")
    r.c.command("mode", "rest")  # relaxes it where it lies (prone: into the rest posture)
    r.seconds(1.0)
    r.c.command("mode", "start")
    assert getting_up(r)
