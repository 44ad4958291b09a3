"""`crawld bench latency` keeps its CLI contract and, with --transport unixsock, runs the real
daemon and its bare-echo baseline over Unix-socket endpoints (the on-host fast path)."""

from .conftest import bench_json


def test_bench_latency_over_a_unix_socket_times_the_daemon_and_its_echo_on_that_socket():
    lines, out = bench_json("latency", "--seconds", "2", "--transport", "unixsock", timeout=180)
    assert lines[0].startswith("sensor → command over zenoh unixsock")
    assert out["transport"] == "unixsock"
    # at 100 Hz for 2 s after a 1 s warm-up: most samples answered, by both peers
    assert out["n"] >= 100 and out["baseline"]["n"] >= 100, out
    assert 0 < out["baseline"]["p50_us"] <= out["baseline"]["p99_us"]
    assert out["ratio_p99"] == round(out["p99_us"] / out["baseline"]["p99_us"], 2)
