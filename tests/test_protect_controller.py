"""The controller acts on the protection: a robot-reported status 3 faults at once and holds the
joints; a hot joint rests the robot, then faults; `start` is refused naming the joint until it
has cooled below protect.resume_c."""

import numpy as np
import pytest

from crawld.config import Config
from crawld.daemon.commands import CommandError
from crawld.daemon.controller import Controller
from crawld.link import protocol
from crawld.link.protocol import Sensor
from crawld.robots import NAO as robot

DT = 0.01
HAS = protocol.HAS_TEMPERATURE | protocol.HAS_TEMP_STATUS | protocol.HAS_BATTERY
KNEE = robot.index["LKneePitch"]


class Robot:
    """A robot that follows the targets, with the knee's temperature and status as set."""

    def __init__(self):
        self.t, self.q, self.knee_c, self.status = 0.0, robot.crawl(), 40.0, 0

    def sample(self) -> Sensor:
        n = robot.n_joints
        temp, st = np.full(n, 40.0), np.zeros(n, dtype=np.uint8)
        temp[KNEE], st[KNEE] = self.knee_c, self.status
        self.t += DT
        return Sensor(seq=1, stamp_ns=0, sim_time=self.t, ack=0, q=self.q.copy(), dq=np.zeros(n),
                      stiffness=np.ones(n), imu_angle=np.array([0.0, 1.0, 0.0]),
                      gyro=np.zeros(3), acc=np.array([0, 0, 9.81]), contacts=0b1111,
                      battery=0.9, temperature=temp, temp_status=st, has=HAS)

    def run(self, c: Controller, seconds: float) -> list[np.ndarray]:
        out = []
        for _ in range(round(seconds / DT)):
            q, _ = c.update(self.sample(), DT)
            self.q = q.copy()
            out.append(self.q)
        return out


def crawling() -> tuple[Controller, Robot]:
    c, r = Controller(Config(), np.random.default_rng(1)), Robot()
    r.run(c, DT)
    c.command("mode", "start")
    r.run(c, c.cfg.daemon.posture_s + 0.2)
    assert c.mode == "crawling"
    return c, r


def test_status_3_faults_at_once_with_no_new_targets_and_status_0_lets_it_start():
    c, r = crawling()
    r.status = 3
    r.run(c, 0.11)  # the protection judges at 10 Hz of robot time
    assert c.mode == "fault" and c.fault == "LKneePitch critically hot (robot status 3)"
    held = r.run(c, 0.5)
    assert all(np.array_equal(q, held[0]) for q in held)  # no new targets
    with pytest.raises(CommandError, match="LKneePitch reports temperature status 3"):
        c.command("mode", "start")
    r.status = 0
    r.run(c, 0.11)
    c.command("mode", "start")
    assert c.mode == "posture"


def test_a_hot_knee_rests_then_faults_and_start_waits_for_resume_c():
    c, r = crawling()
    r.knee_c = 70.5
    r.run(c, 0.11)
    assert c.mode == "resting" and c.fault == ""
    r.run(c, c.cfg.daemon.rest_s + c.cfg.daemon.rest_relax_s + 0.2)
    assert c.mode == "fault" and c.fault == "overheated: LKneePitch 70.5 °C"
    assert c.snapshot()["temperature_c"] == {"max": 70.5, "joint": "LKneePitch"}
    r.knee_c = 56.0
    r.run(c, 0.11)
    with pytest.raises(CommandError, match="LKneePitch at 56.0 °C"):
        c.command("mode", "start")
    assert c.mode == "fault"  # refused: nothing changed
    r.knee_c = 54.0
    r.run(c, 0.11)
    c.command("mode", "start")
    assert c.mode == "posture" and c.snapshot()["protect"]["state"] == "ok"
