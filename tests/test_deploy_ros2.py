"""`deploy/install.sh --ros2`: the ROS 2 gateway's unit and its own zenoh user, and through a
real crawld-router on the installed router.json5, what that user may do: relay a velocity to
the daemon, read the state and the bridge's samples, hold the token whose loss stops the robot."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from crawld import config, robots
from crawld.daemon.service import Daemon
from crawld.link import protocol
from crawld.link.zsession import free_port
from crawld.ros2 import dds, gateway, msgs

from .conftest import ROOT, wait_for
from .ros2_peer import free_domain

INSTALL = os.path.join(ROOT, "deploy", "install.sh")


def install(prefix: Path, *args) -> subprocess.CompletedProcess:
    r = subprocess.run(["bash", INSTALL, "--prefix", str(prefix), "--no-venv", "--no-user",
                        "--ros2", *args], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("ros2inst")
    install(p)
    return p


def test_install_ros2_adds_the_unit_its_zenoh_user_and_docs_and_a_second_run_changes_nothing(
        prefix):
    z = prefix / "etc/crawld/zenoh"
    pw = (z / "ros2-secrets.env").read_text().strip().split("=", 1)[1]
    assert len(pw) >= 24 and (z / "ros2-secrets.env").stat().st_mode & 0o777 == 0o600
    assert f"ros2:{pw}" in (z / "users.txt").read_text().splitlines()
    conf = (z / "ros2.json5").read_text()
    assert pw in conf and "@" not in conf and (z / "ros2.json5").stat().st_mode & 0o777 == 0o640
    unit = (prefix / "etc/systemd/system/crawld-ros2.service").read_text()
    assert f"{prefix}/opt/crawld/venv/bin/crawld ros2 " in unit
    assert f"zenoh.config_file={prefix}/etc/crawld/zenoh/ros2.json5" in unit
    assert (prefix / "opt/crawld/share/doc/ros2.md").is_file()
    assert "nothing changed" in install(prefix).stdout


def test_without_ros2_the_install_has_no_gateway(tmp_path):
    r = subprocess.run(["bash", INSTALL, "--prefix", str(tmp_path), "--no-venv", "--no-user"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "etc/systemd/system/crawld-ros2.service").exists()
    assert "ros2:" not in (tmp_path / "etc/crawld/zenoh/users.txt").read_text()


def test_systemd_analyze_verify_accepts_crawld_ros2_service(prefix, tmp_path):
    venv_bin = prefix / "opt/crawld/venv/bin"
    venv_bin.mkdir(parents=True, exist_ok=True)
    if not (venv_bin / "crawld").exists():
        (venv_bin / "crawld").symlink_to(Path(sys.executable).with_name("crawld"))
    analyze = shutil.which("systemd-analyze")
    if analyze is None:  # (tests/test_deploy_units.py installs it where it can)
        pytest.skip("!!! systemd-analyze missing: crawld-ros2.service NOT VERIFIED !!!")
    r = subprocess.run([analyze, "verify", "--man=no",
                        str(prefix / "etc/systemd/system/crawld-ros2.service")],
                       capture_output=True, text=True, timeout=120, cwd="/")
    assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr


def _session(zdir: Path, name: str) -> zenoh.Session:
    return zenoh.open(zenoh.Config.from_json5((zdir / name).read_text()))


def test_through_the_acl_router_the_ros2_user_relays_reads_and_its_token_stops_the_robot(
        tmp_path, routers):
    install(tmp_path)
    zdir = tmp_path / "etc/crawld/zenoh"
    routers(zdir, script=tmp_path / "opt/crawld/bin/crawld-router")
    sessions = []
    try:
        dsess, bsess = _session(zdir, "daemon.json5"), _session(zdir, "bridge.json5")
        sessions += [dsess, bsess]
        d = Daemon(config.Config(), dsess, "nao")
        gsess = _session(zdir, "ros2.json5")
        sessions.append(gsess)
        domain = free_domain()
        gw = gateway.Gateway(config.Config(), gsess, "nao", dds.Participant(domain),
                             robots.get("nao"))
        peer = dds.Participant(domain)
        cmd = peer.writer("cmd_vel", msgs.Twist)
        wait_for(cmd.get_matched_subscriptions, 20, what="cmd_vel matched")

        # the velocity reaches the daemon (query allowed both ways, the reply back)
        def moving():
            cmd.write(msgs.Twist(linear=msgs.Vector3(x=0.1)))
            time.sleep(0.05)  # noqa: paces the retries of a condition waited on below
            return d.ctl.speed_cmd > 0
        wait_for(moving, 20, every=0.2, what="the daemon's velocity from /cmd_vel")
        # the state and the bridge's samples reach the gateway
        state = dsess.declare_publisher("crawl/nao/state")
        sensors = bsess.declare_publisher("crawl/nao/bridge/sensors")
        nao, seq = robots.get("nao"), [0]

        def reads():
            seq[0] += 1
            state.put(json.dumps({"mode": "crawling", "odom": {"x": 0, "y": 0, "yaw_deg": 0,
                                                               "vx": 0, "wz": 0}}))
            z = np.zeros(nao.n_joints)
            sensors.put(protocol.encode_sensor(protocol.Sensor(
                seq=seq[0], stamp_ns=0, sim_time=seq[0] * 0.01, ack=0, q=z, dq=z,
                stiffness=z, imu_angle=np.zeros(3), gyro=np.zeros(3), acc=np.zeros(3))))
            return gw.counts["odom"] > 0 and gw.counts["joint_states"] > 0
        wait_for(reads, 20, every=0.1, what="state and sensor samples at the gateway")
        # the gateway's session gone (its process killed): the daemon drops the velocity
        gw.stop.set()
        gsess.close()
        wait_for(lambda: d.ctl.speed_cmd == 0.0, 5, what="velocity dropped on the token's loss")
        d.close()
    finally:
        for s in sessions:
            try:
                s.close()
            except Exception:
                pass
