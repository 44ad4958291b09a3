"""10 000 fuzzed payloads on every cmd key of a real daemon, as puts and as queries. Every query
is answered (ok or err), the daemon never dies, and after every payload its status equals a
model of what was accepted: refused payloads change nothing.

The daemon runs without a bridge, so the mode machine is exact: after `rest`, no mode command
can move it (start and stop need a sensor sample), and speed, turn and gait are accepted
whenever they parse (crawld.daemon.commands, the daemon's own parser, predicts the put outcomes)."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crawld.daemon import commands
from crawld.daemon.commands import GAITS, MODES, CommandError

from ..conftest import endpoint, wait_for
from . import CFG, Observer

FIELDS = ("speed", "turn", "gait", "mode")
ROBOT = "fuzz"

_json = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers()
                     | st.text(max_size=20), lambda inner: st.lists(inner, max_size=3)
                     | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=6)
_words = st.sampled_from(GAITS + MODES + ("", " ", "Crawl", "START", "nan", "-nan", "inf", "-0",
                                          "1e999", "0x10", "1_0", "١", "½", "2.0000000001"))
_numbers = (st.floats(allow_nan=True, allow_infinity=True).map(repr)
            | st.floats(min_value=-3, max_value=3).map(str) | st.integers(-10, 10).map(str))
_text = (_words | _numbers | st.text(max_size=40)
         | st.tuples(st.sampled_from(["", " ", "\t", "\n"]), _words | _numbers,
                     st.sampled_from(["", " ", "\n", "\x00"])).map("".join))
PAYLOADS = (_text.map(lambda t: t.encode("utf-8", "surrogatepass"))
            | (_json | _words | _numbers).map(lambda v: json.dumps({"value": v}).encode())
            | _json.map(lambda v: json.dumps(v).encode())
            | st.binary(max_size=64)
            | st.integers(250, 600).map(lambda n: b"1" + b" " * n))


@pytest.fixture
def daemon(procs):
    ep = endpoint()
    p = procs("run", "--robot", ROBOT, "--listen", ep)
    obs = Observer(ROBOT, [ep])
    wait_for(obs.status, timeout=30, every=0.1, what="the daemon's status")
    yield p, obs
    obs.close()


def _snapshot(obs) -> dict:
    s = obs.status()
    assert s is not None, "the daemon stopped answering status"
    return {f: s[f] for f in FIELDS} | {"fault": s["fault"]}


@settings(max_examples=10_000, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(st.sampled_from(FIELDS), st.booleans(), PAYLOADS)
def _fuzz(ctx, field, as_query, raw):
    obs, model, seen = ctx["obs"], ctx["model"], ctx["seen"]
    try:
        value, valid = commands.parse(field, raw, CFG.commands), True
    except CommandError:
        value, valid = None, False
    key = f"crawl/{ROBOT}/cmd/{field}"
    if as_query:
        r = obs.query(key, raw, timeout=5)
        assert r is not None, f"query {field} {raw!r} not answered"
        ok, rep = r
        seen["query_ok" if ok else "query_err"] += 1
        if not valid:
            assert not ok, (field, raw, rep)
        if ok:
            assert rep["ok"] is True and (field == "mode" or rep[field] == value), rep
            model.update({f: rep[f] for f in FIELDS})
        else:
            assert rep["ok"] is False and rep["error"].startswith(field), rep
    else:
        obs.s.put(key, raw)
        seen["put_valid" if valid else "put_refused"] += 1
        if valid and field != "mode":
            model[field] = value
    expect, last = dict(model, fault=""), {}

    def matches():
        last["status"] = _snapshot(obs)
        return last["status"] == expect
    # A put is not answered: give the daemon a moment to apply it. A refused payload that
    # changed anything leaves the status off the model for good.
    try:
        wait_for(matches, timeout=2, every=0.002)
    except AssertionError:
        raise AssertionError(f"after {'query' if as_query else 'put'} {field} {raw!r}: status "
                             f"{last['status']} != model {expect}") from None


@pytest.mark.slow
def test_ten_thousand_fuzzed_commands_all_answered_refused_ones_change_nothing(daemon):
    proc, obs = daemon
    ok, rep = obs.cmd("mode", "rest")  # the one mode move there is without a bridge
    assert ok, rep
    ticks0 = obs.status()["loop"]["ticks"]
    ctx = {"obs": obs, "model": {f: rep[f] for f in FIELDS},
           "seen": dict.fromkeys(("query_ok", "query_err", "put_valid", "put_refused"), 0)}
    _fuzz(ctx)
    seen = ctx["seen"]
    print(f"\nfuzz: {sum(seen.values())} payloads: {seen}")
    assert sum(seen.values()) >= 10_000
    assert min(seen.values()) > 100  # every outcome was exercised, not just junk
    assert proc.p.poll() is None
    st_ = obs.status()
    assert st_["loop"]["ticks"] > ticks0  # the loop kept ticking through it
    assert obs.cmd("speed", "1.25")[1]["speed"] == 1.25  # and still takes good commands
