"""The iCub behind the robot seam: its joint table read from the URDF, Table I's counts, the
map from the four cells onto its joints in their own senses, its config defaults, and the
commands it refuses (no get-up; the NAO-only bridges)."""

import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from crawld import config, robots
from crawld.config import ConfigError
from crawld.core import extended
from crawld.daemon.commands import CommandError
from crawld.daemon.controller import Controller
from crawld.link.protocol import Sensor
from crawld.robots.icub import joints, kinematics, prepare
from crawld.core.rotations import rot_y

ICUB = robots.get("icub")


def test_joint_table_is_the_urdfs_limits_in_yarp_part_order():
    urdf = {j.get("name"): j.find("limit") for j in ET.parse(prepare.source_urdf()).getroot()
            .iter("joint") if j.get("type") == "revolute"}
    assert ICUB.n_joints == 32 and set(ICUB.names) == set(urdf)
    assert ICUB.names[:6] == ("torso_yaw", "torso_roll", "torso_pitch", "neck_pitch",
                              "neck_roll", "neck_yaw")
    for i, n in enumerate(ICUB.names):
        assert ICUB.lower[i] == float(urdf[n].get("lower"))
        assert ICUB.upper[i] == float(urdf[n].get("upper"))
    # the legs' efforts are the URDF's; Gazebo's 50000 "unlimited" elsewhere is replaced
    assert ICUB.effort[ICUB.index["l_hip_pitch"]] == 55.5
    assert ICUB.effort[ICUB.index["r_knee"]] == 37.0
    assert ICUB.effort.max() < 100 and ICUB.velocity.max() < 10


def test_table_one_counts_head_3_arm_7_torso_3_leg_6():
    assert joints.count_by_part() == {"Head": 3, "Arm": 7, "Torso": 3, "Leg": 6}


def test_the_crawl_posture_starts_from_the_published_set_points_within_the_limits():
    q = dict(zip(ICUB.names, ICUB.crawl()))
    assert q["l_shoulder_roll"] == q["r_shoulder_roll"] == 0.35
    assert q["l_hip_roll"] == 0.4 and q["l_knee"] == -2.0 and q["torso_pitch"] == -0.15
    # tuned in simulation (docs/icub.md): −0.8, not −1.2 (the waist pitched to the prone
    # line); 1.2, not 1.4 (the toes dragged)
    assert q["l_shoulder_pitch"] == -0.8 and q["r_hip_pitch"] == 1.2
    assert q["neck_pitch"] == pytest.approx(ICUB.upper[ICUB.index["neck_pitch"]])  # 0.4 clipped
    assert np.all(ICUB.crawl() >= ICUB.lower) and np.all(ICUB.crawl() <= ICUB.upper)


def _world_point(q: np.ndarray, link: str, pitch: float) -> np.ndarray:
    f = kinematics.link_frames(dict(zip(ICUB.names, q)))
    return rot_y(pitch) @ f[link][:3, 3]


@pytest.mark.parametrize("cell, link", [(0, "l_hand"), (1, "r_hand"), (2, "l_lower_leg"),
                                        (3, "r_lower_leg")])
def test_a_cell_at_x_plus_one_puts_its_limb_forward_as_on_nao(cell, link):
    """x = +1 is the limb forward (README "Conventions"), whichever way the joint turns."""
    cfg = config.load(None, ["robot.model=icub"]).extended
    pitch = ICUB.spawn_pose(ICUB.crawl())[1]
    fwd, back = np.zeros(4), np.zeros(4)
    fwd[cell], back[cell] = 1.0, -1.0
    y = np.zeros(4)
    a = extended.joint_targets(ICUB, fwd, y, ICUB.crawl(), cfg, 10.0)
    b = extended.joint_targets(ICUB, back, y, ICUB.crawl(), cfg, 10.0)
    assert _world_point(a, link, pitch)[0] > _world_point(b, link, pitch)[0] + 0.03


