"""Two linked crawld-routers, the multi-site shape (docs/deploy.md): a lab router A and a robot
host's router B that connects to it. A daemon on B is commanded by an operator on A, and its
liveliness and status cross back; real router processes and client sessions on loopback."""

from __future__ import annotations

import json

import zenoh

from crawld.link.zsession import reply_json

from .conftest import wait_for


def client(port: int) -> zenoh.Session:
    conf = {"mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
            "scouting": {"multicast": {"enabled": False}}}
    return zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))


def test_an_operator_on_the_lab_router_commands_a_robot_behind_the_robot_hosts_router(routers):
    lab = routers()
    a, b = lab.port, routers(connect=lab.endpoint).port
    got = []
    daemon = client(b)  # both routers are listening (READY)
    operator = client(a)
    try:
        ents = [daemon.declare_queryable("crawl/nao3/cmd/speed",
                                         lambda q: (got.append(q.payload.to_string()),
                                                    reply_json(q, {"ok": True}))),
                daemon.declare_queryable("crawl/nao3/status",
                                         lambda q: reply_json(q, {"robot": "nao3"},
                                                              key="crawl/nao3/status")),
                daemon.liveliness().declare_token("crawl/nao3/alive/daemon")]

        def answered():
            return [r for r in operator.get("crawl/nao3/cmd/speed", payload="1.5", timeout=1.0)
                    if r.ok is not None]
        assert wait_for(answered, timeout=20, every=0.2, what="the command across A and B")
        assert "1.5" in got
        tokens = {str(r.ok.key_expr) for r in
                  operator.liveliness().get("crawl/*/alive/*", timeout=2.0) if r.ok is not None}
        assert tokens == {"crawl/nao3/alive/daemon"}
        st = [json.loads(r.ok.payload.to_string()) for r in
              operator.get("crawl/*/status", timeout=2.0) if r.ok is not None]
        assert st == [{"robot": "nao3"}]
        for e in ents:
            e.undeclare()
    finally:
        daemon.close()
        operator.close()
