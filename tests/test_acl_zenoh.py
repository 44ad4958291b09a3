"""Zenoh authentication and access control of a crawld install: the shipped configs as
deploy/install.sh renders them, a real crawld-router process, real client sessions.

Negative checks ("this put has no effect") use an ordering barrier instead of a sleep: a later
allowed message from the same session travels the same router link at the same priority, so
once it has arrived the refused one would have arrived before it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest
import zenoh

from crawld.link.zsession import reply_json

from .conftest import ROOT, wait_for

INSTALL = os.path.join(ROOT, "deploy", "install.sh")
ROBOT = "nao"
CMD = f"crawl/{ROBOT}/cmd/speed"


def _install(prefix: Path) -> SimpleNamespace:
    subprocess.run(["bash", INSTALL, "--prefix", str(prefix), "--no-venv", "--no-user"],
                   check=True, capture_output=True, text=True)
    zdir = prefix / "etc/crawld/zenoh"
    secrets = dict(line.split("=", 1) for line in (zdir / "secrets.env").read_text().splitlines()
                   if "=" in line and not line.startswith("#"))
    return SimpleNamespace(prefix=prefix, zdir=zdir, secrets=secrets)


def _router(routers, inst: SimpleNamespace):
    """The installed crawld-router on the installed router.json5, the install's json5 files
    pointed at its port."""
    return routers(inst.zdir, script=inst.prefix / "opt/crawld/bin/crawld-router")


@pytest.fixture(scope="module")
def inst(tmp_path_factory):
    return _install(tmp_path_factory.mktemp("acl"))


@pytest.fixture(scope="module")
def router(inst, routers):
    return _router(routers, inst)


def _open(inst, name: str, edit=None) -> zenoh.Session:
    text = (inst.zdir / name).read_text()
    if edit:
        text = edit(text)
    return zenoh.open(zenoh.Config.from_json5(text))


class FakeDaemon:
    """What the daemon declares, from a session opened with the shipped daemon.json5."""

    def __init__(self, session: zenoh.Session):
        self.s = session
        self.puts: list[str] = []
        self.queries: list[str] = []
        self.sensors: list[str] = []

        def on_query(q: zenoh.Query):
            raw = q.payload.to_string() if q.payload is not None else ""
            self.queries.append(raw)
            if raw == "nan":
                reply_json(q, {"ok": False, "error": "speed = nan: must be in [0, 2]"}, ok=False)
            else:
                reply_json(q, {"ok": True, "speed": float(raw)})

        self.ents = [
            session.declare_subscriber(CMD, lambda s: self.puts.append(s.payload.to_string())),
            session.declare_queryable(CMD, on_query),
            session.declare_queryable(f"crawl/{ROBOT}/status",
                                      lambda q: reply_json(q, {"robot": ROBOT, "mode": "idle"})),
            session.declare_subscriber(f"crawl/{ROBOT}/bridge/sensors",
                                       lambda s: self.sensors.append(s.payload.to_string())),
            session.liveliness().declare_token(f"crawl/{ROBOT}/alive/daemon"),
        ]


@pytest.fixture(scope="module")
def daemon(inst, router):
    s = _open(inst, "daemon.json5")
    d = FakeDaemon(s)
    yield d
    s.close()


@pytest.fixture(scope="module")
def operator(inst, router, daemon):
    s = _open(inst, "operator.json5")
    # Declarations propagate asynchronously: commanding works once a query finds the daemon.
    wait_for(lambda: _replies(s, CMD, "1.0"), timeout=10, every=0.05, what="operator → daemon")
    yield s
    s.close()


class FakeBridge:
    """What the sim bridge declares, from a session opened with the shipped bridge.json5."""

    def __init__(self, session: zenoh.Session):
        self.s = session
        self.pushes: list[str] = []

        def on_push(q: zenoh.Query):
            self.pushes.append(q.payload.to_string() if q.payload is not None else "")
            reply_json(q, {"ok": True})

        self.ents = [
            session.declare_queryable(f"crawl/{ROBOT}/bridge/status",
                                      lambda q: reply_json(q, {"backend": "sim"})),
            session.declare_queryable(f"crawl/{ROBOT}/bridge/sim/push", on_push),
            session.liveliness().declare_token(f"crawl/{ROBOT}/alive/bridge"),
        ]


@pytest.fixture(scope="module")
def bridge(inst, router, daemon):
    s = _open(inst, "bridge.json5")
    yield FakeBridge(s)
    s.close()


def _replies(session, key, payload=None, timeout=2.0) -> list:
    return list(session.get(key, payload=payload, timeout=timeout))


def test_operator_put_on_cmd_reaches_the_daemon(operator, daemon):
    operator.put(CMD, "1.5")
    wait_for(lambda: "1.5" in daemon.puts, timeout=5, what="the operator's put at the daemon")


def test_operator_query_on_cmd_gets_the_daemons_ok_and_err_replies(operator, daemon):
    ok = _replies(operator, CMD, "1.25")
    assert len(ok) == 1 and ok[0].ok is not None
    assert json.loads(ok[0].ok.payload.to_string()) == {"ok": True, "speed": 1.25}
    err = _replies(operator, CMD, "nan")
    assert len(err) == 1 and err[0].err is not None, "a refusal must reach the operator"
    assert "speed" in json.loads(err[0].err.payload.to_string())["error"]


def test_operator_reads_status_state_bridge_status_and_liveliness(operator, daemon, bridge):
    st = _replies(operator, f"crawl/{ROBOT}/status")
    assert [json.loads(r.ok.payload.to_string())["robot"] for r in st] == [ROBOT]
    got = []
    sub = operator.declare_subscriber(f"crawl/{ROBOT}/state", lambda s: got.append(s.payload.to_string()))
    try:
        def published():
            daemon.s.put(f"crawl/{ROBOT}/state", '{"mode": "idle"}')
            return got
        wait_for(published, timeout=10, every=0.05, what="state at the operator")
    finally:
        sub.undeclare()
    bst = _replies(operator, f"crawl/{ROBOT}/bridge/status")
    assert [json.loads(r.ok.payload.to_string()) for r in bst] == [{"backend": "sim"}]

    def alive(session):  # distinct tokens (the daemon may also hear its own via the router)
        return sorted({str(r.ok.key_expr) for r in
                       session.liveliness().get(f"crawl/{ROBOT}/alive/**", timeout=2)})
    both = [f"crawl/{ROBOT}/alive/bridge", f"crawl/{ROBOT}/alive/daemon"]
    assert wait_for(lambda: alive(operator) == both, timeout=5, what="both tokens at the operator")
    assert alive(daemon.s) == both


def test_state_from_a_declared_publisher_reaches_the_operator(operator, daemon):
    """The real daemon declares a publisher for its state when it starts; a zenoh 1.x client's
    declared publisher writes only once the router has told it of a subscriber, so the router
    must be allowed to tell it of one declared later."""
    pub = daemon.s.declare_publisher(f"crawl/{ROBOT}/state")
    got = []
    sub = operator.declare_subscriber("crawl/*/state", lambda s: got.append(s.payload.to_string()))
    try:
        wait_for(lambda: (pub.put('{"mode": "crawling"}'), got)[1], timeout=10, every=0.05,
                 what="the declared publisher's state at the operator")
    finally:
        sub.undeclare()
        pub.undeclare()


def test_operator_cannot_push_the_sim_or_query_unlisted_keys(operator, bridge):
    assert _replies(operator, f"crawl/{ROBOT}/bridge/sim/push", '{"force": [9, 0, 0]}', timeout=1.0) == []
    assert bridge.pushes == []


def test_authenticated_bridge_cannot_command_but_its_bridge_traffic_flows(bridge, daemon):
    puts, queries = len(daemon.puts), len(daemon.queries)
    bridge.s.put(CMD, "1.9")
    assert _replies(bridge.s, CMD, "1.9", timeout=1.0) == []
    # Barrier: the bridge's own sensor sample, behind the refused put on the same link.
    wait_for(lambda: (bridge.s.put(f"crawl/{ROBOT}/bridge/sensors", "s1"), "s1" in daemon.sensors)[1],
             timeout=10, every=0.05, what="bridge sample at the daemon")
    assert "1.9" not in daemon.puts[puts:]
    assert daemon.queries[queries:] == []


def test_operator_cannot_bypass_the_daemon_onto_the_bridge_keys(operator, daemon, bridge):
    got = []
    sub = bridge.s.declare_subscriber(f"crawl/{ROBOT}/bridge/command", lambda s: got.append(s.payload.to_string()))
    try:
        def daemon_command_arrives():
            daemon.s.put(f"crawl/{ROBOT}/bridge/command", "from-daemon")
            return "from-daemon" in got
        wait_for(daemon_command_arrives, timeout=10, every=0.05, what="daemon → bridge")
        operator.put(f"crawl/{ROBOT}/bridge/command", "from-operator")
        # The reply proves the router handled the operator's earlier put; the daemon's next
        # command is queued to the bridge behind it, had it been forwarded.
        assert len(_replies(operator, CMD, "1.0")) == 1
        daemon.s.put(f"crawl/{ROBOT}/bridge/command", "barrier")
        wait_for(lambda: "barrier" in got, timeout=5, what="barrier at the bridge")
        assert "from-operator" not in got
    finally:
        sub.undeclare()


def test_session_without_credentials_is_refused_at_the_handshake(inst, router, operator, daemon):
    plain = json.dumps({"mode": "client", "connect": {"endpoints": [router.endpoint]},
                        "scouting": {"multicast": {"enabled": False}}})
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_json5(plain))
    # A peer opens anyway (it needs no router) but never gets a link, so it commands nothing.
    peer = zenoh.open(zenoh.Config.from_json5(plain.replace('"client"', '"peer"')))
    try:
        puts = len(daemon.puts)
        peer.put(CMD, "1.7")
        assert _replies(peer, CMD, "1.7", timeout=1.0) == []
        assert list(peer.info.routers_zid()) == [] and list(peer.info.peers_zid()) == []
        operator.put(CMD, "1.1")
        wait_for(lambda: "1.1" in daemon.puts[puts:], timeout=5, what="operator put")
        assert "1.7" not in daemon.puts[puts:]
    finally:
        peer.close()


def test_operator_with_a_wrong_password_is_refused(inst, router):
    wrong = inst.secrets["OPERATOR_PASSWORD"]
    with pytest.raises(zenoh.ZError):
        _open(inst, "operator.json5", edit=lambda t: t.replace(wrong, wrong + "x"))


def test_router_reports_ready_then_stopping_on_sigterm(tmp_path, routers):
    r = _router(routers, _install(tmp_path))  # READY=1 once listening
    r.p.send_signal(signal.SIGTERM)
    r.expect(b"STOPPING=1")
    assert r.p.wait(10) == 0


@pytest.mark.slow
def test_real_daemon_and_sim_bridge_work_through_the_acl_and_only_the_operator_commands(
        inst, router, procs, operator):
    """`crawld run` and `crawld bridge sim` started from the installed crawld.toml, as the
    units start them: the operator's commands take effect, the bridge user's do not."""
    robot = "acl"
    toml = str(inst.prefix / "etc/crawld/crawld.toml")
    procs("bridge", "sim", "--realtime", "--robot", robot, "--config", toml,
          "--set", f"zenoh.config_file={inst.zdir / 'bridge.json5'}")
    procs("run", "--bridge", "sim", "--robot", robot, "--config", toml,
          "--set", "loop.mlockall=false")

    def status():
        r = _replies(operator, f"crawl/{robot}/status", timeout=1.0)
        return json.loads(r[0].ok.payload.to_string()) if r and r[0].ok is not None else None

    wait_for(lambda: (status() or {}).get("bridge", {}).get("connected"), timeout=90, every=0.2,
             what="daemon with its bridge connected, both through the router")
    # daemon → bridge: the joint commands arrive (the operator may read the bridge's status).
    wait_for(lambda: json.loads(_replies(operator, f"crawl/{robot}/bridge/status")[0]
                                .ok.payload.to_string())["commands_received"] > 0,
             timeout=10, every=0.2, what="daemon commands at the bridge")
    for field, value in (("speed", "1.5"), ("turn", "0.25")):
        ok = _replies(operator, f"crawl/{robot}/cmd/{field}", value)
        assert ok[0].ok is not None, ok[0].err.payload.to_string()
    st = status()
    assert (st["speed"], st["turn"]) == (1.5, 0.25)
    refused = _replies(operator, f"crawl/{robot}/cmd/speed", "nan")
    assert "speed" in json.loads(refused[0].err.payload.to_string())["error"]

    b = _open(inst, "bridge.json5")
    try:
        refused_before = status()["bridge"]["sensors_refused"]
        b.put(f"crawl/{robot}/cmd/speed", "0.5")
        assert _replies(b, f"crawl/{robot}/cmd/mode", "rest", timeout=1.0) == []
        assert _replies(b, f"crawl/{robot}/status", timeout=1.0) == []
        # Barrier: a garbage sensor sample on the same link, behind the put; the daemon
        # counts it as refused, and by then it would have applied the put had it come through.
        b.put(f"crawl/{robot}/bridge/sensors", b"not a sensor sample")
        wait_for(lambda: status()["bridge"]["sensors_refused"] > refused_before, timeout=10,
                 every=0.1, what="the garbage sample counted by the daemon")
        st = status()
        assert (st["speed"], st["turn"]) == (1.5, 0.25)
    finally:
        b.close()
