"""The robot as a seam: a second, small robot (tests/data/robots/mini: 13 joints, legs first,
limits of its own) goes through the controller's CPG → map → limits path the NAO goes
through, and a robot folder or config that does not fit is refused by name."""

from pathlib import Path

import numpy as np
import pytest

from crawld import robots
from crawld.config import Config, ConfigError, load
from crawld.core import safety
from crawld.daemon.controller import Controller
from crawld.link import protocol

MINI = robots.load(Path(__file__).parent / "data" / "robots" / "mini")
NAO = robots.get("nao")
DT = 0.01


def sample(robot, q, pitch=0.5) -> protocol.Sensor:
    n = robot.n_joints
    return protocol.Sensor(seq=1, stamp_ns=0, sim_time=0.0, ack=0, q=np.array(q, float),
                           dq=np.zeros(n), stiffness=np.ones(n),
                           imu_angle=np.array([0.0, pitch, 0.0]), gyro=np.zeros(3),
                           acc=np.array([0, 0, 9.81]), contacts=0b1111)


def crawl(robot, seconds: float) -> tuple[Controller, np.ndarray, np.ndarray]:
    """start, then crawl; the robot tracks each command exactly, over the wire format both
    ways (float32, its own joint count). Returns the controller, commands and cell x."""
    c = Controller(Config(), np.random.default_rng(1), robot=robot)
    s = sample(robot, robot.crawl())
    c.update(s, DT)
    c.command("mode", "start")
    qs, xs = [], []
    for i in range(int(round(seconds / DT))):
        q, stiff = c.update(s, DT)
        cmd = protocol.decode_command(protocol.encode_command(protocol.Command(
            seq=i + 1, stamp_ns=0, ack=s.seq, q=q, stiffness=stiff)), robot.n_joints)
        qs.append(cmd.q)
        xs.append(c.cpg.x.copy())
        s = protocol.decode_sensor(protocol.encode_sensor(sample(robot, cmd.q)), robot.n_joints)
    return c, np.array(qs), np.array(xs)


@pytest.fixture(scope="module")
def both():
    return crawl(MINI, 8.0), crawl(NAO, 8.0)


def test_the_mini_robot_crawls_through_the_controller_inside_its_own_limits(both):
    (c, qs, _), _ = both
    assert c.mode == "crawling" and qs.shape[1] == MINI.n_joints == 13
    tol = 1e-6  # float32 on the wire
    assert np.all(qs >= MINI.lower - tol) and np.all(qs <= MINI.upper + tol)
    step = np.abs(np.diff(qs, axis=0))
    assert np.all(step <= safety.slew_step(MINI, DT, c.cfg.safety.slew_scale) + tol)
    # CPG → map: each pitch joint is its cell's x through the extended map (Fig 4), on the
    # mini's own joints and posture; the arms' cells in antiphase as the crawl has them
    (_, _, xs), amp = both[0], c.cfg.extended
    last, x = qs[-300:], xs[-300:]
    for cell, (joint, a) in enumerate([("LShoulderPitch", amp.shoulder_amp),
                                       ("RShoulderPitch", amp.shoulder_amp),
                                       ("LHipPitch", amp.hip_amp), ("RHipPitch", amp.hip_amp)]):
        j = MINI.index[joint]
        np.testing.assert_allclose(last[:, j], MINI.crawl()[j] - a * x[:, cell], atol=1e-5)
    assert np.ptp(x[:, 0]) > 1.5 and np.corrcoef(x[:, 0], x[:, 1])[0, 1] < -0.3
    # a joint the map does not drive holds the mini's own crawl posture
    head = MINI.index["HeadPitch"]
    np.testing.assert_allclose(last[:, head], MINI.crawl()[head], atol=tol)


def test_the_same_cpg_and_map_ran_for_both_robots(both):
    # the same seed, config and perfect tracking: the cells go the same way whatever the robot
    # (the feedback reads x back through each one's own map), and every mapped joint moves
    # from its own robot's posture by the same amount
    (c, q_mini, x_mini), (_, q_nao, x_nao) = both
    np.testing.assert_allclose(x_mini, x_nao, atol=1e-5)
    scale = c.cfg.safety.slew_scale
    for role in robots.ROLES:
        for side in "LR":
            m, n = MINI.index[side + role], NAO.index[side + role]
            # where neither robot's own slew limit held the joint back (they differ: the mini's
            # elbow is slower than the NAO's)
            free = ((np.abs(np.diff(q_mini[:, m])) < 0.99 * MINI.velocity[m] * scale * DT)
                    & (np.abs(np.diff(q_nao[:, n])) < 0.99 * NAO.velocity[n] * scale * DT))
            free[:-300] = False
            assert free.sum() > 200, side + role
            np.testing.assert_allclose((q_mini[1:, m] - MINI.crawl()[m])[free],
                                       (q_nao[1:, n] - NAO.crawl()[n])[free], atol=1e-5,
                                       err_msg=side + role)


def test_a_command_sized_for_another_robot_is_refused():
    q = np.zeros(NAO.n_joints)
    raw = protocol.encode_command(protocol.Command(seq=1, stamp_ns=0, ack=0, q=q,
                                                   stiffness=np.ones_like(q)))
    with pytest.raises(protocol.ProtocolError, match="joint count 26, expected 13"):
        protocol.decode_command(raw, MINI.n_joints)


def test_a_robot_folder_whose_tables_do_not_fit_is_refused_by_name():
    good = dict(name="bad", names=("LHipPitch",), lower=np.array([-1.0]),
                upper=np.array([1.0]), velocity=np.array([1.0]), effort=np.array([1.0]),
                mirror=np.array([1.0]), main_joint={}, map_index=np.zeros(12, dtype=np.int64),
                crawl_posture=np.array([0.0]), rest=(("down", np.array([0.5]), 1.0),),
                getup=(("up", None, 1.0),))
    robots.Robot(**good)
    with pytest.raises(ValueError, match="upper has shape"):
        robots.Robot(**{**good, "upper": np.array([1.0, 2.0])})
    with pytest.raises(ValueError, match="map_index must hold 12 joint indices in 0..0"):
        robots.Robot(**{**good, "map_index": np.full(12, 3, dtype=np.int64)})
    with pytest.raises(ValueError, match="crawl posture lies outside"):
        robots.Robot(**{**good, "crawl_posture": np.array([2.0])})
    with pytest.raises(ValueError, match="rest needs keyframes"):
        robots.Robot(**{**good, "rest": ()})
    with pytest.raises(ValueError, match="getup needs keyframes"):
        robots.Robot(**{**good, "getup": (("up", np.zeros(3), 1.0),)})
    with pytest.raises(ValueError, match="no __init__.py"):
        robots.load(Path(__file__).parent / "data")


def test_config_names_the_robot_models_it_knows():
    assert Config().robot.model == "nao"
    assert load(sets=["robot.model=icub"]).robot.model == "icub"
    with pytest.raises(ConfigError, match=r"robot\.model.*allowed: icub, nao"):
        load(sets=["robot.model=pepper"])
    with pytest.raises(ValueError, match="robot model 'pepper': allowed: icub, nao"):
        robots.get("pepper")
