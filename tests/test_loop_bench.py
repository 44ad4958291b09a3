"""`crawld bench loop` keeps its CLI contract: human lines, then the JSON object last."""

from .conftest import bench_json, run_cli


def test_bench_loop_json_last_line_has_the_contract_fields():
    lines, out = bench_json("loop", "--seconds", "0.3")
    assert lines[0].startswith("realtime: ")
    assert {"rate_hz", "seconds", "jitter_us", "overruns", "baseline_jitter_us"} <= set(out)
    assert set(out["jitter_us"]) == set(out["baseline_jitter_us"]) == {"p50", "p99", "max"}
    assert (out["rate_hz"], out["seconds"]) == (100.0, 0.3)
    # 0.3 s = 30 grid slots, each a tick or a counted overrun (the last wait may skip past).
    assert out["ticks"] <= 30 <= out["ticks"] + out["overruns"]


def test_bench_loop_refuses_a_bad_duration_naming_the_flag():
    r = run_cli("bench", "loop", "--seconds", "-1")
    assert r.returncode == 1 and "--seconds" in r.stderr
