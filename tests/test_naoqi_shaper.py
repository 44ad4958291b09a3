"""What the NAOqi bridge sends the robot, step by step (Shaper: safe start, watchdog), and the
pure helpers around the connection (backend choice, version, backoff)."""

import numpy as np
import pytest

from bridges.common import Watchdog
from bridges.shaper import Shaper
from bridges.naoqi.backends import backoff_s, choose_backend, version_tuple
from crawld.robots import NAO as robot
from crawld.link import protocol

DT = 0.02  # 50 Hz, the bridge's default rate
N = robot.n_joints


def shaper(ramp_s=1.0, interp_s=1.0, watchdog_s=0.1, relax_after_s=2.0, relax_ramp_s=1.0):
    return Shaper(Watchdog(watchdog_s, relax_after_s, relax_ramp_s), ramp_s, interp_s)


def command(seq, q, stiffness=1.0):
    return protocol.Command(seq=seq, stamp_ns=0, ack=0, q=np.asarray(q, dtype=float),
                            stiffness=np.full(N, float(stiffness)))


class Run:
    """Drive a Shaper at 50 Hz with a fixed measured posture, recording what it sends."""

    def __init__(self, sh, q_meas, s_meas=0.0):
        self.sh, self.q_meas, self.s_meas = sh, q_meas, np.full(N, s_meas)
        self.t, self.seq = 0.0, 0
        self.sent = []  # (t, q or None, s or None)

    def steps(self, seconds, q_cmd=None, stiffness=1.0):
        for _ in range(round(seconds / DT)):
            cmd = None
            if q_cmd is not None:
                self.seq += 1
                cmd = command(self.seq, q_cmd(self.t) if callable(q_cmd) else q_cmd, stiffness)
            q, s = self.sh.step(self.t, cmd if cmd is not None else self.sh.cmd, self.q_meas,
                                self.s_meas)
            if s is not None:
                self.s_meas = s.copy()  # the robot does what it is told
            self.sent.append((self.t, q, s))
            self.t += DT
        return self

    def positions(self):
        return [(t, q) for t, q, _ in self.sent if q is not None]

    def stiffnesses(self):
        return [(t, s) for t, _, s in self.sent if s is not None]


def test_no_command_yet_sends_nothing_at_all():
    run = Run(shaper(), robot.crawl()).steps(3.0)
    assert run.sent and all(q is None and s is None for _, q, s in run.sent)
    assert run.sh.phase == "idle"


def test_stiffness_ramps_up_over_ramp_s_before_the_first_position_is_sent():
    target = robot.crawl() + 0.2
    run = Run(shaper(ramp_s=1.0), robot.crawl()).steps(3.0, target)
    first_q = run.positions()[0][0]
    ramp = run.stiffnesses()
    assert ramp[0][1].max() == pytest.approx(DT / 1.0)  # one 50 Hz step of a 1 s ramp
    assert np.all(np.diff([s.max() for _, s in ramp]) > 0)  # rising, never jumping
    full = next(t for t, s in ramp if s.min() == 1.0)
    assert full == pytest.approx(1.0, abs=2 * DT) and first_q >= full


def test_first_motion_interpolates_smoothly_from_the_measured_angles_to_the_command():
    q_meas, target = robot.crawl(), robot.crawl() + 0.3
    run = Run(shaper(ramp_s=0.5, interp_s=1.0), q_meas).steps(3.0, target)
    pos = run.positions()
    np.testing.assert_allclose(pos[0][1], q_meas, atol=0.01)  # starts where the robot is
    steps = np.abs(np.diff([q for _, q in pos], axis=0)).max()
    assert steps < 0.3 * 1.5 * DT / 1.0 + 1e-9  # smoothstep peak slope 1.5 · span / interp_s
    np.testing.assert_allclose(pos[-1][1], target)
    assert run.sh.phase == "track"


def test_limp_commands_move_nothing_and_send_no_positions():
    # An idle daemon echoes the measured stiffness (0): nothing is held, nothing may move.
    run = Run(shaper(), robot.crawl()).steps(2.0, robot.crawl() + 0.5, stiffness=0.0)
    assert run.positions() == [] and run.stiffnesses() == []
    assert run.sh.phase == "ramp"


