"""`crawld bench sim --engine both`: the two engines side by side in one process, each measured
against its own bare physics on the same commands, and `crawld sim --link inproc` against its own."""

from .conftest import bench_json


def test_bench_sim_measures_both_engines_against_their_own_bare_physics():
    lines, res = bench_json("sim", "--engine", "both", "--seconds", "2", timeout=300)
    assert any("MuJoCo / PyBullet" in line for line in lines)
    for engine in ("pybullet", "mujoco"):
        r = res[engine]
        assert r["engine"] == engine and r["sim_seconds"] == 2.0
        # the baseline replays the same commands: only the same physics if it ended identical
        assert r["replay_identical"] is True
        # our per-period work comes on top of the physics (the bound is loose: 2 s runs on a
        # busy box)
        assert 0 < r["realtime_factor"] <= r["baseline_realtime_factor"] * 1.5
        assert abs(sum(r["shares"].values()) - 1.0) < 0.01
        assert r["torso_x_m"] > 0.05  # the open-loop crawl went forward in both
        # beside it, crawld sim --link inproc against its own bare physics, replayed alike
        i = r["inproc"]
        assert i["replay_identical"] is True
        assert i["ratio_to_baseline"] > 0
        assert abs(i["ratio_to_baseline"] - i["realtime_factor"] / i["baseline_realtime_factor"]) < 0.01
    assert res["ratio_mujoco_pybullet"] == round(
        res["mujoco"]["realtime_factor"] / res["pybullet"]["realtime_factor"], 2)


def test_bench_sim_echo_floor_adds_one_bare_round_trip_per_lockstep_period():
    lines, r = bench_json("sim", "--seconds", "1", "--echo", "unixsock", timeout=240)
    assert any(line.strip().startswith("echo floor") for line in lines)
    f = r["echo_floor"]
    assert f["transport"] == "unixsock"
    assert f["rtt_us"]["n"] == 100  # one round trip per 10 ms period of the 1 s run
    assert 0 < f["rtt_us"]["p50_us"] <= f["rtt_us"]["p99_us"]
    # the round trips come on top of the lockstep period: slower than the world alone
    assert f["realtime_factor"] < f["lockstep_realtime_factor"]
    assert 0 < f["transport_share"] < 1
    assert abs(f["ratio_to_baseline"] - f["realtime_factor"] / r["baseline_realtime_factor"]) < 0.02


def test_bench_sim_of_the_icub_measures_it_beside_the_nao_in_the_same_run():
    # issue 28: the MuJoCo iCub's factor against the MuJoCo NAO's, measured in the same session
    # (the threshold is a benchmark figure, docs/icub.md, not a test on a loaded box)
    lines, res = bench_json("sim", "--engine", "both", "--model", "icub", "--seconds", "1",
                            timeout=300)
    assert any(line.startswith("MuJoCo iCub lockstep") for line in lines)
    for engine in ("pybullet", "mujoco"):
        r, nao = res[engine], res[f"nao_{engine}"]
        assert r["model"] == "icub" and nao["model"] == "nao"
        assert r["engine"] == nao["engine"] == engine
        assert r["sim_seconds"] == nao["sim_seconds"] == 1.0
        assert r["replay_identical"] is True and nao["replay_identical"] is True
        assert r["realtime_factor"] > 0 and r["baseline_realtime_factor"] > 0
        assert "32 " in r["limited_by"] or r["limited_by"] == "per-period Python work"
        assert r["inproc"]["replay_identical"] is True
        assert res[f"icub_vs_nao_{engine}"] == round(
            r["realtime_factor"] / nao["realtime_factor"], 3)
    assert res["ratio_mujoco_pybullet"] == round(
        res["mujoco"]["realtime_factor"] / res["pybullet"]["realtime_factor"], 2)
