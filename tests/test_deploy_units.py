"""The systemd units: `systemd-analyze verify` accepts each one as installed (a prefix install
whose ExecStart binaries exist), warnings included, and the service contract holds."""

from __future__ import annotations

import configparser
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from crawld import config as cfgmod

from .conftest import ROOT

INSTALL = os.path.join(ROOT, "deploy", "install.sh")
UNITS = ["crawld.service", "crawld-router.service", "crawld-bridge@.service",
         "crawld-bridge@sim.service", "crawld-bridge@naoqi.service"]


def _systemd_analyze() -> str:
    """systemd-analyze, installing Debian's systemd package when it is missing."""
    found = shutil.which("systemd-analyze")
    if found:
        return found
    if shutil.which("apt-get") and os.geteuid() == 0:
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        subprocess.run(["apt-get", "update", "-qq"], env=env, capture_output=True, timeout=600)
        r = subprocess.run(["apt-get", "install", "-y", "-qq", "--no-install-recommends", "systemd"],
                           env=env, capture_output=True, text=True, timeout=900)
        found = shutil.which("systemd-analyze")
        if found:
            return found
        pytest.fail(f"apt-get install systemd did not provide systemd-analyze: {r.stderr[-500:]}")
    pytest.skip("!!! systemd-analyze missing and apt-get unavailable (or not root): "
                "UNITS NOT VERIFIED !!!")


def _install(prefix: Path, *args: str) -> Path:
    subprocess.run(["bash", INSTALL, "--prefix", str(prefix), "--no-venv", "--no-user", *args],
                   check=True, capture_output=True)
    # The venv is skipped: point its crawld at this checkout's so ExecStart= names a real one.
    venv_bin = prefix / "opt/crawld/venv/bin"
    venv_bin.mkdir(parents=True)
    crawld = Path(sys.executable).with_name("crawld")
    assert crawld.is_file(), f"{crawld} missing: is the dev venv installed?"
    (venv_bin / "crawld").symlink_to(crawld)
    (venv_bin / "python").symlink_to(sys.executable)
    units = prefix / "etc/systemd/system"
    for inst in ("sim", "naoqi", "lola"):
        shutil.copy(units / "crawld-bridge@.service", units / f"crawld-bridge@{inst}.service")
    return prefix


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    return _install(tmp_path_factory.mktemp("units"))


@pytest.fixture(scope="module")
def robot_host(tmp_path_factory) -> Path:
    """nao2's host in a lab of two robots: the one-robot install first, then the lab's."""
    prefix = tmp_path_factory.mktemp("lab-units")
    subprocess.run(["bash", INSTALL, "--prefix", str(prefix), "--no-venv", "--no-user"],
                   check=True, capture_output=True)
    return _install(prefix, "--robots", "nao1,nao2", "--robot", "nao2",
                    "--operators", "alice=nao1 bob=*", "--python", sys.executable)


def _verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([_systemd_analyze(), "verify", "--man=no", str(path)],
                          capture_output=True, text=True, timeout=120, cwd="/")


@pytest.mark.parametrize("unit", UNITS)
def test_systemd_analyze_verify_accepts_the_unit_without_a_warning(installed, unit):
    r = _verify(installed / "etc/systemd/system" / unit)
    assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr


@pytest.mark.parametrize("unit", UNITS)
def test_a_lab_robot_hosts_units_verify_without_a_warning(robot_host, unit):
    r = _verify(robot_host / "etc/systemd/system" / unit)
    assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr


@pytest.fixture(scope="module")
def lola_host(tmp_path_factory) -> Path:
    """A NAO V6 driven through LoLA, in a lab of one robot: `install.sh --bridge lola`."""
    return _install(tmp_path_factory.mktemp("lola-units"), "--bridge", "lola", "--robot", "v6",
                    "--python", sys.executable)


def test_a_lola_hosts_daemon_pulls_in_and_follows_the_lola_bridge_never_the_naoqi_one(lola_host):
    # the NAOqi bridge must not run beside the LoLA one (docs/naoqi.md): a daemon unit that
    # pulled in crawld-bridge@naoqi would start it on a V6; one ordered after naoqi's alone would
    # let the LoLA bridge ramp the stiffness off before the daemon's rest on a stop of both
    units = lola_host / "etc/systemd/system"
    for unit in ("crawld.service", "crawld-bridge@lola.service"):
        r = _verify(units / unit)
        assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr
    unit = _installed_unit(units / "crawld.service")
    assert "crawld-bridge@lola.service" in unit["Unit"]["Wants"].split()
    assert "crawld-bridge@lola.service" in unit["Unit"]["After"].split()
    start = unit["Service"]["ExecStart"].split()
    assert start[1:4] == ["run", "--bridge", "lola"], start
    assert start[start.index("--robot") + 1] == "v6", start  # the lab's rewrite still applies
    assert "naoqi" not in (units / "crawld.service").read_text()


