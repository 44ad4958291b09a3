"""The iCub crawls in MuJoCo under the same core CPG, feedback, steering and safety as the NAO,
with its own config defaults (crawld/robots/icub/defaults.toml): a short crawl and lying down
under control, and a short crawl in PyBullet on its own sim.bullet_hand_friction and sim.kd, in one
process (crawld.tools.evaluate's lockstep loop: the same figures as `crawld sim --model icub`,
without the two processes). The 60 s figures are in docs/icub.md."""

from __future__ import annotations

import numpy as np
import pytest

from crawld import config
from crawld.core import phase, safety
from crawld.core.gaits import expected_lags
from crawld.daemon.controller import Controller
from crawld.link import protocol


@pytest.mark.slow
def test_the_icub_crawls_forward_in_mujoco_in_the_crawls_phase_pattern():
    from crawld.tools import evaluate  # `crawld sim`'s loop in one process (same figures)

    run = evaluate.run(config.load(None, ["robot.model=icub"]), 20.0, seed=1, engine="mujoco")
    res = run.summary
    assert res["fell"] is False, res
    assert res["distance_m"] >= 1.0, res  # ~0.17 m/s once crawling (docs/icub.md)
    assert abs(res["heading_change_deg"]) <= 5.0, res
    assert phase.lag_error(res["phase_lags_deg"], expected_lags("crawl")) <= 10.0, res
    assert run.limit_cycle()["pitch_variation"] <= 0.09  # 0.058 over these 10 cycles


@pytest.mark.slow
def test_the_icub_holds_its_heading_by_the_stride_with_a_calm_steering_effort():
    # its hip rolls turn it the wrong way (docs/icub.md): steered by them (the NAO's channel) the
    # loop hunted, effort up to 1.39 and the heading error 1.78° RMS in this run; by the stride
    # (its defaults.toml) 0.39 and 0.52°
    import math

    from crawld.tools import evaluate

    cfg = config.load(None, ["robot.model=icub"])
    assert cfg.turn.method == "stride"
    seen = []

    def effort(d, s, q, stiffness):
        if s.sim_time > 10.0:
            seen.append((d.ctl.steering.u, d.ctl.steering.error))

    res = evaluate.run(cfg, 30.0, seed=1, engine="mujoco", on_tick=[effort]).summary
    assert res["fell"] is False and abs(res["heading_change_deg"]) <= 3.0, res
    u, e = np.array(seen).T
    assert np.max(np.abs(u)) < 0.8 and math.sqrt(np.mean(e**2)) < 1.0, (np.abs(u).max(), e.std())


@pytest.mark.slow
def test_the_icub_crawls_straight_in_pybullet_with_its_hands_sliding():
    from crawld.tools import evaluate

    cfg = config.load(None, ["robot.model=icub"])
    assert cfg.sim.bullet_hand_friction is not None  # defaults.toml: Bullet's pads stick-slip
    run = evaluate.run(cfg, 20.0, seed=1, engine="pybullet")
    res = run.summary
    assert res["fell"] is False, res
    assert res["distance_m"] >= 1.0, res  # ~0.21 m/s once crawling (docs/icub.md, "PyBullet")
    assert abs(res["heading_change_deg"]) <= 5.0, res  # at friction 1.0 seed 2 drifted 7 deg in 60 s
    assert phase.lag_error(res["phase_lags_deg"], expected_lags("crawl")) <= 10.0, res
    # issue 28's bound (over 60 s there): 0.130 over these 10 cycles, steered by the stride and
    # with kd 0.5 damping the joints' ring-down after a touch-down (kd 0.2 before: 0.196)
    assert run.limit_cycle()["pitch_variation"] <= 0.15


@pytest.mark.slow
def test_rest_lowers_the_crawling_icub_onto_its_belly_without_a_fall():
    from bridges.sim.bridge import make_world

    cfg = config.load(None, ["robot.model=icub"])
    world = make_world("mujoco", cfg, 1)
    ctl = Controller(cfg, np.random.default_rng(1))
    n, period = ctl.robot.n_joints, 1.0 / cfg.loop.rate_hz
    modes = set()
    for i in range(int((8.0 + cfg.daemon.rest_s + 3.0) / period)):
        s = world.sensors()
        s.seq = i + 1
        s = protocol.decode_sensor(protocol.encode_sensor(s), n)
        q, stiff = ctl.update(s, period)
        if i == 0:
            ctl.command("mode", "start")
        if i == int(8.0 / period):
            assert ctl.mode == "crawling", ctl.fault
            ctl.command("mode", "rest")
        world.apply(q, stiff)
        world.step(period)
        modes.add(ctl.mode)
    assert "fault" not in modes, ctl.fault
    assert ctl.rested, ctl.mode
    assert safety.prone(world.sensors().imu_angle, cfg.safety)  # lying on the belly
    assert not safety.fallen(world.sensors().imu_angle, cfg.safety, lying=True)
    world.close()
