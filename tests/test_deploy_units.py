"""The systemd units: `systemd-analyze verify` accepts each one as installed (a prefix install
whose ExecStart binaries exist), warnings included, and the service contract holds."""

from __future__ import annotations

import configparser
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


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    prefix = tmp_path_factory.mktemp("units")
    subprocess.run(["bash", INSTALL, "--prefix", str(prefix), "--no-venv", "--no-user"],
                   check=True, capture_output=True)
    # The venv is skipped: point its crawld at this checkout's so ExecStart= names a real one.
    venv_bin = prefix / "opt/crawld/venv/bin"
    venv_bin.mkdir(parents=True)
    crawld = Path(sys.executable).with_name("crawld")
    assert crawld.is_file(), f"{crawld} missing: is the dev venv installed?"
    (venv_bin / "crawld").symlink_to(crawld)
    (venv_bin / "python").symlink_to(sys.executable)
    units = prefix / "etc/systemd/system"
    for inst in ("sim", "naoqi"):
        shutil.copy(units / "crawld-bridge@.service", units / f"crawld-bridge@{inst}.service")
    return prefix


def _verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([_systemd_analyze(), "verify", "--man=no", str(path)],
                          capture_output=True, text=True, timeout=120, cwd="/")


@pytest.mark.parametrize("unit", UNITS)
def test_systemd_analyze_verify_accepts_the_unit_without_a_warning(installed, unit):
    r = _verify(installed / "etc/systemd/system" / unit)
    assert r.returncode == 0 and r.stdout + r.stderr == "", r.stdout + r.stderr


def test_verify_does_catch_a_broken_unit(installed, tmp_path):
    bad = tmp_path / "crawld.service"
    text = (installed / "etc/systemd/system/crawld.service").read_text()
    bad.write_text(text.replace("venv/bin/crawld run", "venv/bin/no-such-crawld run")
                   .replace("WatchdogSec=2", "WatchdogSec=2\nRestartz=always"))
    r = _verify(bad)
    out = r.stdout + r.stderr
    assert "no-such-crawld" in out and "Restartz" in out


def _unit(name: str) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(strict=False, interpolation=None)
    cp.optionxform = str
    cp.read(os.path.join(ROOT, "deploy/systemd", name))
    return cp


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


def test_every_service_needs_the_router_that_enforces_access_control():
    for name in ("crawld.service", "crawld-bridge@.service"):
        unit = _unit(name)["Unit"]
        assert "crawld-router.service" in unit["Requires"].split()
        assert "crawld-router.service" in unit["After"].split()
    assert _unit("crawld-router.service")["Service"]["Type"] == "notify"
