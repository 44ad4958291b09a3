"""The protection in a simulated crawl (the in-process link, real PyBullet): a hot joint slows
the crawl, then lies the robot down before its own hot threshold; a low battery rests it."""

import json

from crawld.config import Config
from crawld.robots import NAO

from tests.conftest import run_cli


def sim(seconds: int, *sets: str) -> dict:
    args = [a for s in sets for a in ("--set", s)]
    r = run_cli("sim", "--link", "inproc", "--seconds", str(seconds), "--seed", "1", *args,
                "--json", timeout=600)
    assert r.returncode == 0, r.stderr
    assert "protection:" in r.stdout and "peak °C" in r.stdout  # each joint's peak, for people
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_hot_shoulder_slows_the_crawl_then_rests_it_before_the_robots_hot_threshold():
    """The shoulders carry the crawl's load (docs/reliability.md "Protection"). In a hot room
    (45 °C: at 40 °C the slowed crawl settles just below rest_c) one starts 2 °C below slow_c."""
    cfg = Config()
    start = [45.0] * NAO.n_joints
    start[NAO.index["LShoulderPitch"]] = cfg.protect.slow_c - 2
    # a short time constant: the same states, sooner (the steady state is the model's own)
    out = sim(80, "sim.ambient_c=45", "sim.thermal_tau_s=60",
              f"sim.joint_temp_c=[{','.join(map(str, start))}]")
    pr = out["protect"]
    states = [e[1] for e in pr["timeline"]]
    assert states == ["warn", "slow", "rest", "fault"], pr["timeline"]
    assert pr["reason"].startswith("overheated: LShoulderPitch")
    assert max(pr["peak_temperature_c"].values()) < cfg.sim.status_c[0]  # never hot by its own measure
    assert not out["fell"]


def test_a_battery_just_above_battery_rest_rests_with_battery_low_before_it_is_empty():
    out = sim(40, f"sim.battery_charge={Config().protect.battery_rest + 0.003}")
    pr = out["protect"]
    assert pr["reason"] == "battery low" and [e[1] for e in pr["timeline"]][-2:] == ["rest", "fault"]
    assert 0 < pr["battery"] < Config().protect.battery_rest