def _user(json5: Path) -> str:
    return json.loads(json5.read_text())["transport"]["auth"]["usrpwd"]["user"]


def test_a_lab_robot_hosts_daemon_and_bridge_run_as_its_robot_users_that_the_router_knows(
        robot_host):
    zdir = robot_host / "etc/crawld/zenoh"
    users = {line.split(":", 1)[0] for line in (zdir / "users.txt").read_text().splitlines()}
    units = robot_host / "etc/systemd/system"
    for unit, argv0, who in (("crawld.service", "run", "daemon"),
                             ("crawld-bridge@sim.service", "bridge", "bridge")):
        start = _installed_unit(units / unit)["Service"]["ExecStart"].split()
        assert start[1] == argv0 and start[start.index("--robot") + 1] == "nao2", start
        conf = Path(start[start.index("--set") + 1].removeprefix("zenoh.config_file="))
        assert conf == zdir / f"{who}-nao2.json5" and conf.is_file(), start
        assert _user(conf) == f"{who}-nao2" and f"{who}-nao2" in users
    # the one-robot files, whose users the lab's users.txt has not, are gone
    assert not (zdir / "daemon.json5").exists() and not (zdir / "bridge.json5").exists()
    assert not (zdir / "operator.json5").exists()
    toml = cfgmod.load(str(robot_host / "etc/crawld/crawld.toml"))
    assert toml.zenoh.config_file == str(zdir / "daemon-nao2.json5")


def test_verify_does_catch_a_broken_unit(installed, tmp_path):
    bad = tmp_path / "crawld.service"
    text = (installed / "etc/systemd/system/crawld.service").read_text()
    bad.write_text(text.replace("venv/bin/crawld run", "venv/bin/no-such-crawld run")
                   .replace("WatchdogSec=2", "WatchdogSec=2\nRestartz=always"))
    r = _verify(bad)
    out = r.stdout + r.stderr
    assert "no-such-crawld" in out and "Restartz" in out


def _installed_unit(path) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(strict=False, interpolation=None)
    cp.optionxform = str
    cp.read(path)
    return cp


def _unit(name: str) -> configparser.ConfigParser:
    return _installed_unit(os.path.join(ROOT, "deploy/systemd", name))


def test_daemon_unit_is_a_watched_notify_service_of_an_unprivileged_rt_capable_user():
    svc = _unit("crawld.service")["Service"]
    assert svc["Type"] == "notify" and svc["NotifyAccess"] == "main"
    assert svc["WatchdogSec"] == "2" and svc["Restart"] == "on-failure"
    assert svc["User"] == "crawld" and svc["NoNewPrivileges"] == "yes"
    assert svc["ExecStart"] == ("/opt/crawld/venv/bin/crawld run --bridge naoqi "
                                "--config /etc/crawld/crawld.toml")
    assert "RestrictRealtime" not in svc  # it would forbid SCHED_FIFO
    assert svc["LimitMEMLOCK"] == "infinity"
    # The deployed config must not ask for more than the unit allows, or FIFO is refused.
    cfg = cfgmod.load(os.path.join(ROOT, "deploy/crawld.toml"))
    assert 0 < cfg.loop.rt_priority <= int(svc["LimitRTPRIO"])
    if cfg.loop.mlockall:
        assert svc["LimitMEMLOCK"] == "infinity"


def test_bridge_template_runs_the_instance_backend_with_the_bridge_identity():
    svc = _unit("crawld-bridge@.service")["Service"]
    assert svc["ExecStart"].startswith("/opt/crawld/venv/bin/crawld bridge %i ")
    assert "--set zenoh.config_file=/etc/crawld/zenoh/bridge.json5" in svc["ExecStart"]
    assert svc["User"] == "crawld" and "RestrictRealtime" not in svc


def test_the_daemon_is_ordered_after_its_bridge_so_a_stop_lies_the_robot_down_first():
    # systemd stops in the reverse of the start order: the daemon (its SIGTERM rest) before
    # the bridge (its SIGTERM stiffness ramp to 0)
    unit = _unit("crawld.service")["Unit"]
    assert "crawld-bridge@naoqi.service" in unit["Wants"].split()
    assert "crawld-bridge@naoqi.service" in unit["After"].split()


def test_every_service_needs_the_router_that_enforces_access_control():
    for name in ("crawld.service", "crawld-bridge@.service"):
        unit = _unit(name)["Unit"]
        assert "crawld-router.service" in unit["Requires"].split()
        assert "crawld-router.service" in unit["After"].split()
    assert _unit("crawld-router.service")["Service"]["Type"] == "notify"
