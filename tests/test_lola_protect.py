"""The robot's own temperature status through LoLA, over real processes: the virtual LoLA (its
Status forced through the CRAWLD_VIRTUAL_LOLA_STATUS file) ← `crawld bridge lola` ←
`crawld run --bridge lola` ← `crawld ctl`. Status 2 rests the robot; status 3 faults at once
and no new target reaches the joint; status back to 0 and `start` crawls again; a status of 7
is refused and counted, never acted on."""

from __future__ import annotations

import json
import os
import time

import numpy as np

from bridges.lola import bridge as lola
from bridges.lola.virtual import STATUS_ENV

from .conftest import wait_for
from .test_lola_bridge import Lola, _swinging

KNEE = "LKneePitch"
I_KNEE = lola.JOINTS.index(KNEE)


class HotLola(Lola):
    def __init__(self, procs, tmp_path):
        self.status_file = tmp_path / "status.json"
        super().__init__(procs, tmp_path)

    def start_virtual(self, *flags: str):
        self.virtual = self.procs("virtual-lola", "--socket", self.sock, "--record",
                                  str(self.rec), *flags,
                                  env={STATUS_ENV: str(self.status_file)})
        return self.virtual

    def force(self, status: int) -> None:
        """The knee reports status from the next frame on (written whole, then renamed)."""
        tmp = self.status_file.with_suffix(".tmp")
        tmp.write_text(json.dumps({KNEE: status}))
        os.replace(tmp, self.status_file)

    def mode(self) -> tuple[str, str]:
        st = self.daemon_status()
        return (st.get("mode", ""), st.get("fault", "")) if st else ("", "")


def until(v: HotLola, modes: tuple, timeout: float, what: str) -> None:
    """Wait for one of modes; a timeout says the mode and fault the daemon was in."""
    seen = []

    def ok():
        seen.append(v.mode())
        return seen[-1][0] in modes

    try:
        wait_for(ok, timeout=timeout, every=0.1, what=what)
    except AssertionError as e:
        raise AssertionError(f"{e}; last (mode, fault) {seen[-1:]}") from None


def crawl(v: HotLola) -> None:
    r = v.ctl("--wait", "60", "start")
    assert r.returncode == 0, r.stdout + r.stderr
    until(v, ("crawling",), 90, "crawling")
    wait_for(lambda: _swinging(v.replies()), timeout=30, every=0.2, what="the joints swing")


def test_status_2_rests_3_faults_holding_the_knee_0_starts_again_and_7_is_refused(procs,
                                                                                  tmp_path):
    v = HotLola(procs, tmp_path)
    try:
        v.force(0)
        crawl(v)
        v.force(2)
        until(v, ("resting", "fault"), 10, "the rest on status 2")
        until(v, ("fault",), 60, "lying rested: the fault")
        assert v.mode()[1] == f"{KNEE} very hot (robot status 2)"
        r = v.ctl("start")
        assert r.returncode == 1 and KNEE in r.stdout + r.stderr  # still status 2: refused

        v.force(0)
        wait_for(lambda: v.ctl("start").returncode == 0, timeout=30, every=0.5,
                 what="start accepted once the status is 0")
        until(v, ("crawling",), 90, "crawling again")
        wait_for(lambda: _swinging(v.replies()), timeout=30, every=0.2, what="the joints swing")

        v.force(3)
        until(v, ("fault",), 10, "the fault at once on status 3")
        assert v.mode()[1] == f"{KNEE} critically hot (robot status 3)"
        t_fault = time.monotonic()  # the virtual LoLA's record uses CLOCK_MONOTONIC too
        wait_for(lambda: v.replies()[-1]["t"] > t_fault + 1.5, timeout=20,
                 what="1.5 s of replies after the fault")
        rs = v.replies()
        swing = np.ptp([r["Position"][I_KNEE] for r in rs if t_fault - 3 < r["t"] < t_fault - 1])
        after = np.array([r["Position"][I_KNEE] for r in rs if r["t"] > t_fault])
        held = np.array([r["Position"][I_KNEE] for r in rs if r["t"] > t_fault + 0.5])
        print(f"\nknee target: swing {swing:.3f} rad while crawling; after the fault it moves "
              f"{np.ptp(after) * 1000:.1f} mrad (settling on the hold), then {np.ptp(held)} rad")
        # no new target to that joint: it settles on the hold and stays there (to 1 µrad: a
        # loaded box's late daemon command lets the bridge's watchdog hold the measured angle
        # once, which the simulated knee tracks to 1e-11 rad)
        assert np.ptp(held) < 1e-6 and np.ptp(after) < 0.1 * swing
        r = v.ctl("start")
        assert r.returncode == 1 and KNEE in r.stdout + r.stderr

        v.force(0)
        wait_for(lambda: v.ctl("start").returncode == 0, timeout=30, every=0.5,
                 what="start accepted once the status is 0")
        until(v, ("crawling",), 90, "crawling again")
        assert v.daemon_status()["protect"]["refused"] == 0
        v.force(7)  # no status at all: refused and counted, the knee keeps its last good one
        wait_for(lambda: v.daemon_status()["protect"]["refused"] > 0, timeout=10, every=0.1,
                 what="status 7 refused")
        st = v.daemon_status()
        assert st["mode"] == "crawling" and st["protect"]["state"] == "ok"
        print(f"\nprotection after the run: {st['protect']['state']}, refused "
              f"{st['protect']['refused']}, temperature {st['temperature_c']}")
    finally:
        v.close()
