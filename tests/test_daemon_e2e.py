"""The daemon as users run it: `crawld bridge sim --realtime`, `crawld run` and `crawld ctl` as
separate processes over real zenoh on loopback."""

import json
import os
import signal
import time

import pytest
import zenoh

from crawld.link.zsession import open_session

from .conftest import endpoint, run_cli, wait_for

ROBOT = "e2e"
# The robot default is 100 ms; a test box shared with other CPU-heavy tests can starve the
# realtime PyBullet bridge for longer than that (400 ms was seen at load 5 on 2 cores). Loss of
# the bridge process itself is caught at once through its liveliness token, whatever this is.
TIMEOUT = ("--set", "daemon.bridge_timeout_ms=1000")


def ctl(d_ep, *args, timeout=2.0):
    return run_cli("ctl", "--robot", ROBOT, "--connect", d_ep, "--timeout", str(timeout), *args)


def status(d_ep) -> dict:
    r = ctl(d_ep, "status", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def wait_mode(d_ep, mode: str, timeout: float = 20) -> dict:
    seen = []

    def reached():
        st = status(d_ep)
        seen.append((st["mode"], st["fault"]))
        return st if st["mode"] == mode else None

    try:
        return wait_for(reached, timeout=timeout, every=0.1, what=mode)
    except AssertionError as e:
        raise AssertionError(f"{e}; modes seen: {sorted(set(seen))}") from None


@pytest.fixture
def stack(procs):
    d_ep, b_ep = endpoint(), endpoint()
    bridge = procs("bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", b_ep,
                   "--connect", d_ep)
    daemon = procs("run", "--bridge", "sim", "--robot", ROBOT, "--listen", d_ep, "--connect", b_ep,
                   *TIMEOUT)
    wait_for(lambda: ctl(d_ep, "status", "--json").returncode == 0
             and status(d_ep)["bridge"]["connected"], timeout=60, every=0.2,
             what="daemon with a connected bridge")
    return {"d_ep": d_ep, "b_ep": b_ep, "bridge": bridge, "daemon": daemon, "procs": procs}


def test_start_crawls_and_speed_turn_show_in_status_and_bad_commands_change_nothing(stack):
    d = stack["d_ep"]
    assert ctl(d, "start").returncode == 0
    wait_mode(d, "crawling")
    assert ctl(d, "speed", "1.5").returncode == 0
    assert ctl(d, "turn", "-0.5").returncode == 0
    st = status(d)
    assert (st["speed"], st["turn"], st["gait"]) == (1.5, -0.5, "crawl")
    for args, field in [(("speed", "-1"), "speed"), (("speed", "nan"), "speed"),
                        (("speed", "abc"), "speed"), (("turn", "2"), "turn"),
                        (("gait", "moonwalk"), "gait"), (("mode", "explode"), "mode")]:
        r = ctl(d, *args)
        assert r.returncode == 1, args
        assert field in r.stderr and ("[" in r.stderr or "one of" in r.stderr), r.stderr
        now = status(d)
        assert (now["speed"], now["turn"], now["gait"], now["mode"]) == (1.5, -0.5, "crawl",
                                                                        "crawling"), now
    # the steering loop shows in status: a yaw-rate set-point, the gyro's estimate, saturation
    for k in ("heading_deg", "yaw_rate_dps", "yaw_rate_cmd_dps", "steering_saturated"):
        assert k in st, k
    # cmd/vel: outside what the gait reaches is refused naming the range, state unchanged
    r = ctl(d, "vel", "5", "0")
    assert r.returncode == 1 and "vel.vx (m/s)" in r.stderr and "[0.035, 0.156]" in r.stderr, r.stderr
    assert (status(d)["speed"], status(d)["turn"]) == (1.5, -0.5)
    # garbage bytes, put and queried, on every cmd key
    s = open_session([], [d])
    try:
        for key in ("speed", "turn", "gait", "mode", "vel"):
            for junk in (b"", b"\xff\xfe\xfd", b"\x00" * 64, b'{"value": null}', b"1e999"):
                s.put(f"crawl/{ROBOT}/cmd/{key}", junk)
                replies = list(s.get(f"crawl/{ROBOT}/cmd/{key}", payload=junk, timeout=2.0))
                assert len(replies) == 1 and replies[0].err is not None, (key, junk)
    finally:
        s.close()
    assert stack["daemon"].p.poll() is None
    now = status(d)
    assert (now["speed"], now["turn"], now["gait"], now["mode"]) == (1.5, -0.5, "crawl", "crawling")
    # and a good vel command becomes speed and turn (a yaw-rate set-point of wz)
    r = ctl(d, "vel", "0.124", "0")
    assert r.returncode == 0, r.stderr
    now = status(d)
    assert now["speed"] == pytest.approx(1.0, abs=1e-6) and now["turn"] == 0
    r = ctl(d, "vel", "0.1", "-0.02")
    assert r.returncode == 0, r.stderr
    wait_for(lambda: abs(status(d)["yaw_rate_cmd_dps"] + 1.146) < 0.01, timeout=10, every=0.1,
             what="yaw-rate set-point of -0.02 rad/s")


def test_bridge_killed_faults_quickly_and_a_restarted_bridge_crawls_again(stack):
    d = stack["d_ep"]
    assert ctl(d, "start").returncode == 0
    wait_mode(d, "crawling")
    killed_at = time.monotonic()
    stack["bridge"].kill()
    st = wait_mode(d, "fault", timeout=5)
    assert st["fault"] == "bridge lost" and not st["bridge"]["connected"]
    detected = st["mode_since"] - killed_at
    print(f"bridge loss detected {detected * 1000:.0f} ms after SIGKILL")
    # through the liveliness token, well before the 1 s bridge_timeout would have said so
    # (≈ 20–200 ms here; the margin is for a loaded 2-core box, where 0.204 s was seen)
    assert detected <= 0.5
    assert stack["daemon"].p.poll() is None
    stack["procs"]("bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", stack["b_ep"],
                   "--connect", d)
    wait_for(lambda: status(d)["bridge"]["connected"], timeout=60, every=0.2, what="reconnect")
    assert ctl(d, "start").returncode == 0
    wait_mode(d, "crawling")


def test_sigterm_lies_down_then_exits_zero_within_the_rest_time(stack):
    from crawld.config import Config

    d_cfg = Config().daemon
    limit = d_cfg.rest_s + d_cfg.rest_relax_s + 3.0
    d = stack["d_ep"]
    assert ctl(d, "start").returncode == 0
    wait_mode(d, "crawling")
    s = open_session([], [d])
    modes = []
    sub = s.declare_subscriber(f"crawl/{ROBOT}/state",
                               lambda smp: modes.append(json.loads(smp.payload.to_string())["mode"]))
    try:
        wait_for(lambda: modes, what="state publication")
        t0 = time.monotonic()
        stack["daemon"].p.send_signal(signal.SIGTERM)
        rc = stack["daemon"].p.wait(10)
        took = time.monotonic() - t0
        assert rc == 0 and took <= limit, took
        assert "resting" in modes
    finally:
        sub.undeclare()
        s.close()


def test_sigterm_with_the_bridge_stopped_too_exits_zero_without_waiting_out_the_rest(stack):
    # `systemctl stop` of both units at once: no robot is left to lie down, so the daemon's
    # rest ends as soon as the bridge is lost, not after the rest's whole duration
    from crawld.config import Config

    d_cfg = Config().daemon
    d = stack["d_ep"]
    assert ctl(d, "start").returncode == 0
    wait_mode(d, "crawling")
    t0 = time.monotonic()
    stack["bridge"].p.send_signal(signal.SIGTERM)
    stack["daemon"].p.send_signal(signal.SIGTERM)
    assert stack["bridge"].p.wait(10) == 0, stack["bridge"].tail()
    rc = stack["daemon"].p.wait(15)
    took = time.monotonic() - t0
    assert rc == 0, stack["daemon"].tail()
    assert "bridge lost" in stack["daemon"].output() or "liveliness token gone" in \
        stack["daemon"].output(), stack["daemon"].tail()
    # without the bridge the rest's wait would be rest_s + rest_relax_s + 2 s (7 s)
    assert took < d_cfg.rest_s, took


def test_ctl_wait_start_issued_with_the_bridge_and_daemon_start_gets_it_crawling(procs):
    # the README tour: ctl first, then bridge and daemon come up; the wait covers their start
    d_ep, b_ep = endpoint(), endpoint()
    start = procs("ctl", "--robot", ROBOT, "--connect", d_ep, "--wait", "60", "start")
    procs("bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", b_ep, "--connect", d_ep)
    procs("run", "--bridge", "sim", "--robot", ROBOT, "--listen", d_ep, "--connect", b_ep, *TIMEOUT)
    assert start.p.wait(timeout=90) == 0, start.output()
    assert wait_mode(d_ep, "crawling")["fault"] == ""


def test_ctl_wait_without_a_daemon_exits_2_after_the_wait():
    t0 = time.monotonic()
    r = run_cli("ctl", "--robot", "nobody", "--connect", endpoint(), "--wait", "1.5", "status")
    assert r.returncode == 2 and "--wait 1.5 s" in r.stderr
    assert time.monotonic() - t0 >= 1.5
    r = run_cli("ctl", "--robot", "nobody", "--connect", endpoint(), "--wait", "-1", "status")
    assert r.returncode == 1 and "allowed: 0 to 3600" in r.stderr


def test_ctl_without_a_daemon_exits_2():
    r = run_cli("ctl", "--robot", "nobody", "--connect", endpoint(), "--timeout", "0.5", "status")
    assert r.returncode == 2 and "no daemon answered" in r.stderr


def test_sigterm_the_moment_the_daemon_is_seen_ends_its_start_up_with_exit_zero(procs):
    # its liveliness token is out before the loop runs: a supervisor that stops it then (as
    # soon as it is seen) must get a clean exit, not a process killed by the signal (-15)
    from crawld.daemon.service import daemon_keys

    for i in range(3):
        d_ep, ours = endpoint(), endpoint()
        s = open_session([ours], [])  # the daemon connects to us: its token arrives at once
        seen = []
        try:
            daemon = procs("run", "--bridge", "sim", "--robot", f"{ROBOT}{i}", "--listen", d_ep,
                           "--connect", ours)
            # once, on the token's arrival: its deletion (the daemon closing its session) is a
            # sample too, and a second SIGTERM during the interpreter's exit, after Python has
            # restored the default handlers, kills it (-15) as it would any process
            sub = s.liveliness().declare_subscriber(
                daemon_keys(f"{ROBOT}{i}")["alive"],
                lambda smp: smp.kind == zenoh.SampleKind.PUT and not seen
                and seen.append(daemon.p.send_signal(signal.SIGTERM)))
            rc = daemon.p.wait(60)
            sub.undeclare()
        finally:
            s.close()
        assert seen, daemon.tail()
        assert rc == 0, daemon.tail()
