"""deploy/install.sh into temporary prefixes: where files land, idempotence, --uninstall,
edited configs kept, DESTDIR staging, upgrades, and (slow) the venv step."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from crawld import config as cfgmod

from .conftest import ROOT

INSTALL = os.path.join(ROOT, "deploy", "install.sh")

FILES = {  # documented in install.sh's header and docs/deploy.md, with modes
    "opt/crawld/MANIFEST": 0o644,
    "opt/crawld/bin/crawld-router": 0o755,
    "opt/crawld/share/doc/deploy.md": 0o644,
    "etc/crawld/crawld.toml": 0o644,
    "etc/crawld/zenoh/router.json5": 0o644,
    "etc/crawld/zenoh/daemon.json5": 0o640,
    "etc/crawld/zenoh/bridge.json5": 0o640,
    "etc/crawld/zenoh/operator.json5": 0o600,
    "etc/crawld/zenoh/users.txt": 0o640,
    "etc/crawld/zenoh/secrets.env": 0o600,
    "etc/systemd/system/crawld.service": 0o644,
    "etc/systemd/system/crawld-bridge@.service": 0o644,
    "etc/systemd/system/crawld-router.service": 0o644,
}


def install(*args, script=INSTALL, env=None) -> subprocess.CompletedProcess:
    r = subprocess.run(["bash", script, "--no-user", *map(str, args)], capture_output=True,
                       text=True, timeout=600, env={**os.environ, **(env or {})})
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def files(root: Path) -> dict[str, tuple]:
    """Every file under root: content hash, mode and mtime (a rewrite changes the mtime)."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and "venv" not in p.relative_to(root).parts:
            st = p.stat()
            out[str(p.relative_to(root))] = (hashlib.sha256(p.read_bytes()).hexdigest(),
                                             st.st_mode & 0o7777, st.st_mtime_ns)
    return out


def test_files_land_where_documented_with_paths_and_secrets_filled_in(tmp_path):
    install("--prefix", tmp_path, "--no-venv")
    got = files(tmp_path)
    assert {k: v[1] for k, v in got.items()} == FILES
    etc, opt = tmp_path / "etc/crawld", tmp_path / "opt/crawld"
    unit = (tmp_path / "etc/systemd/system/crawld.service").read_text()
    assert (f"ExecStart={opt}/venv/bin/crawld run --bridge naoqi --config {etc}/crawld.toml"
            in unit.splitlines())
    assert (opt / "bin/crawld-router").read_text().startswith(f"#!{opt}/venv/bin/python\n")
    secrets = dict(line.split("=", 1) for line in (etc / "zenoh/secrets.env").read_text().splitlines()
                   if not line.startswith("#"))
    assert set(secrets) == {"OPERATOR_PASSWORD", "DAEMON_PASSWORD", "BRIDGE_PASSWORD"}
    assert len(set(secrets.values())) == 3 and all(len(v) >= 24 for v in secrets.values())
    assert (etc / "zenoh/users.txt").read_text().splitlines() == [
        f"operator:{secrets['OPERATOR_PASSWORD']}", f"daemon:{secrets['DAEMON_PASSWORD']}",
        f"bridge:{secrets['BRIDGE_PASSWORD']}"]
    for name in ("router", "daemon", "bridge", "operator"):
        text = (etc / f"zenoh/{name}.json5").read_text()
        assert "_PASSWORD@" not in text and "/etc/crawld/" not in text.replace(str(etc), "")
        zenoh.Config.from_file(str(etc / f"zenoh/{name}.json5"))  # valid zenoh config
    router = zenoh.Config.from_file(str(etc / "zenoh/router.json5"))
    assert router.get_json("transport/auth/usrpwd/dictionary_file") == f'"{etc}/zenoh/users.txt"'
    cfg = cfgmod.load(etc / "crawld.toml")
    assert cfg.zenoh.config_file == f"{etc}/zenoh/daemon.json5"


def test_second_run_changes_nothing(tmp_path):
    install("--prefix", tmp_path, "--no-venv")
    before = files(tmp_path)
    r = install("--prefix", tmp_path, "--no-venv")
    assert "nothing changed" in r.stdout
    assert files(tmp_path) == before