def test_silence_holds_the_measured_positions_once_then_ramps_stiffness_to_zero():
    q_meas = robot.crawl()
    run = Run(shaper(watchdog_s=0.1, relax_after_s=1.0, relax_ramp_s=0.5), q_meas)
    run.steps(3.0, lambda t: q_meas + 0.1 * np.sin(t))
    t_last_cmd = run.t - DT
    run.steps(3.0)
    after = [(t, q, s) for t, q, s in run.sent if t > t_last_cmd]
    holds = [(t, q) for t, q, _ in after if q is not None]
    assert len(holds) == 1  # once, then no target changes any more
    assert holds[0][0] - t_last_cmd == pytest.approx(0.1, abs=DT + 1e-9)
    np.testing.assert_allclose(holds[0][1], q_meas)
    ramp = [(t, s) for t, _, s in after if s is not None]
    assert ramp[0][0] - t_last_cmd >= 0.1 + 1.0 - 1e-9  # not before watchdog + relax_after
    assert ramp[-1][1].max() == 0.0
    assert ramp[-1][0] - t_last_cmd <= 0.1 + 1.0 + 0.5 + DT
    assert run.sh.phase == "relaxed"


def test_commands_after_a_relax_start_again_with_ramp_and_interpolation():
    q_meas = robot.crawl()
    run = Run(shaper(relax_after_s=0.5, relax_ramp_s=0.2), q_meas)
    run.steps(3.0, q_meas + 0.1).steps(2.0)
    assert run.sh.phase == "relaxed"
    restart = len(run.sent)
    run.steps(3.0, q_meas + 0.4)
    again = run.sent[restart:]
    first_q = next(i for i, (_, q, _) in enumerate(again) if q is not None)
    assert all(s is None or s.max() < 1.0 for _, _, s in again[:first_q])
    np.testing.assert_allclose(again[first_q][1], q_meas, atol=0.01)


def test_a_command_far_from_the_held_posture_after_a_hold_is_interpolated_not_jumped():
    q_meas = robot.crawl()
    run = Run(shaper(relax_after_s=5.0), q_meas).steps(3.0, q_meas).steps(0.5)
    assert run.sh.phase == "hold"
    restart = len(run.sent)
    run.steps(0.1, q_meas + 0.5)
    q = [q for _, q, _ in run.sent[restart:] if q is not None]
    assert np.abs(q[0] - q_meas).max() < 0.05


def test_stiffness_falls_at_once_when_commanded_down():
    run = Run(shaper(), robot.crawl()).steps(3.0, robot.crawl(), stiffness=1.0)
    run.steps(DT, robot.crawl(), stiffness=0.3)
    assert run.sent[-1][2].max() == pytest.approx(0.3)


def test_reconnect_keeps_the_watchdog_on_a_robot_we_had_stiffened():
    run = Run(shaper(relax_after_s=0.5, relax_ramp_s=0.2), robot.crawl())
    run.steps(3.0, robot.crawl())
    run.sh.reset()
    run.s_meas = np.ones(N)  # NAOqi still holds the joints
    run.steps(2.0)
    assert run.stiffnesses()[-1][1].max() == 0.0 and run.sh.phase == "relaxed"


@pytest.mark.parametrize("requested, version, has_dcm, chosen", [
    ("auto", "2.1.4.13", True, "dcm"),
    ("auto", "2.8.6.23", False, "almotion"),
    ("auto", "2.9.5.172", False, "almotion"),
    ("auto", "2.1.4.13", False, "almotion"),  # DCM service not offered
    ("auto", "", True, "almotion"),  # unknown version: ALMotion works on every 2.x
    ("almotion", "2.1.4.13", True, "almotion"),
    ("dcm", "2.1.4.13", True, "dcm"),
])
def test_backend_choice_follows_config_then_naoqi_version(requested, version, has_dcm, chosen):
    assert choose_backend(requested, version, has_dcm) == chosen


def test_dcm_requested_on_a_robot_without_dcm_is_a_clear_error():
    with pytest.raises(ConnectionError, match="no DCM.*almotion"):
        choose_backend("dcm", "2.8.6.23", False)


def test_version_text_is_compared_as_numbers():
    assert version_tuple("2.10.1") > version_tuple("2.8.6.23") > version_tuple("2.1.4.13")
    assert version_tuple("garbage") == ()


def test_reconnect_backoff_doubles_from_half_a_second_to_five():
    assert [backoff_s(n, 0.5, 5.0) for n in range(1, 7)] == [0.5, 1.0, 2.0, 4.0, 5.0, 5.0]
