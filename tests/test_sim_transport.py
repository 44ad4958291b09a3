"""`crawld sim --transport unixsock`: the daemon and its bridge over Unix sockets (the on-host
fast path) crawl exactly as over TCP loopback: lockstep makes the run the same, whatever carries
the bytes."""

import json

from .conftest import run_cli


def _sim(transport: str) -> dict:
    r = run_cli("sim", "--seconds", "2", "--seed", "1", "--transport", transport, "--json",
                timeout=240)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_lockstep_sim_over_unix_sockets_crawls_exactly_as_over_tcp():
    tcp, unix = _sim("tcp"), _sim("unixsock")
    assert unix["loop"]["ticks"] == tcp["loop"]["ticks"] == 200
    for k in ("sim_seconds", "distance_m", "lateral_m", "heading_change_deg", "max_roll_deg",
              "phase_lags_deg", "heading_estimate_deg"):
        assert unix[k] == tcp[k], k


def test_sim_refuses_an_unknown_transport_naming_the_allowed_ones():
    r = run_cli("sim", "--seconds", "1", "--transport", "shm")
    assert r.returncode != 0
    assert "--transport" in r.stderr and "tcp" in r.stderr and "unixsock" in r.stderr
