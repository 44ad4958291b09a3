"""`crawld view`: the robots' state drawn from zenoh into one Rerun recording, per robot; two
daemons and the viewer as real processes on loopback, the recording read back with Rerun's own
reader."""

import json
import warnings

from crawld.link.zsession import open_session

from .conftest import endpoint, run_cli, wait_for


def entities(path) -> dict[str, int]:
    """Entity path → temporal rows in a saved recording."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a recording without its footer fails here
        for chunk in RrdReader(str(path)).stream():
            if not chunk.is_static:
                rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def test_view_draws_every_robot_under_its_own_path_and_skips_bad_payloads(procs, tmp_path):
    ep1, ep2 = endpoint(), endpoint()
    procs("run", "--bridge", "sim", "--robot", "nao1", "--listen", ep1)
    procs("run", "--bridge", "sim", "--robot", "nao2", "--listen", ep2)
    for ep, name in ((ep1, "nao1"), (ep2, "nao2")):
        wait_for(lambda: run_cli("ctl", "--robot", name, "--connect", ep, "status").returncode
                 == 0, timeout=30, every=0.2, what=f"{name}'s daemon")
    assert run_cli("ctl", "--robot", "nao2", "--connect", ep2, "speed", "1.5").returncode == 0
    # a hostile publisher on one robot's state key: counted and skipped, the view goes on
    ep3 = endpoint()
    s = open_session([ep3])
    pub = s.declare_publisher("crawl/nao1/state")
    rrd = tmp_path / "view.rrd"
    viewer = procs("view", "--robot", "*", "--connect", ep1, "--connect", ep2, "--connect", ep3,
                   "--rerun", f"save={rrd}", "--seconds", "4")
    try:
        wait_for(lambda: pub.matching_status.matching, timeout=30, what="the view subscribed")
        for payload in (b"not json", b"[1, 2]", b'{"mode": 3}'):
            pub.put(payload)
        assert viewer.p.wait(timeout=60) == 0, viewer.output()
    finally:
        pub.undeclare()
        s.close()
    summary = json.loads(viewer.output().strip().splitlines()[-1])
    assert summary["robots"]["nao1"] > 0 and summary["robots"]["nao2"] > 0, summary
    assert summary["bad_payloads"] == 3, summary
    rows = entities(rrd)
    for name in ("nao1", "nao2"):
        for e in ("command/speed", "heading_deg", "loop/jitter_p99_us", "events"):
            assert rows.get(f"/robots/{name}/{e}", 0) > 0, (name, e, sorted(rows))


def test_view_refuses_a_bad_robot_name_or_off_naming_what_is_allowed():
    r = run_cli("view", "--robot", "nao/1", "--rerun", "save=/tmp/x.rrd", "--seconds", "1")
    assert r.returncode == 1 and "--robot" in r.stderr, r.stderr
    r = run_cli("view", "--rerun", "off", "--seconds", "1")
    assert r.returncode == 1 and "allowed" in r.stderr, r.stderr
