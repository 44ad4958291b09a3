"""sim.bullet_friction and sim.bullet_hand_friction: PyBullet's own friction coefficients (its
hard Coulomb friction stick-slips where MuJoCo's regularised friction creeps), read back from
each engine's model. Unset, the Bullet world takes sim.friction as before; MuJoCo ignores both."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from pydantic import ValidationError

from bridges.sim.bridge import make_world
from crawld import config


def _bullet_frictions(cfg) -> tuple[dict[str, float], float, str]:
    """Lateral friction of every robot link by name and of the plane, from a Bullet world of
    cfg (built and closed here), and the base link's name."""
    w = make_world("pybullet", cfg, 1)
    try:
        c = w.client
        links = [-1, *range(p.getNumJoints(w.body, physicsClientId=c))]
        return ({w.link_names[j + 1]: p.getDynamicsInfo(w.body, j, physicsClientId=c)[1]
                 for j in links}, p.getDynamicsInfo(w.plane, -1, physicsClientId=c)[1],
                w.link_names[0])
    finally:
        w.close()


def test_bullet_friction_sets_every_pybullet_link_and_the_plane():
    links, plane, _ = _bullet_frictions(config.load(None, ["sim.friction=0.9",
                                                           "sim.bullet_friction=0.3"]))
    np.testing.assert_allclose(list(links.values()), 0.3)
    assert plane == pytest.approx(0.3)


def test_unset_bullet_friction_leaves_pybullet_on_sim_friction():
    cfg = config.load(None, ["sim.friction=0.7"])
    assert cfg.sim.bullet_friction is None  # the NAO's default: its PyBullet runs unchanged
    links, plane, _ = _bullet_frictions(cfg)
    np.testing.assert_allclose(list(links.values()), 0.7)
    assert plane == pytest.approx(0.7)


@pytest.mark.parametrize("model, hands", [("nao", {"LForeArm", "RForeArm"}),
                                          ("icub", {"l_hand", "r_hand", "l_forearm", "r_forearm"})])
def test_bullet_hand_friction_sets_the_hand_links_and_leaves_the_rest(model, hands):
    cfg = config.load(None, [f"robot.model={model}", "sim.bullet_friction=0.8",
                             "sim.bullet_hand_friction=0.2"])
    links, plane, base = _bullet_frictions(cfg)
    assert hands <= {n for n, mu in links.items() if mu == pytest.approx(0.2)}
    assert links[base] == pytest.approx(0.8) and plane == pytest.approx(0.8)
    assert all(mu == pytest.approx(0.8) for n, mu in links.items()
               if "hand" not in n.lower() and "arm" not in n.lower() and "wrist" not in n
               and "elbow" not in n.lower())


def test_mujoco_ignores_bullet_friction():
    w = make_world("mujoco", config.load(None, ["sim.friction=0.9", "sim.bullet_friction=0.3",
                                                 "sim.bullet_hand_friction=0.1"]), 1)
    try:
        sliding = w.model.geom_friction[:, 0].copy()
    finally:
        w.close()
    np.testing.assert_allclose(sliding, 0.9)  # every robot geom and the floor


def test_the_icubs_defaults_let_its_hands_slide_in_bullet_and_leave_mujoco_on_sim_friction():
    cfg = config.load(None, ["robot.model=icub"])
    assert cfg.sim.friction == 1.0  # MuJoCo's iCub was tuned at 1.0
    assert cfg.sim.bullet_friction is None  # the knees grip at sim.friction
    assert cfg.sim.bullet_hand_friction is not None
    assert cfg.sim.bullet_hand_friction < cfg.sim.friction


@pytest.mark.parametrize("key", ["bullet_friction", "bullet_hand_friction"])
@pytest.mark.parametrize("bad", ["-0.1", "11"])
def test_out_of_range_bullet_friction_is_refused_naming_the_field(key, bad):
    with pytest.raises((ValidationError, ValueError), match=key):
        config.load(None, [f"sim.{key}={bad}"])
