"""Configuration: defaults that work, the shipped file, overrides and errors that name the key."""

import json
import os
import subprocess
import sys

import pytest

from crawld import config

from .conftest import ROOT, run_cli


def test_shipped_default_toml_states_exactly_the_built_in_defaults():
    assert config.load(f"{ROOT}/config/default.toml") == config.Config()


def test_paper_values_are_the_defaults_except_the_two_tuned_for_our_nao():
    c = config.Config()
    assert (c.cpg.a, c.cpg.b, c.cpg.c, c.cpg.mu, c.extended.gamma) == (2, 5, 100, 1, 0.1)
    # measured departures (docs/gait.md): F = 50 → 4.71, τ = 2.0 → 2.47
    assert (c.feedback.F, c.extended.tau) == (4.71, 2.47)


def test_set_overrides_are_typed_and_validated():
    c = config.load(None, ["cpg.omega_stance=6.5", "feedback.fast=false", "robot.name=nao2"])
    assert (c.cpg.omega_stance, c.feedback.fast, c.robot.name) == (6.5, False, "nao2")
    with pytest.raises(config.ConfigError) as e:
        config.load(None, ["cpg.mu=-1"])
    assert "cpg.mu = -1" in str(e.value) and "> 0" in str(e.value)
    with pytest.raises(config.ConfigError, match="expected section.key=value"):
        config.load(None, ["nonsense"])


def test_config_check_reports_every_error_with_key_value_and_range(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[cpg]\na = -3\nc = "x"\n[loop]\nrate_hz = 5000\nbogus = 1\n')
    r = run_cli("config", "check", str(bad))
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 4
    assert any("cpg.a = -3" in ln and "> 0" in ln for ln in lines)
    assert any("cpg.c = 'x'" in ln for ln in lines)
    assert any("loop.rate_hz = 5000" in ln and "<= 1000" in ln for ln in lines)
    assert any("loop.bogus" in ln and "Extra inputs" in ln for ln in lines)
    good = run_cli("config", "check", f"{ROOT}/config/default.toml")
    assert good.returncode == 0


def test_config_show_prints_the_effective_config_as_toml_or_json():
    r = run_cli("config", "show", "--json", "--set", "loop.rate_hz=500")
    assert r.returncode == 0
    assert json.loads(r.stdout)["loop"]["rate_hz"] == 500
    r = run_cli("config", "show")
    assert r.returncode == 0 and "[cpg]" in r.stdout and "omega_stance" in r.stdout


def test_bad_set_on_any_command_exits_1_naming_the_key():
    r = run_cli("sim", "--seconds", "1", "--set", "loop.rate_hz=1")
    assert r.returncode == 1 and "loop.rate_hz" in r.stderr


@pytest.mark.parametrize("given, expect", [(None, "0"), ("25", "25")])
def test_every_crawld_command_asks_the_rerun_allocator_to_purge_at_once_unless_told(given, expect):
    """MIMALLOC_PURGE_DELAY=0 keeps a serving daemon's RSS flat (docs/benchmarks.md); it must be
    in the environment before the Rerun bindings load, and a user's own value stays."""
    env = {k: v for k, v in os.environ.items() if k != "MIMALLOC_PURGE_DELAY"}
    if given is not None:
        env["MIMALLOC_PURGE_DELAY"] = given
    code = ("import os, sys; from crawld.tools.cli import main; main(['config', 'show']); "
            "print('rerun' in sys.modules, os.environ['MIMALLOC_PURGE_DELAY'])")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == f"False {expect}"


@pytest.mark.parametrize("content", [None, "{not json5"], ids=["missing", "not-json5"])
@pytest.mark.parametrize("command", [("ctl", "--timeout", "1", "status"),
                                     ("run", "--bridge", "sim")], ids=["ctl", "run"])
def test_an_unusable_zenoh_config_file_exits_1_naming_the_key_not_a_traceback(
        tmp_path, content, command):
    f = tmp_path / "zenoh.json5"
    if content is not None:
        f.write_text(content)
    r = run_cli(*command, "--set", f"zenoh.config_file={f}", timeout=60)
    assert r.returncode == 1, r.stderr
    assert f"config error: zenoh.config_file '{f}'" in r.stderr and "Traceback" not in r.stderr
