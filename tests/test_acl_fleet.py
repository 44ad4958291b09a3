"""A lab's router from `crawld acl`: credentials per robot, operators granted robots by name, a
read-only viewer. A real crawld-router process and real client sessions with the generated
configs; negative checks use an ordering barrier (tests/test_acl_zenoh.py explains it)."""

from __future__ import annotations

import json

import pytest
import zenoh

from crawld.link.zsession import reply_json

from .conftest import run_cli, wait_for

ROBOTS = ("nao1", "nao2")


@pytest.fixture(scope="module")
def lab(tmp_path_factory, routers):
    out = tmp_path_factory.mktemp("lab")
    r = run_cli("acl", "--robots", ",".join(ROBOTS), "--operator", "alice=nao1",
                "--operator", "bob=*", "--viewer", "carol", "--out", str(out))
    assert r.returncode == 0, r.stderr
    router = routers(out)  # listening: a client session opens at once
    sessions = {}

    def session(user: str) -> zenoh.Session:
        if user not in sessions:
            conf = zenoh.Config.from_json5((out / f"{user}.json5").read_text())
            sessions[user] = zenoh.open(conf)
        return sessions[user]

    try:
        daemons = {r: Daemon(session(f"daemon-{r}"), r) for r in ROBOTS}
        yield {"out": out, "port": router.port, "session": session, "daemons": daemons}
    finally:
        for s in sessions.values():
            s.close()


class Daemon:
    """What one robot's daemon declares, from its generated credentials."""

    def __init__(self, s: zenoh.Session, robot: str):
        self.s, self.robot = s, robot
        self.got: list[str] = []  # commands and sensor samples, in arrival order
        p = f"crawl/{robot}"
        self.ents = [
            s.declare_subscriber(f"{p}/cmd/speed", lambda x: self.got.append(x.payload.to_string())),
            s.declare_subscriber(f"{p}/bridge/sensors",
                                 lambda x: self.got.append(x.payload.to_string())),
            s.declare_queryable(f"{p}/cmd/speed", lambda q: reply_json(q, {"ok": True})),
            s.declare_queryable(f"{p}/status", lambda q: reply_json(q, {"robot": robot})),
        ]


def _answered(s, key, payload=None, timeout=2.0) -> int:
    return sum(r.ok is not None for r in s.get(key, payload=payload, timeout=timeout))


def _barrier(lab, robot: str, tag: str) -> None:
    """bob (every robot) commands `robot`: behind anything the router had taken before."""
    bob = lab["session"]("bob")
    wait_for(lambda: (bob.put(f"crawl/{robot}/cmd/speed", tag), tag in lab["daemons"][robot].got)[1],
             timeout=10, every=0.05, what=f"bob's command at {robot}")


def test_a_robots_bridge_cannot_publish_for_another_robot(lab):
    bridge = lab["session"]("bridge-nao1")
    d1, d2 = lab["daemons"]["nao1"], lab["daemons"]["nao2"]
    bridge.put("crawl/nao2/bridge/sensors", "forged-sample")
    bridge.put("crawl/nao2/cmd/speed", "forged-command")
    # its own sample arrives: the router has handled the forged ones before it
    wait_for(lambda: (bridge.put("crawl/nao1/bridge/sensors", "own"), "own" in d1.got)[1],
             timeout=10, every=0.05, what="nao1's bridge at nao1's daemon")
    _barrier(lab, "nao2", "barrier-1")
    assert "forged-sample" not in d2.got and "forged-command" not in d2.got, d2.got


def test_an_operator_granted_nao1_commands_nao1_and_is_refused_on_nao2(lab):
    alice = lab["session"]("alice")
    assert wait_for(lambda: _answered(alice, "crawl/nao1/cmd/speed", "1.2"), timeout=10,
                    what="alice → nao1")
    assert _answered(alice, "crawl/nao2/cmd/speed", "1.3", timeout=1.0) == 0
    alice.put("crawl/nao2/cmd/speed", "alice-put")
    assert _answered(alice, "crawl/nao1/status") == 1  # behind the put on alice's link
    _barrier(lab, "nao2", "barrier-2")
    assert "alice-put" not in lab["daemons"]["nao2"].got


def test_the_viewer_reads_every_robot_and_commands_none(lab):
    carol = lab["session"]("carol")
    for robot in ROBOTS:
        assert wait_for(lambda: _answered(carol, f"crawl/{robot}/status"), timeout=10,
                        what=f"carol reads {robot}'s status")
    state = []
    sub = carol.declare_subscriber("crawl/nao2/state", lambda x: state.append(x.payload.to_string()))
    try:
        d2 = lab["daemons"]["nao2"]
        wait_for(lambda: (d2.s.put("crawl/nao2/state", json.dumps({"mode": "idle"})), state)[1],
                 timeout=10, every=0.05, what="nao2's state at the viewer")
    finally:
        sub.undeclare()
    carol.put("crawl/nao1/cmd/speed", "carol-put")
    assert _answered(carol, "crawl/nao1/cmd/speed", "1.4", timeout=1.0) == 0
    _barrier(lab, "nao1", "barrier-3")
    assert "carol-put" not in lab["daemons"]["nao1"].got


