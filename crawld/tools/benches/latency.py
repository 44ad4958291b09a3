"""`crawld bench latency`: sensor sample published → joint command received, over zenoh on one
host: TCP loopback (default) or a Unix socket (`--transport unixsock`, `unixsock-stream/PATH`
endpoints, which every crawld process accepts in --listen/--connect).

This process plays the bridge: it publishes a sensor sample at 100 Hz and times the command
that answers it (command.ack == sample.seq). The daemon is a real `crawld run --lockstep`
subprocess, so the figure is the whole path: zenoh hop, decode, controller tick, encode, zenoh
hop. Baseline in the same run: a bare echo process (same sessions and QoS, no decode, no
compute) — what zenoh and two Python callbacks cost on their own.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from crawld.robots import NAO as robot
from crawld.link import protocol
from crawld.link.zsession import control_publisher, local_endpoint, open_session
from crawld.tools import children

ROBOT = "bench"


def _sample() -> protocol.Sensor:
    n = robot.n_joints
    return protocol.Sensor(seq=0, stamp_ns=0, sim_time=0.0, ack=0, q=robot.crawl(),
                           dq=np.zeros(n), stiffness=np.ones(n), imu_angle=np.array([0, 0.5, 0]),
                           gyro=np.zeros(3), acc=np.array([0, 0, 9.81]), contacts=0b1111)


def _measure(session, seconds: float, warmup: float = 1.0) -> np.ndarray:
    keys = protocol.keys(ROBOT)
    pub = control_publisher(session, keys["sensors"])
    got = threading.Event()
    box = {}

    def on_cmd(sample):
        raw = sample.payload.to_bytes()
        now = time.monotonic_ns()
        ack = protocol.decode_command(raw, robot.n_joints).ack if len(raw) == protocol.command_size(robot.n_joints) else (
            protocol.HEADER.unpack_from(raw)[5])
        box.setdefault(ack, now)
        got.set()

    sub = session.declare_subscriber(keys["command"], on_cmd)
    s, sent = _sample(), {}
    period, seq = 0.01, 0
    deadline = time.monotonic() + 30
    # wait until the other side answers at all
    while not box and time.monotonic() < deadline:
        seq += 1
        s.seq, s.stamp_ns = seq, time.monotonic_ns()
        pub.put(protocol.encode_sensor(s))
        got.wait(0.1)
        got.clear()
    if not box:
        raise RuntimeError("nobody answered the sensor samples")
    # warm-up and window from the first answer: the daemon's start-up is not in the window
    end_warm = time.monotonic() + warmup
    stop_at = end_warm + seconds
    nxt = time.monotonic()
    while time.monotonic() < stop_at:
        seq += 1
        s.seq = seq
        s.stamp_ns = time.monotonic_ns()
        if time.monotonic() > end_warm:
            sent[seq] = s.stamp_ns
        pub.put(protocol.encode_sensor(s))
        got.wait(0.05)
        got.clear()
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))
    # a late answer is a long latency, not a lost one: wait for stragglers, then count them all
    end = time.monotonic() + 1.0
    while time.monotonic() < end and not all(k in box for k in sent):
        got.wait(0.05)
        got.clear()
    sub.undeclare()
    pub.undeclare()
    return np.array([(box[k] - t) / 1000.0 for k, t in sent.items() if k in box])


def echo_main(listen: str) -> None:
    """The baseline peer: answer every sample by sending its header back as a 'command'. Ends
    when its stdin closes: with the process that started it, however that one ends."""
    s = open_session([listen])
    keys = protocol.keys(ROBOT)
    pub = control_publisher(s, keys["command"])
    s.declare_subscriber(keys["sensors"], lambda smp: pub.put(smp.payload.to_bytes()[:24]))
    print("echo ready", flush=True)
    sys.stdin.read()
    s.close()


class Echo:
    """A bare echo process (echo_main) and our session to it. round_trip() times one sensor
    sample out and its echo back, waiting as a lockstep bridge waits for its command: the
    transport's part of a lockstep period, with nothing computed on the other side."""

    def __init__(self, transport: str, tmp: str, timeout: float = 30.0):
        self.transport, ep = transport, local_endpoint(transport, tmp)
        self._p = subprocess.Popen([sys.executable, "-m", "crawld.tools.benches.latency", ep],
                                   stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
        self._s = None
        try:
            self._s = open_session([], [ep])
            keys = protocol.keys(ROBOT)
            self._pub = control_publisher(self._s, keys["sensors"])
            self._cond, self._back = threading.Condition(), 0
            self._sub = self._s.declare_subscriber(keys["command"], self._on_echo)
            self._sample, self._seq = _sample(), 0
            deadline = time.monotonic() + timeout  # until the echo answers at all
            while self.round_trip(0.1) is None:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the echo on {ep} did not answer in {timeout:g} s")
        except BaseException:
            self.close()
            raise

    def _on_echo(self, sample) -> None:
        seq = protocol.HEADER.unpack_from(sample.payload.to_bytes())[5]
        with self._cond:
            self._back = seq
            self._cond.notify_all()

    def round_trip(self, timeout: float = 1.0) -> int | None:
        """ns from the put of a fresh sample to its echo's arrival here; None: none came."""
        self._seq += 1
        seq = self._sample.seq = self._seq
        self._sample.stamp_ns = time.monotonic_ns()
        buf = protocol.encode_sensor(self._sample)
        t0 = time.perf_counter_ns()
        self._pub.put(buf)
        with self._cond:
            if not self._cond.wait_for(lambda: self._back == seq, timeout):
                return None
        return time.perf_counter_ns() - t0

    def close(self) -> None:
        if self._s is not None:
            self._s.close()
        self._p.stdin.close()
        children.stop([self._p])


def stats(lat: np.ndarray) -> dict:
    """p50 / p99 / max in µs and the count of latencies (µs): the latency benches' figures."""
    if not len(lat):
        return {"p50_us": None, "p99_us": None, "max_us": None, "n": 0}
    return {"p50_us": round(float(np.percentile(lat, 50)), 1),
            "p99_us": round(float(np.percentile(lat, 99)), 1),
            "max_us": round(float(lat.max()), 1), "n": int(len(lat))}


def _run_peer(cmd: list[str], ep: str, seconds: float) -> np.ndarray:
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    try:
        session = open_session([], [ep])
        try:
            return _measure(session, seconds)
        finally:
            session.close()
    finally:
        children.stop([p])


def main(args, cfg) -> int:
    seconds = args.seconds or 10.0
    transport = getattr(args, "transport", "tcp")
    with tempfile.TemporaryDirectory() as tmp:
        return _main(args, seconds, transport, tmp)


def _main(args, seconds: float, transport: str, tmp: str) -> int:
    ep = local_endpoint(transport, tmp)
    base = _run_peer([sys.executable, "-m", "crawld.tools.benches.latency", ep], ep, seconds)
    ep2 = local_endpoint(transport, tmp)
    daemon = [sys.executable, "-m", "crawld", "run", "--lockstep", "--robot", ROBOT,
              "--listen", ep2, "--set", "daemon.bridge_timeout_ms=1000"]
    lat = _run_peer(daemon, ep2, seconds)
    out = {**stats(lat), "seconds": seconds, "transport": transport, "baseline": stats(base)}
    if out["p99_us"] and out["baseline"]["p99_us"]:
        out["ratio_p99"] = round(out["p99_us"] / out["baseline"]["p99_us"], 2)
    print(f"sensor → command over zenoh {transport}: p50 {out['p50_us']} µs, p99 {out['p99_us']} µs,"
          f" max {out['max_us']} µs ({out['n']} samples)")
    b = out["baseline"]
    print(f"baseline echo (no decode, no compute): p50 {b['p50_us']} µs, p99 {b['p99_us']} µs")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    echo_main(sys.argv[1])
