"""`crawld bench lola`: LoLA frame sent → reply received, over the Unix socket, while crawling.

This process plays LoLA: it serves a Unix socket, writes one sensor map every 12 ms (the
virtual LoLA's, joints following the replies) and times the reply to each. The bridge and the
daemon are real `crawld bridge lola` and `crawld run` subprocesses, crawling after `ctl start`;
the window opens once the bridge tracks the daemon's commands (phase track). So the figure is
the bridge's whole path per frame: read, decode, check, publish the sample, shape, encode, write.
Baseline in the same run: a bare echo process on a socket of the same kind, which decodes each
map and writes back its Position and Stiffness (no checks, no zenoh) — what the socket,
MessagePack and two Python processes cost on their own.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time

import msgpack
import numpy as np

from bridges.lola.frames import FRAME_S
from bridges.lola.virtual import VirtualLola, sensor_map
from crawld.tools import children
from crawld.tools.benches.latency import stats
from crawld.link.zsession import free_port, open_session, query_json

ROBOT = "benchlola"


def _time_frames(srv: socket.socket, seconds: float, window_open: threading.Event) -> dict:
    """Serve frames at 83 Hz; latencies (µs) once window_open is set. A reply counts if it
    comes before the next frame is due."""
    conn, _ = srv.accept()
    conn.settimeout(FRAME_S)
    v = VirtualLola("", None)
    unpacker = msgpack.Unpacker(raw=False)
    lat, missed, end, reconnects = [], 0, None, 0
    deadline = time.monotonic()
    try:
        while end is None or time.monotonic() < end:
            if end is None and window_open.is_set():
                end = time.monotonic() + seconds
            try:
                t_missed = _one_frame(conn, unpacker, v, deadline, end is not None, lat)
            except (BrokenPipeError, ConnectionError):
                # the bridge dropped us (a late frame on a loaded box): take it back, count it
                conn.close()
                conn, _ = srv.accept()
                conn.settimeout(FRAME_S)
                unpacker, deadline = msgpack.Unpacker(raw=False), time.monotonic()
                reconnects += 1
                continue
            missed += t_missed
            deadline += FRAME_S
            time.sleep(max(0.0, deadline - time.monotonic()))
            v._follow(FRAME_S)
    finally:
        conn.close()
    return {**_stats(np.array(lat), missed), "reconnects": reconnects}


def _one_frame(conn, unpacker, v, deadline: float, timing: bool, lat: list) -> int:
    """Send one frame, wait for its reply until the next frame is due; 1 if none came."""
    data = msgpack.packb(sensor_map(v.q, v.stiffness))
    t0 = time.perf_counter_ns()
    conn.sendall(data)
    reply = None
    while reply is None and time.monotonic() < deadline + FRAME_S:
        try:
            chunk = conn.recv(1 << 16)
        except socket.timeout:
            break
        if not chunk:
            raise ConnectionError("the other side closed the socket")
        t1 = time.perf_counter_ns()
        unpacker.feed(chunk)
        for reply in unpacker:
            pass
    if isinstance(reply, dict):
        v.target = np.array(reply["Position"], float)
        v.stiffness = np.clip(np.array(reply["Stiffness"], float), 0.0, 1.0)
    if timing and reply is not None:
        lat.append((t1 - t0) / 1000.0)
    return int(timing and reply is None)


def _stats(lat: np.ndarray, missed: int) -> dict:
    out = {**stats(lat), "missed": missed}
    if len(lat):
        out["in_frame_pct"] = round(100.0 * len(lat) / (len(lat) + missed), 2)
    return out


def echo_main(path: str) -> None:
    """The baseline peer: decode each map, write back its Position and Stiffness."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(path)
    unpacker = msgpack.Unpacker(raw=False)
    while data := s.recv(1 << 16):
        unpacker.feed(data)
        for m in unpacker:
            s.sendall(msgpack.packb({"Position": m["Position"], "Stiffness": m["Stiffness"]}))


def _listen(path: str) -> socket.socket:
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(1)
    srv.settimeout(60)
    return srv


def _crawl_then_open(d_ep: str, b_ep: str, window_open: threading.Event, errors: list) -> None:
    """ctl start, then open the window once the bridge tracks the daemon's commands."""
    cli = [sys.executable, "-m", "crawld"]
    r = subprocess.run([*cli, "ctl", "--robot", ROBOT, "--connect", d_ep, "--wait", "60",
                        "start"], capture_output=True, text=True, timeout=90)
    if r.returncode != 0:
        errors.append(f"ctl start: {r.stderr.strip()}")
        return window_open.set()
    s = open_session([], [b_ep])
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            st = query_json(s, f"crawl/{ROBOT}/bridge/status", None, 2.0)
            if st and st[1].get("phase") == "track":
                break
            time.sleep(0.2)
        else:
            errors.append("the bridge never reached phase track")
    finally:
        s.close()
        window_open.set()


def main(args, cfg) -> int:
    seconds = args.seconds or 30.0
    cli = [sys.executable, "-m", "crawld"]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "echo.sock")
        srv, opened = _listen(path), threading.Event()
        opened.set()
        echo = subprocess.Popen([sys.executable, "-m", "crawld.tools.benches.lola", path])
        try:
            base = _time_frames(srv, min(seconds, 10.0), opened)
        finally:
            srv.close()
            children.stop([echo])

        path = os.path.join(tmp, "robocup")
        srv, opened, errors = _listen(path), threading.Event(), []
        d_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
        ps = [subprocess.Popen([*cli, "run", "--bridge", "lola", "--robot", ROBOT, "--listen",
                                d_ep, "--connect", b_ep], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL),
              subprocess.Popen([*cli, "bridge", "lola", "--socket", path, "--robot", ROBOT,
                                "--listen", b_ep, "--connect", d_ep], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)]
        starter = threading.Thread(target=_crawl_then_open, args=(d_ep, b_ep, opened, errors),
                                   daemon=True)
        try:
            starter.start()
            out = _time_frames(srv, seconds, opened)
        finally:
            srv.close()
            children.stop(ps)
    if errors:
        print(f"bench lola: {'; '.join(errors)}", file=sys.stderr)
        return 1
    out.update(seconds=seconds, baseline=base)
    if out["p99_us"] and base["p99_us"]:
        out["ratio_p99"] = round(out["p99_us"] / base["p99_us"], 2)
    print(f"LoLA frame → reply through bridge lola, crawling: p50 {out['p50_us']} µs, p99 "
          f"{out['p99_us']} µs, max {out['max_us']} µs ({out['n']} frames, {out['missed']} "
          f"unanswered within the frame)")
    print(f"baseline msgpack echo on the same kind of socket: p50 {base['p50_us']} µs, p99 "
          f"{base['p99_us']} µs, max {base['max_us']} µs ({base['n']} frames)")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    echo_main(sys.argv[1])