def test_uninstall_removes_every_installed_file(tmp_path):
    install("--prefix", tmp_path, "--no-venv")
    install("--prefix", tmp_path, "--uninstall")
    assert files(tmp_path) == {}
    assert not (tmp_path / "opt/crawld").exists() and not (tmp_path / "etc/crawld").exists()
    r = install("--prefix", tmp_path, "--uninstall")  # nothing left: still fine
    assert "nothing installed" in r.stdout


LAB = ("--robots", "nao1,nao2", "--operators", "alice=nao1 bob=*", "--viewers", "carol",
       "--python", sys.executable)


def test_a_lab_install_has_credentials_per_robot_kept_across_runs_and_removed_by_uninstall(
        tmp_path):
    install("--prefix", tmp_path, "--no-venv", *LAB)
    z = tmp_path / "etc/crawld/zenoh"
    users = [line.split(":")[0] for line in (z / "users.txt").read_text().splitlines()]
    assert users == ["daemon-nao1", "bridge-nao1", "daemon-nao2", "bridge-nao2", "alice", "bob",
                     "carol"]
    router = json.loads((z / "router.json5").read_text())
    assert router["transport"]["auth"]["usrpwd"]["dictionary_file"] == str(z / "users.txt")
    policies = {p["id"]: p["rules"] for p in router["access_control"]["policies"]}
    assert all(r.endswith("@nao1") for r in policies["bridge-nao1"])
    assert {r.rsplit("@", 1)[1] for r in policies["alice"]} == {"nao1"}
    for f, mode in (("bridge-nao2.json5", 0o640), ("alice.json5", 0o600), ("users.txt", 0o640)):
        assert (z / f).stat().st_mode & 0o777 == mode, f
    before = files(tmp_path)
    r = install("--prefix", tmp_path, "--no-venv", *LAB)  # the same passwords: nothing changes
    assert "nothing changed" in r.stdout and files(tmp_path) == before
    install("--prefix", tmp_path, "--uninstall")
    assert files(tmp_path) == {}


