"""`rest` lies the crawling robot down on its belly under control and `start` gets it back up and
crawling: a realtime `crawld bridge sim` and `crawld run`, driven with `crawld ctl`, judged from
the bridge's own sensor samples (the sim's ground-truth torso pose, its contact bits, the
stiffness it applied)."""

import math

import numpy as np
import pytest

from crawld.link.protocol import CONTACT_BITS

from ..conftest import run_cli, wait_for
from . import CFG, SLACK_TIMEOUT, Stack

CRAWL_S = 10.0
UP_S = 20.0  # from `start` lying prone: back up and crawling at least MIN_UP_M in this long
MIN_UP_M = 0.5
MAX_LATERAL_DEG = 15.0  # the torso's left-right axis never tilts more: it does not roll onto a side
MAX_TOUCHDOWN_MPS = 0.3


@pytest.fixture
def stack(procs):
    st = Stack(procs, "rest")
    st.start_bridge()
    st.start_daemon(*SLACK_TIMEOUT)
    st.wait_connected()
    yield st
    st.close()


def lateral_deg(pose) -> float:
    """Elevation of the torso's y axis above the horizontal, from the pose quaternion."""
    x, y, z, w = pose[3:7]
    return math.degrees(math.asin(max(-1.0, min(1.0, 2 * (y * z + w * x)))))  # R[2, 1]


def touching(s, name: str) -> bool:
    return bool(s.contacts >> CONTACT_BITS.index(name) & 1)


def ctl(stack, *args):
    r = run_cli("ctl", "--robot", stack.robot, "--connect", stack.d_ep, *args)
    assert r.returncode == 0, r.stderr
    return r


def falls(stack) -> list[str]:
    """The daemon's own words on why it called a fall."""
    return [line for line in stack.daemon.output().splitlines() if "fall:" in line]


def sim_time(stack) -> float:
    return stack.obs.sensors[-1][1].sim_time


def wait_sim(stack, seconds: float, what: str):
    """Until the robot's own clock has advanced `seconds` (the bridge runs in real time)."""
    t0 = sim_time(stack)
    wait_for(lambda: sim_time(stack) >= t0 + seconds, timeout=seconds * 3 + 10, every=0.05,
             what=what)


@pytest.mark.slow
def test_rest_lies_down_prone_and_start_gets_up_and_crawls(stack):
    obs = stack.obs
    stack.start_crawling()
    wait_sim(stack, CRAWL_S, f"{CRAWL_S:g} s of crawling")

    n0 = len(obs.sensors)
    ctl(stack, "rest")
    relaxed = wait_for(
        lambda: next((i for i, (_, s) in enumerate(obs.sensors[n0:], n0)
                      if np.all(s.stiffness == 0.0)), None),
        timeout=(CFG.daemon.rest_s + CFG.daemon.rest_relax_s) * 3 + 10, every=0.05,
        what="the robot relaxed after `rest`")
    st = obs.status()
    assert (st["mode"], st["fault"]) == ("resting", ""), st
    rest = [s for _, s in obs.sensors[n0:relaxed + 1]]

    lateral = [lateral_deg(s.pose) for s in rest]
    torso = next(i for i, s in enumerate(rest) if touching(s, "Torso"))
    head = next((i for i, s in enumerate(rest) if touching(s, "Head")), None)
    # torso height rate over the 50 ms before the first torso contact (sim time, 5 samples)
    a, b = rest[max(0, torso - 5)], rest[torso]
    touchdown = (a.pose[2] - b.pose[2]) / (b.sim_time - a.sim_time)
    prone_pitch = math.degrees(obs.sensors[relaxed][1].imu_angle[1])
    head_after = ("never" if head is None else
                  f"{rest[head].sim_time - rest[torso].sim_time:.2f} s later")
    print(f"\nrest: lateral tilt {min(lateral):+.1f}..{max(lateral):+.1f}°, torso down "
          f"{rest[torso].sim_time - rest[0].sim_time:.2f} s after `rest` at "
          f"{touchdown:.3f} m/s, head {head_after}, stiffness 0 after "
          f"{rest[-1].sim_time - rest[0].sim_time:.2f} s, pitch {prone_pitch:.1f}°")
    assert max(abs(v) for v in lateral) <= MAX_LATERAL_DEG
    assert head is None or head > torso  # the head is never the first to touch
    assert touchdown <= MAX_TOUCHDOWN_MPS
    assert prone_pitch > CFG.safety.max_pitch_deg  # lying on the belly

    ctl(stack, "start")
    n1 = len(obs.sensors)  # the daemon has taken `start` (ctl has its answer): time runs from here
    x0 = obs.sensors[n1 - 1][1].pose[:2].copy()
    try:
        stack.wait_mode("crawling", timeout=CFG.daemon.getup_s * 3 + 10)
    except AssertionError as e:
        raise AssertionError(f"{e}; the daemon said: {falls(stack)}") from None
    t_up = sim_time(stack) - obs.sensors[n1][1].sim_time
    assert t_up <= CFG.daemon.getup_s + 3 * CFG.imu.calibrate_s  # robot time
    wait_sim(stack, UP_S - t_up, f"the rest of the {UP_S:g} s after `start`")
    st = obs.status()
    assert (st["mode"], st["fault"]) == ("crawling", ""), (st, falls(stack))
    moved = float(np.linalg.norm(obs.sensors[-1][1].pose[:2] - x0))
    print(f"start: crawling {t_up:.1f} s after `start`, {moved:.2f} m in "
          f"{obs.sensors[-1][1].sim_time - obs.sensors[n1][1].sim_time:.1f} s")
    assert moved >= MIN_UP_M
