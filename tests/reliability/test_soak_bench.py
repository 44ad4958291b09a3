"""`crawld bench soak` end to end, shortened: the realtime stack with Rerun saving, figures over
time, both processes stopped cleanly, the JSON summary on the last line."""

import json

import pytest

from ..conftest import run_cli


@pytest.mark.slow
def test_short_soak_reports_rss_overruns_and_jitter_over_time_and_stops_both_cleanly():
    r = run_cli("bench", "soak", "--minutes", "0.25", "--json", timeout=180)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["exit"] == {"daemon": 0, "bridge": 0}  # SIGTERM: rest, then exit 0
    assert len(out["samples"]) >= 10 and out["samples"][-1]["t_s"] >= 15
    for who in ("daemon_rss_mb", "bridge_rss_mb"):
        g = out[who]
        assert 20 < g["start"] <= g["peak"] and g["end"] <= g["peak"]
        assert g["growth_mb"] == pytest.approx(g["end"] - g["start"], abs=0.1)
    row = out["samples"][-1]
    assert row["mode"] == "crawling" and row["commands"] > 0
    assert row["ticks"] > 1000 and row["overruns"] is not None and row["jitter_us"]["p99"] is not None
    assert out["commands"] > 0.5 * out["rate_hz"] * 15
    assert out["telemetry"]["rerun"].startswith("save=") and out["telemetry"]["rrd_mb"] > 0
    assert out["load1"]["max"] >= out["load1"]["min"] and out["cpus"] >= 1
    # each window read the host's steal and the daemon's faults and loop-thread switches from /proc
    assert row["steal_ms"] >= 0 and row["minflt"] >= 0 and row["majflt"] >= 0
    assert row["loop_nvcsw"] is None or row["loop_nvcsw"] >= 0
    d = out["disturbances"]
    assert sum(w["overruns"] for w in d["windows"]) == out["overruns"]


def test_overruns_are_blamed_on_steal_only_when_the_vcpu_was_away_longer_than_they_were_late():
    from crawld.tools.benches.disturb import attribute
    w = [{"t_s": 10, "overruns_new": 0, "steal_ms": 4.0}, {"t_s": 20, "overruns_new": 0, "steal_ms": 6.0},
         {"t_s": 30, "overruns_new": 3, "steal_ms": 41.0, "majflt": 0},  # 35 ms ≥ 3 periods
         {"t_s": 40, "overruns_new": 3, "steal_ms": 30.0, "majflt": 0},  # 24 ms < 3 periods
         {"t_s": 50, "overruns_new": 1, "steal_ms": 6.0, "majflt": 2}]
    d = attribute(w, 10.0)
    assert d["quiet_steal_ms_median"] == 6.0
    causes = [r["cause"] for r in d["windows"]]
    assert causes[0].startswith("hypervisor steal 35 ms")
    assert causes[1:] == ["unexplained", "2 major page faults"]
    assert d["unexplained_overruns"] == 3
