"""The iCub as users run it in real time (issue 28's acceptance): `crawld bridge mujoco --realtime
--set robot.model=icub` and `crawld run --set robot.model=icub` as separate processes over real
zenoh on loopback; `crawld ctl --wait 30 start` crawls, `crawld ctl rest` lies it down under
control without a fall fault. Deadlines are generous (a loaded 2-core box), nothing is timed."""

import json

from crawld import robots

from .conftest import endpoint, run_cli, wait_for

ROBOT = "icub_rt"
MODEL = ("--set", "robot.model=icub")
# a loaded box can starve the realtime bridge past the 100 ms default (a CI run beside the other
# worker's physics saw a gap over 1 s); a lost bridge is not what this test is about
TIMEOUT = ("--set", "daemon.bridge_timeout_ms=3000")


def ctl(d_ep, *args, timeout=3.0):
    return run_cli("ctl", "--robot", ROBOT, "--connect", d_ep, "--timeout", str(timeout), *args)


def status(d_ep) -> dict | None:
    r = ctl(d_ep, "status", "--json")
    return json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else None


def test_icub_in_realtime_mujoco_starts_crawling_and_rest_lies_it_down_without_a_fault(procs):
    icub = robots.get("icub")
    d_ep, b_ep = endpoint(), endpoint()
    procs("bridge", "mujoco", "--realtime", *MODEL, "--robot", ROBOT, "--listen", b_ep,
          "--connect", d_ep)
    daemon = procs("run", "--bridge", "sim", *MODEL, "--robot", ROBOT, "--listen", d_ep,
                   "--connect", b_ep, *TIMEOUT)
    wait_for(lambda: (st := status(d_ep)) and st["bridge"]["connected"], timeout=90, every=0.3,
             what="the iCub daemon with a connected realtime MuJoCo bridge")

    r = ctl(d_ep, "--wait", "30", "start")
    assert r.returncode == 0, r.stderr
    seen: list[tuple[str, str]] = []

    def poll() -> dict:
        st = status(d_ep)
        assert st is not None, "the daemon stopped answering"
        seen.append((st["mode"], st["fault"]))
        assert st["mode"] != "fault", f"fault {st['fault']!r}; modes seen: {seen}"
        return st

    st = wait_for(lambda: (s := poll())["mode"] == "crawling" and s, timeout=90, every=0.3,
                  what="mode crawling")
    assert st["fault"] == "" and len(st["sensors"]["q"]) == icub.n_joints == 32

    # it crawls: the CPG swings each main joint (shoulder and hip pitch) over several seconds
    # of simulated time, and the daemon stays crawling without a fault meanwhile
    mains = [icub.index[icub.main_joint[c]] for c in ("LArm", "RArm", "LLeg", "RLeg")]
    t0, qs = st["sensors"]["sim_time"], []

    def crawled_a_while():
        s = poll()
        assert s["mode"] == "crawling", f"left crawling; modes seen: {seen}"
        qs.append([s["sensors"]["q"][i] for i in mains])
        return s["sensors"]["sim_time"] - t0 >= 8.0

    wait_for(crawled_a_while, timeout=120, every=0.2, what="8 s of simulated crawling")
    swing = [max(q[k] for q in qs) - min(q[k] for q in qs) for k in range(4)]
    assert all(s > 0.05 for s in swing), swing  # rad: every limb swings

    # rest: lowered under control onto the belly, then the stiffness off; never a fall fault
    r = ctl(d_ep, "rest")
    assert r.returncode == 0, r.stderr

    def rested():
        s = poll()
        return s["mode"] == "resting" and max(s["sensors"]["stiffness"]) <= 0.01 and s

    st = wait_for(rested, timeout=120, every=0.3, what="resting with the stiffness off")
    assert st["fault"] == "" and ("fault", "fallen") not in seen, seen
    assert daemon.p.poll() is None
    print(f"main joints' swing {[round(x, 3) for x in swing]} rad; lying: imu "
          f"{st['sensors']['imu_angle']} rad; modes seen {sorted(set(seen))}")
