"""`crawld tune` end to end on the default SQLite storage: a small real study writes its files
and JSON, its best.toml gives `crawld sim` the best trial's value, and a tuner killed with
SIGKILL resumes with the same command, losing no finished trial."""

from __future__ import annotations

import csv
import json
import os
import signal

import matplotlib.image as mpimg
import optuna
import pytest

from crawld.tools.tune import study as st
from tests.conftest import run_cli, wait_for

PARAMS = ("--param", "cpg.omega_stance=4:7", "--param", "cpg.omega_swing=10:16")
DONE = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)


def tune(out, *extra) -> list[str]:
    return ["tune", *PARAMS, "--objective", "speed", "--seconds", "5", "--out", str(out), *extra]


def load(out) -> optuna.Study:
    # crawld's own storage: it waits for the file's lock, and a table the tuner is creating
    # meanwhile is retried, not an error (a plain RDBStorage raced the tuner's CREATE TABLE)
    return optuna.load_study(study_name="crawld-tune",
                             storage=st.make_storage(f"sqlite:///{out / 'study.db'}"))


@pytest.mark.slow
def test_a_small_study_writes_its_files_and_best_toml_reproduces_the_best_value(tmp_path):
    out = tmp_path / "t1"
    r = run_cli(*tune(out, "--trials", "4", "--workers", "2", "--seeds", "1,2", "--json"),
                timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(res) == {"study", "storage", "trials", "best_value", "best_params",
                        "default_value"}
    assert res["study"] == "crawld-tune" and res["trials"] == 4
    assert res["storage"] == f"sqlite:///{out.resolve() / 'study.db'}"
    assert set(res["best_params"]) == {"cpg.omega_stance", "cpg.omega_swing"}
    assert res["best_value"] >= res["default_value"]
    assert "tune crawld-tune" in r.stderr and "best" in r.stderr  # the progress bar

    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert len(rows) == 4 and {x["state"] for x in rows} <= {"COMPLETE", "PRUNED"}
    trial0 = rows[0]  # the config in effect, enqueued first
    assert trial0["default"] == "True" and float(trial0["cpg.omega_stance"]) == 5.372
    assert float(trial0["value"]) == res["default_value"]
    for name in ("history.png", "importances.png", "parallel_coordinate.png"):
        assert mpimg.imread(out / name).shape[0] > 100, name

    study = load(out)
    best = study.best_trial
    assert [r["seed"] for r in best.user_attrs["runs"]] == [1, 2]  # per-seed summaries kept
    assert all(not r["fell"] for r in best.user_attrs["runs"])
    # the overlay `crawld sim --config` loads gives the same runs, so the same value
    speeds = []
    for seed in (1, 2):
        s = run_cli("sim", "--config", str(out / "best.toml"), "--seconds", "5", "--seed",
                    str(seed), "--json", timeout=300)
        assert s.returncode == 0, s.stderr
        speeds.append(json.loads(s.stdout.strip().splitlines()[-1])["steady_speed_mps"])
    assert speeds == [r["steady_speed_mps"] for r in best.user_attrs["runs"]]
    assert sum(speeds) / 2 == pytest.approx(res["best_value"], abs=1e-12)


@pytest.mark.slow
def test_a_tuner_killed_with_sigkill_resumes_with_the_same_command(tmp_path, procs):
    out = tmp_path / "t2"
    # trials of 12 s (the last --seconds wins; a few seconds of wall time each on the in-process
    # link): long enough that one is still running when another has finished, which 3 s were not
    args = tune(out, "--trials", "4", "--workers", "2", "--seeds", "1", "--seconds", "12")
    first = procs(*args)
    # kill it once a trial has finished and one started after it is running: the first two
    # start together and end together, so "one done, one running" among them had the second
    # finished by the kill (seen in CI), and the resume then had nothing left running to fail
    wait_for(lambda: (out / "study.db").exists(), timeout=120, every=0.5, what="the study file")

    def states():
        try:
            return [(t.number, t.state) for t in load(out).get_trials(deepcopy=False)]
        except KeyError:  # the file is there, the study not yet
            return []

    wait_for(lambda: (lambda s: any(st == optuna.trial.TrialState.COMPLETE for _, st in s)
                      and any(n >= 2 and st == optuna.trial.TrialState.RUNNING for n, st in s))(
                          states()),
             timeout=600, every=0.05, what="a finished trial and one started after it running")
    before = {t.number: t.value for t in load(out).get_trials(deepcopy=False, states=DONE)}
    os.kill(first.p.pid, signal.SIGKILL)  # the tuner alone: its workers die with it
    first.p.wait(30)

    r = run_cli(*args, "--json", timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "a killed run left running" in r.stderr
    study = load(out)
    done = study.get_trials(deepcopy=False, states=DONE)
    assert len(done) == 4 and json.loads(r.stdout.strip().splitlines()[-1])["trials"] == 4
    after = {t.number: t.value for t in done}
    assert all(after[n] == v for n, v in before.items())  # no finished trial lost or redone
    left = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,
                                                     optuna.trial.TrialState.WAITING))
    assert left == []  # the killed run's trials were failed, not left running
    assert sum(bool(t.user_attrs.get("default")) for t in done) == 1


@pytest.mark.slow
def test_ctrl_c_ends_the_running_trial_as_failed_writes_the_files_and_exits_130(tmp_path, procs):
    out = tmp_path / "t3"
    # more trials than it can run before the Ctrl-C (with 3, a loaded box's study reader once
    # missed every RUNNING state and the tuner ended on its own)
    tuner = procs(*tune(out, "--trials", "1000", "--workers", "1", "--seeds", "1"))

    def running():
        try:
            return any(t.state == optuna.trial.TrialState.RUNNING
                       for t in load(out).get_trials(deepcopy=False))
        except Exception:  # no file or no study yet (KeyError, OperationalError)
            return False

    wait_for(lambda: running() or tuner.p.poll() is not None, timeout=600, every=0.5,
             what="a running trial")
    assert tuner.p.poll() is None, tuner.output()
    os.killpg(tuner.p.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the whole group
    assert tuner.p.wait(120) == 130, tuner.output()
    text = tuner.output()
    assert "the same command resumes" in text
    assert not [t for t in load(out).get_trials(deepcopy=False)
                if t.state == optuna.trial.TrialState.RUNNING]
    assert (out / "trials.csv").exists()