def test_swing_lifts_the_hand_and_folds_the_knee_in_the_icubs_senses():
    cfg = config.load(None, ["robot.model=icub"]).extended
    swing = np.full(4, -1.0)  # y = −√μ: mid-swing, where eq 8's Gaussian peaks
    q = extended.joint_targets(ICUB, np.zeros(4), swing, ICUB.crawl(), cfg, 10.0)
    d = dict(zip(ICUB.names, q - ICUB.crawl()))
    assert d["l_elbow"] > 0.1 and d["r_elbow"] > 0.1  # the iCub's elbows flex positive
    assert d["l_knee"] < -0.1 and d["r_knee"] < -0.1  # its knees fold negative
    assert d["l_hip_roll"] > 0 and d["r_hip_roll"] > 0  # abduct: + on both sides


def test_measured_x_inverts_the_pitch_map_for_the_icub():
    cfg = config.load(None, ["robot.model=icub"]).extended
    x = np.array([0.7, -0.4, 0.2, -0.9])
    q = extended.joint_targets(ICUB, x, np.ones(4), ICUB.crawl(), cfg, 10.0)
    np.testing.assert_allclose(extended.measured_x(ICUB, q, ICUB.crawl(), cfg), x, atol=1e-9)


def test_the_icubs_config_defaults_apply_under_the_users_settings():
    own = config.load(None, ["robot.model=icub"])
    assert own.sim.contact_stiffness == 2.0e5 and own.extended.hip_roll_phase == "swing"
    mine = config.load(None, ["robot.model=icub", "extended.hip_roll_phase=x"])
    assert mine.extended.hip_roll_phase == "x"  # the user's --set wins
    assert config.load().extended.hip_roll_phase == "x"  # the NAO keeps its own
    with pytest.raises(ConfigError, match="robot.model.*allowed: icub, nao"):
        config.load(None, ["robot.model=pepper"])


def test_config_names_the_robot_models_without_importing_the_robots_package():
    code = ("import sys; from crawld import config; c = config.load(None, "
            "['robot.model=icub']); print(c.robot.model, 'crawld.robots' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["icub", "False"]


def _prone_sample() -> Sensor:
    n = ICUB.n_joints
    return Sensor(seq=1, stamp_ns=0, sim_time=0.0, ack=0, q=ICUB.prone(), dq=np.zeros(n),
                  stiffness=np.ones(n), imu_angle=np.array([0.0, math.radians(88), 0.0]),
                  gyro=np.zeros(3), acc=np.array([0.0, 0.0, 9.81]), contacts=0,
                  pose=np.zeros(7), pose_valid=False)


def test_start_lying_prone_is_refused_on_the_icub_naming_why():
    ctl = Controller(config.load(None, ["robot.model=icub"]))
    ctl.update(_prone_sample(), 0.01)
    with pytest.raises(CommandError, match="no get-up sequence"):
        ctl.command("mode", "start")
    assert ctl.mode != "posture"


@pytest.mark.parametrize("bridge", ["naoqi", "lola"])
def test_the_nao_only_bridges_refuse_the_icub(bridge):
    r = subprocess.run([sys.executable, "-m", "crawld", "bridge", bridge, "--model", "icub"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert f"bridge {bridge}: robot.model = 'icub'" in r.stderr and "NAO only" in r.stderr


@pytest.mark.parametrize("bridge", ["naoqi", "lola"])
def test_the_daemon_refuses_a_nao_only_bridge_for_the_icub_instead_of_waiting_for_it(bridge):
    # that bridge refuses the iCub itself: a daemon started for it would wait for ever
    r = subprocess.run([sys.executable, "-m", "crawld", "run", "--bridge", bridge, "--model",
                        "icub"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"run --bridge {bridge}: robot.model = 'icub'" in r.stderr and "NAO only" in r.stderr
    assert "crawld daemon ready" not in r.stdout
