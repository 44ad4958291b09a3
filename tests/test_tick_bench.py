"""`crawld bench tick` keeps its CLI contract, and its baseline is the same tick: the kernels and
the readable functions drive the controller to the same commands."""

from crawld.tools.benches import tick as bench
from crawld.config import Config

from .conftest import bench_json, run_cli


def test_bench_tick_json_last_line_has_the_tick_and_its_baseline():
    lines, out = bench_json("tick", "--seconds", "1")
    assert lines[0].startswith("crawling tick")
    for k in ("tick_us", "baseline_tick_us", "cold_tick_us", "baseline_cold_tick_us",
              "cpg_advance_us"):
        assert set(out[k]) == {"p50", "p99", "max"}, k
    assert (out["ticks"], out["baseline_ticks"], out["cold_ticks"]) == (100, 100, 100)
    assert out["target_us"] == {"p50": 20.0, "p99": 60.0}


def test_bench_tick_refuses_a_bad_duration_naming_the_flag():
    r = run_cli("bench", "tick", "--seconds", "0")
    assert r.returncode == 1 and "--seconds" in r.stderr


def test_kernel_tick_and_readable_tick_command_the_same_joints_for_ten_seconds():
    """The CPG bit for bit (it sees the same measured x), the joints within an ulp of eq 8's exp."""
    d = bench.agreement(Config(), ticks=1000)
    assert d["cpg_xy"] == 0.0
    assert d["q_rad"] <= 1e-14
    assert d["heading_mean_rad"] <= 1e-12
