"""Opening zenoh sessions the crawld way: peer mode, explicit endpoints, multicast scouting off."""

from __future__ import annotations

import itertools
import json
import os

import zenoh


LEASE_MS = 1000  # a peer that stops answering (frozen, cable pulled) is dropped after this


def open_session(listen: list[str] = (), connect: list[str] = (), config_file: str = "",
                 lease_ms: int = LEASE_MS) -> zenoh.Session:
    """A peer session on the given endpoints. Connections are retried in the background, so
    either side may start first and a restarted peer is picked up again. The link lease is
    short (zenoh's default is 10 s) so liveliness tokens of a frozen peer vanish quickly."""
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    if not config_file:
        conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        # Peers keep retrying in the background (open() does not wait); retry quickly so a
        # restarted daemon or bridge is found again within ~1 s.
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5("connect/retry", '{"period_init_ms": 100, "period_max_ms": 1000, '
                                           '"period_increase_factor": 2}')
    return zenoh.open(conf)


def control_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """Publisher for control traffic: express (no batching), real-time priority, drop on
    congestion (a stale control sample is worth less than a blocked loop)."""
    return session.declare_publisher(
        key,
        express=True,
        priority=zenoh.Priority.REAL_TIME,
        congestion_control=zenoh.CongestionControl.DROP,
    )


def reply_json(query: zenoh.Query, obj: dict, ok: bool = True, key: str | None = None) -> None:
    """Answer a query with JSON: reply on success (on `key`, default the query's own), reply_err
    on refusal."""
    payload = json.dumps(obj)
    if ok:
        query.reply(key or query.key_expr, payload, encoding=zenoh.Encoding.APPLICATION_JSON)
    else:
        query.reply_err(payload, encoding=zenoh.Encoding.APPLICATION_JSON)


def query_json(session: zenoh.Session, key: str, payload: str | None = None,
               timeout: float = 2.0) -> tuple[bool, dict] | None:
    """The other side of reply_json: (ok, obj) of the first reply, None when nobody answered."""
    for reply in session.get(key, payload=payload, timeout=timeout):
        if reply.ok is not None:
            return True, json.loads(reply.ok.payload.to_string())
        try:
            return False, json.loads(reply.err.payload.to_string())
        except (json.JSONDecodeError, UnicodeDecodeError):
            return False, {"error": reply.err.payload.to_string(errors="replace")}
    return None


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (tests and `crawld sim`)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TRANSPORTS = ("tcp", "unixsock")  # on one host: TCP loopback, or a Unix socket (zenoh's unixsock-stream)
_SOCKETS = itertools.count()


def local_endpoint(transport: str, folder: str) -> str:
    """A fresh endpoint on this host: tcp/127.0.0.1 on a free port, or a Unix socket in
    folder (keep its path short: AF_UNIX paths are at most 107 bytes)."""
    if transport == "unixsock":
        return f"unixsock-stream/{folder}/peer-{os.getpid()}-{next(_SOCKETS)}.sock"
    if transport != "tcp":
        raise ValueError(f"transport {transport!r}: allowed: {', '.join(TRANSPORTS)}")
    return f"tcp/127.0.0.1:{free_port()}"