def test_state_from_declared_publishers_reaches_wildcard_and_exact_subscribers(lab):
    """As the real daemons publish: a publisher declared at start-up (a zenoh 1.x client's
    declared publisher writes only once the router has told it of a subscriber), operators
    and viewers subscribing later; carol and bob on crawl/*/state, alice on her robot's key."""
    pubs = {r: lab["daemons"][r].s.declare_publisher(f"crawl/{r}/state") for r in ROBOTS}
    got = {u: set() for u in ("carol", "bob", "alice")}
    subs = [lab["session"](u).declare_subscriber(
        key, lambda x, u=u: got[u].add(str(x.key_expr)))
        for u, key in (("carol", "crawl/*/state"), ("bob", "crawl/*/state"),
                       ("alice", "crawl/nao1/state"))]
    want = {"carol": {"crawl/nao1/state", "crawl/nao2/state"},
            "bob": {"crawl/nao1/state", "crawl/nao2/state"}, "alice": {"crawl/nao1/state"}}
    try:
        wait_for(lambda: ([p.put('{"mode": "idle"}') for p in pubs.values()], got == want)[1],
                 timeout=10, every=0.05, what=f"every robot's state at each user (got {got})")
    finally:
        for e in [*subs, *pubs.values()]:
            e.undeclare()


def test_unknown_users_and_wrong_passwords_are_refused(lab):
    port = lab["port"]
    plain = {"mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
             "scouting": {"multicast": {"enabled": False}}}
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_json5(json.dumps(plain)))
    text = (lab["out"] / "alice.json5").read_text()
    pw = json.loads(text)["transport"]["auth"]["usrpwd"]["password"]
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_json5(text.replace(pw, pw + "x")))


def test_acl_refuses_an_operator_granted_an_unknown_robot(tmp_path):
    r = run_cli("acl", "--robots", "nao1", "--operator", "alice=nao9", "--out", str(tmp_path))
    assert r.returncode == 1 and "nao9" in r.stderr and "allowed" in r.stderr, r.stderr
    r = run_cli("acl", "--robots", "nao/1", "--out", str(tmp_path))
    assert r.returncode == 1 and "allowed" in r.stderr, r.stderr


def test_the_generated_router_config_holds_only_what_the_template_sets(lab):
    router = json.loads((lab["out"] / "router.json5").read_text())
    assert sorted(router) == ["access_control", "listen", "mode", "scouting", "transport"]
    # zenoh's defaults (unicast, link, shared_memory, ...) are not copied in; zenoh fills them
    assert router["transport"] == {
        "auth": {"usrpwd": {"dictionary_file": str(lab["out"] / "users.txt")}}}
    assert router["scouting"] == {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    client = json.loads((lab["out"] / "daemon-nao1.json5").read_text())
    assert sorted(client) == ["connect", "mode", "scouting", "transport"]
    assert sorted(client["transport"]["auth"]["usrpwd"]) == ["password", "user"]


@pytest.mark.parametrize("args, flag, name", [
    (("--operator", "daemon-nao2=nao1"), "--operator", "daemon-nao2"),
    (("--operator", "bridge-nao1=*"), "--operator", "bridge-nao1"),
    (("--viewer", "daemon-nao1"), "--viewer", "daemon-nao1"),
    (("--viewer", "bridge-nao2"), "--viewer", "bridge-nao2"),
    (("--operator", "alice=nao1", "--viewer", "alice"), "--viewer", "alice"),
    (("--operator", "alice=nao1", "--operator", "alice=nao2"), "--operator", "alice"),
    (("--viewer", "carol", "--viewer", "carol"), "--viewer", "carol"),
])
def test_acl_refuses_users_whose_names_collide_and_writes_nothing(tmp_path, args, flag, name):
    out, keep = tmp_path / "out", tmp_path / "lab-secrets.env"
    r = run_cli("acl", "--robots", "nao1,nao2", *args, "--out", str(out),
                "--passwords", str(keep))
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert f"{flag} {name}:" in r.stderr, r.stderr
    assert not out.exists() and not keep.exists()


def test_acl_refuses_a_robot_named_twice(tmp_path):
    r = run_cli("acl", "--robots", "nao1,nao2,nao1", "--out", str(tmp_path / "out"))
    assert r.returncode == 1 and "--robots" in r.stderr and "nao1" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
