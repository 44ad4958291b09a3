"""`crawld tune`'s options are checked against the config schema before anything runs: a bad
key or range is refused naming the key and the range the schema allows, and nothing is made."""

from __future__ import annotations

import pytest

from crawld.tools.tune import objectives, space
from tests.conftest import run_cli


@pytest.mark.parametrize("param, says", [
    ("cpg.omega_stance=0:7", "allowed: 0 < cpg.omega_stance <= 200"),
    ("cpg.omega_stance=4:300", "allowed: 0 < cpg.omega_stance <= 200"),
    ("cpg.omega_stance=7:4", "allowed: 0 < cpg.omega_stance <= 200"),
    ("cpg.omega_stance=4:nan", "allowed: 0 < cpg.omega_stance <= 200"),
    ("sim.friction=-1:2", "allowed: 0 <= sim.friction <= 10"),
    ("cpg.omega_stanse=4:7", "cpg.omega_stanse: no such config key (cpg has: a, b, c, mu, "
                             "omega_stance"),
    ("cpg=4:7", "cpg: a section, not a key"),
    ("robot.name=1:2", "robot.name: not a number"),
    ("sim.seed=0.5:3", "sim.seed is an integer"),
    ("cpg.omega_stance", "expected KEY=LO:HI"),
])
def test_bad_param_is_refused_naming_the_key_and_its_schema_range(param, says):
    with pytest.raises(ValueError) as e:
        space.parse_param(param)
    assert says in str(e.value)


def test_a_range_inside_the_schema_is_taken_with_its_type():
    assert space.parse_param("cpg.omega_swing=10:16") == space.Param("cpg.omega_swing", 10, 16, False)
    assert space.parse_param("sim.solver_iterations=10:40").integer
    # an optional number (unset: another key decides) is searched as its number
    assert space.parse_param("sim.bullet_hand_friction=0.1:0.5") == space.Param(
        "sim.bullet_hand_friction", 0.1, 0.5, False)
    with pytest.raises(ValueError, match="allowed: 0 <= sim.bullet_hand_friction <= 10"):
        space.parse_param("sim.bullet_hand_friction=0.1:11")


def test_trial_0_starts_an_unset_optional_key_from_the_key_it_stands_for():
    from crawld.config import Config
    params = [space.parse_param("sim.bullet_friction=0.5:1.5"),
              space.parse_param("sim.bullet_hand_friction=0.1:0.5")]
    cfg = Config.model_validate({"sim": {"friction": 0.8}})
    assert space.current(cfg, params) == {"sim.bullet_friction": 0.8,
                                          "sim.bullet_hand_friction": 0.8}
    cfg = Config.model_validate({"sim": {"friction": 0.8, "bullet_friction": 0.6}})
    assert space.current(cfg, params) == {"sim.bullet_friction": 0.6,
                                          "sim.bullet_hand_friction": 0.6}


def test_a_config_value_outside_its_searched_range_is_named_for_the_baseline_trial():
    from crawld.config import Config
    params = [space.parse_param("cpg.omega_stance=2:5"), space.parse_param("cpg.omega_swing=10:16")]
    cfg = Config.model_validate({"cpg": {"omega_stance": 5.372, "omega_swing": 12.0}})
    assert space.outside(params, space.current(cfg, params)) == [
        "cpg.omega_stance = 5.372 is outside --param cpg.omega_stance=2:5"]
    assert space.outside(params, {"cpg.omega_stance": 5.0, "cpg.omega_swing": 10.0}) == []


def test_tune_refuses_bad_options_before_making_anything(tmp_path):
    out = tmp_path / "t"
    for args, says in (
        (("--param", "cpg.omega_stance=4:300"), "allowed: 0 < cpg.omega_stance <= 200"),
        (("--param", "cpg.omega_stance=4:7", "--param", "cpg.omega_stance=5:6"), "given twice"),
        (("--param", "cpg.omega_stance=4:7", "--floor", "sim.friction=20"), "sim.friction"),
        (("--param", "cpg.omega_stance=4:7", "--seeds", "1,x"), "--seeds"),
        (("--param", "cpg.omega_stance=4:7", "--seconds", "4"), "--seconds 4.0: allowed: 5 to 3600"),
        (("--param", "cpg.omega_stance=4:7", "--objective", "tracking", "--set",
          "turn.control=open"), "needs turn.control"),
    ):
        r = run_cli("tune", *args, "--out", str(out))
        assert r.returncode == 1, r.stdout + r.stderr
        assert says in r.stderr, r.stderr
    assert not (out / "study.db").exists()


def test_every_run_of_a_trial_is_one_case_and_tracking_adds_the_turn_grid():
    floors = [("sim.friction=0.4",), ("sim.friction=1.8",)]
    assert [c.label for c in objectives.cases("speed", [1, 2], floors)] == [
        "seed=1 sim.friction=0.4", "seed=2 sim.friction=0.4",
        "seed=1 sim.friction=1.8", "seed=2 sim.friction=1.8"]
    assert len(objectives.cases("tracking", [1], [()])) == len(objectives.TURNS)


def test_straight_pays_for_heading_change_per_minute_and_higher_is_better_everywhere():
    run = {"sim_seconds": 60.0, "steady_speed_mps": 0.12, "heading_change_deg": -5.0,
           "yaw_rate_dps": 0.5, "yaw_rate_cmd_dps": 1.0, "pitch_variation": 0.1,
           "roll_variation": 0.3}
    assert objectives.score("speed", run) == 0.12
    assert objectives.score("straight", run) == pytest.approx(0.12 - 5 * objectives.STRAIGHT_COST)
    assert objectives.score("stability", run) == pytest.approx(-0.2)
    assert objectives.score("tracking", run) == pytest.approx(-0.5)
    assert objectives.score("stability", {**run, "pitch_variation": None}) is None


def test_a_trial_of_an_icub_tune_runs_the_icub_with_its_own_defaults():
    # the trial's config is what `crawld sim --config best.toml` would load: the robot model's
    # defaults.toml under the tune's overlay (without, an iCub trial ran NAO's gait settings)
    from crawld import config as cfgmod
    base = space.base_data(None, ["robot.model=icub"])
    cfg = space.build(base, {"sim.kd": 0.7})
    want = cfgmod.load(None, ["robot.model=icub", "sim.kd=0.7"])
    assert cfg == want
    assert cfg.grip.auto is False and cfg.extended.hip_roll_phase == "swing"
