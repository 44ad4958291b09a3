"""A hostile LoLA (`crawld virtual-lola --fuzz`): 10 000 malformed frames around the good ones,
against the real bridge, daemon and ctl processes. None is acted on: every reply answers a good
frame, the targets stay within the joint range and the joints' speed, the bridge stays up, and
bridge/status counts what it refused and the stream errors it reconnected on."""

from __future__ import annotations

import numpy as np

from bridges.lola import frames as lola
from crawld.robots import NAO as robot

from .conftest import wait_for
from .test_lola_bridge import I_SP, Lola

N_FUZZ = 10_000
LO, HI = robot.lower[lola.TO_BODY], robot.upper[lola.TO_BODY]
# two daemon ticks may land between two frames: at most the joints' top speed over two frames
MAX_STEP = robot.velocity[lola.TO_BODY] * 2 * lola.FRAME_S


def test_ten_thousand_malformed_frames_are_never_acted_on(procs, tmp_path):
    v6 = Lola(procs, tmp_path, "--fuzz", str(N_FUZZ), "--fuzz-seed", "7",
              bridge_flags=("--set", "lola.reconnect_min_s=0.05"))  # a stream error costs little
    try:
        assert v6.ctl("--wait", "60", "start").returncode == 0
        wait_for(lambda: v6.replies() and v6.replies()[-1]["fuzz_sent"] >= N_FUZZ, timeout=40,
                 every=0.2, what="all malformed frames sent")
        # the crawl goes on once the fuzzing stops: the shoulder swings with the CPG
        wait_for(lambda: np.ptp([r["Position"][I_SP] for r in v6.replies()[-150:]]) > 0.05,
                 timeout=20, every=0.2, what="the shoulder swinging after the fuzzing")
        assert v6.bridge.p.poll() is None
        st = v6.bridge_status()
        c = st["counters"]
        rs = v6.replies()
        assert rs[-1]["fuzz_sent"] == N_FUZZ

        # only good frames answered: on each connection, at every reply, no more replies than
        # good frames sent (a reply to any of the ~20 malformed frames per good one would show)
        assert all(r["conn_replies"] <= r["conn_valid"] for r in rs)
        good = sum(max(r["conn_valid"] for r in rs if r["conn"] == k) for k in {r["conn"] for r in rs})
        assert c["frames"] <= good + 1 and c["frames"] - c["replies"] in (0, 1)
        # every malformed frame the bridge read was refused; the ones a stream error cut off
        # (the rest of their burst, unread when it reconnected) it never saw
        assert c["frames_refused"] >= 0.8 * N_FUZZ
        assert 1 <= c["stream_errors"] <= c["disconnects"] and c["connects"] == c["disconnects"] + 1
        assert st["connected"] is True

        # no target ever moved by a malformed frame: in range, and no faster than a joint can
        q = np.array([r["Position"] for r in rs])
        assert np.all(q >= LO - 1e-9) and np.all(q <= HI + 1e-9)
        s = np.array([r["Stiffness"] for r in rs])
        assert np.all((s >= 0) & (s <= 1))
        conn = np.array([r["conn"] for r in rs])
        same = conn[1:] == conn[:-1]
        steps = np.abs(np.diff(q, axis=0))[same]
        assert np.all(steps <= MAX_STEP), steps.max(axis=0)
        print(f"fuzz: {c}")
    finally:
        v6.close()
