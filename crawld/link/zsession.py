"""Opening zenoh sessions the crawld way: peer mode, explicit endpoints, multicast scouting off."""

from __future__ import annotations

import itertools
import json
import os
import time

import zenoh

from crawld.config import ConfigError


LEASE_MS = 1000  # a peer that stops answering (frozen, cable pulled) is dropped after this


class ZenohConfigError(ConfigError):
    """zenoh.config_file cannot be used: missing, unreadable, or not a zenoh config (found when
    a session opens, not when the config loads: the file may be another host's)."""

    def __init__(self, problem: str):
        super().__init__([problem])


def _config(config_file: str) -> zenoh.Config:
    if not config_file:
        return zenoh.Config()
    try:
        with open(config_file):
            pass
        return zenoh.Config.from_file(config_file)
    except OSError as e:
        raise ZenohConfigError(f"zenoh.config_file {config_file!r}: cannot read it: "
                               f"{e.strerror}; allowed: a readable zenoh json5 file, or "
                               f"\"\" for crawld's own settings") from None
    except zenoh.ZError as e:
        raise ZenohConfigError(f"zenoh.config_file {config_file!r}: not a zenoh config: "
                               f"{e}") from None


def open_session(listen: list[str] = (), connect: list[str] = (), config_file: str = "",
                 lease_ms: int = LEASE_MS) -> zenoh.Session:
    """A peer session on the given endpoints. Connections are retried in the background, so
    either side may start first and a restarted peer is picked up again. The link lease is
    short (zenoh's default is 10 s) so liveliness tokens of a frozen peer vanish quickly."""
    conf = _config(config_file)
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


def open_client(connect: list[str] = (), config_file: str = "",
                timeout: float = 2.0) -> zenoh.Session:
    """The session of a one-shot tool (`crawld ctl`): open once connected, within `timeout`
    seconds, else ConnectionError with zenoh's reason (nothing listening, a refused password).
    A client, not a peer: a router routes a client's queries to the peers attached to it,
    while two peers behind a router without gossip (the shipped router.json5) never learn of
    each other; a daemon answers its clients as it does its peers. With a config file its
    mode is kept (the `crawld acl` users are clients already)."""
    conf = _config(config_file)
    if not config_file:
        conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    # zenoh.open itself waits for the connection, retrying, up to the caller's budget
    conf.insert_json5("connect/timeout_ms", str(max(1, int(timeout * 1000))))
    conf.insert_json5("connect/exit_on_failure", "true")
    conf.insert_json5("connect/retry", '{"period_init_ms": 50, "period_max_ms": 500, '
                                       '"period_increase_factor": 2}')
    try:
        return zenoh.open(conf)
    except zenoh.ZError as e:
        raise ConnectionError(str(e).split(" at ")[0]) from None  # zenoh's source location off


def connected(session: zenoh.Session, count: int, timeout: float) -> bool:
    """Until the session has a transport to `count` routers or peers, or `timeout` passes (a
    peer session's zenoh.open returns before it has connected)."""
    deadline = time.monotonic() + timeout
    pause = 0.01
    while len(list(session.info.routers_zid())) + len(list(session.info.peers_zid())) < count:
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        time.sleep(min(pause, left))
        pause = min(2 * pause, 0.2)
    return True


def query_json(session: zenoh.Session, key: str, payload: str | None = None,
               timeout: float = 2.0) -> tuple[bool, dict] | None:
    """The other side of reply_json: (ok, obj) of the first reply, None when nobody answered
    within `timeout`. A zenoh get that knows no queryable on key comes back at once (the
    session has not learned the route yet, or there is no daemon): it is asked again, after a
    short backoff, until the deadline. Not woken by a querier's matching status instead: on
    a client of the `crawld acl` router, once a querier had been declared on a key, no later
    get on that key was answered (zenoh 1.10), while plain gets are answered from the moment
    the router knows the queryable."""
    deadline = time.monotonic() + timeout
    pause = 0.01
    while True:
        left = deadline - time.monotonic()
        for reply in session.get(key, payload=payload, timeout=max(left, 0.001)):
            answer = _decoded(reply)
            if answer is not None:
                return answer
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        time.sleep(min(pause, left))
        pause = min(2 * pause, 0.25)


def _decoded(reply: zenoh.Reply) -> tuple[bool, dict] | None:
    """(ok, obj) of a reply_json answer; None for an error that is zenoh's own, not JSON (the
    "Timeout" of a get whose time ran out before the router's final word): nobody answered."""
    if reply.ok is not None:
        return True, json.loads(reply.ok.payload.to_string())
    try:
        return False, json.loads(reply.err.payload.to_string())
    except (json.JSONDecodeError, UnicodeDecodeError):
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