def test_a_lab_install_refuses_an_operator_named_like_a_robots_daemon(tmp_path):
    r = subprocess.run(["bash", INSTALL, "--no-user", "--prefix", str(tmp_path), "--no-venv",
                        "--robots", "nao1,nao2", "--operators", "daemon-nao2=nao1",
                        "--python", sys.executable], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1 and "--operator daemon-nao2:" in r.stderr, r.stdout + r.stderr
    assert not (tmp_path / "etc/crawld/zenoh/daemon-nao1.json5").exists()


def test_a_lab_install_with_no_venv_and_a_python_without_crawlds_dependencies_says_so(tmp_path):
    bare = tmp_path / "bare"  # a Python with no site packages: no zenoh, no pydantic
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    r = subprocess.run(["bash", INSTALL, "--no-user", "--prefix", str(tmp_path / "p"),
                        "--no-venv", "--robots", "nao1", "--python", str(bare / "bin/python")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stdout + r.stderr
    assert "crawld acl needs a Python with crawld's dependencies" in r.stderr, r.stderr
    assert "--python" in r.stderr and not (tmp_path / "p/etc/crawld").exists()


def test_a_lab_install_without_robot_takes_the_first_robot_and_refuses_a_stranger(tmp_path):
    install("--prefix", tmp_path, "--no-venv", "--robots", "nao1,nao2",
            "--python", sys.executable)
    unit = (tmp_path / "etc/systemd/system/crawld.service").read_text()
    assert "--robot nao1 --set zenoh.config_file=" in unit and "daemon-nao1.json5" in unit
    r = subprocess.run(["bash", INSTALL, "--no-user", "--prefix", str(tmp_path / "b"),
                        "--no-venv", "--robots", "nao1,nao2", "--robot", "nao9"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 1 and "--robot nao9" in r.stderr and "allowed" in r.stderr, r.stderr


def test_an_edited_config_survives_reinstall_and_uninstall(tmp_path):
    install("--prefix", tmp_path, "--no-venv")
    toml = tmp_path / "etc/crawld/crawld.toml"
    edited = toml.read_text() + "\n[robot]\nname = \"nao2\"\n"
    toml.write_text(edited)
    r = install("--prefix", tmp_path, "--no-venv")
    assert toml.read_text() == edited
    assert (tmp_path / "etc/crawld/crawld.toml.new").is_file() and "edited locally" in r.stdout
    before = files(tmp_path)
    install("--prefix", tmp_path, "--no-venv")
    assert files(tmp_path) == before  # still idempotent with the conflict in place
    install("--prefix", tmp_path, "--uninstall")
    assert list(files(tmp_path)) == ["etc/crawld/crawld.toml"]
    assert toml.read_text() == edited


def test_destdir_stages_files_that_name_their_final_paths(tmp_path):
    stage = tmp_path / "stage"
    install("--no-venv", env={"DESTDIR": str(stage)})
    assert {k: v[1] for k, v in files(stage).items()} == FILES
    unit = (stage / "etc/systemd/system/crawld.service").read_text()
    assert ("ExecStart=/opt/crawld/venv/bin/crawld run --bridge naoqi --config "
            "/etc/crawld/crawld.toml") in unit.splitlines()
    assert str(stage) not in "".join(p.read_text() for p in stage.rglob("*") if p.is_file())
    install("--uninstall", env={"DESTDIR": str(stage)})
    assert files(stage) == {}


def test_upgrade_replaces_configs_nobody_edited(tmp_path):
    src = tmp_path / "src"
    for d in ("deploy", "config", "docs"):
        shutil.copytree(os.path.join(ROOT, d), src / d)
    script = str(src / "deploy/install.sh")
    prefix = tmp_path / "root"
    install("--prefix", prefix, "--no-venv", script=script)
    (src / "deploy/crawld.toml").write_text((src / "deploy/crawld.toml").read_text()
                                            + "\n[daemon]\nautostart = true\n")
    install("--prefix", prefix, "--no-venv", script=script)
    assert "autostart = true" in (prefix / "etc/crawld/crawld.toml").read_text()
    assert not (prefix / "etc/crawld/crawld.toml.new").exists()


def test_bad_options_are_refused_with_a_reason(tmp_path):
    r = subprocess.run(["bash", INSTALL, "--prefix", "relative/dir"], capture_output=True, text=True)
    assert r.returncode != 0 and "--prefix relative/dir: must be an absolute path" in r.stderr
    r = subprocess.run(["bash", INSTALL, "--frobnicate"], capture_output=True, text=True)
    assert r.returncode != 0 and "unknown option --frobnicate" in r.stderr
    r = subprocess.run(["bash", INSTALL, "--prefix", str(tmp_path), "--bridge", "ros"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "--bridge ros: allowed: naoqi, lola, sim, mujoco" in r.stderr
    assert not (tmp_path / "etc").exists()  # refused before anything is written


@pytest.mark.slow
def test_venv_is_created_with_crawld_and_left_alone_on_the_second_run(tmp_path):
    # The venv step itself: crawld without its (large) dependencies, built offline from a
    # prefetched build backend so only this prefetch needs the package index.
    wheels = tmp_path / "wheels"
    fetch = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", "-d",
                            str(wheels), "setuptools>=68"], capture_output=True, text=True,
                           timeout=300)
    if fetch.returncode != 0:
        pytest.skip(f"PACKAGE INDEX UNREACHABLE, venv step untested: {fetch.stderr[-300:]}")
    # A snapshot of the source: the second run must see the same tree to skip the reinstall.
    src = tmp_path / "src"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", ".venv", ".git")
    for d in ("crawld", "bridges", "deploy", "config", "docs"):
        shutil.copytree(os.path.join(ROOT, d), src / d, ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        if os.path.exists(os.path.join(ROOT, name)):
            shutil.copy(os.path.join(ROOT, name), src / name)
    prefix = tmp_path / "root"
    args = ("--prefix", prefix, "--pip-args", f"--no-deps --no-index --find-links {wheels}")
    script = str(src / "deploy/install.sh")
    install(*args, script=script)
    venv = prefix / "opt/crawld/venv"
    assert (venv / "bin/crawld").is_file() and (venv / ".crawld-source").is_file()
    r = subprocess.run([str(venv / "bin/python"), "-c",
                        "import importlib.metadata as m; print(m.version('crawld'))"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "0.1.0"
    stamp = (venv / ".crawld-source").stat().st_mtime_ns
    assert "nothing changed" in install(*args, script=script).stdout
    assert (venv / ".crawld-source").stat().st_mtime_ns == stamp
    install("--prefix", prefix, "--uninstall", script=script)
    assert not venv.exists() and files(prefix) == {}
