"""The default SQLite storage under several worker processes: an enqueued trial is run by one
worker only (SQLite ignores SELECT ... FOR UPDATE; crawld.tools.tune.study begins every
transaction IMMEDIATE so Optuna's pop of a waiting trial cannot race)."""

from __future__ import annotations

import multiprocessing

import optuna

from crawld.tools.tune import study as st


def _worker(url: str, n: int) -> None:
    st.quiet()
    study = optuna.load_study(study_name="race", storage=st.make_storage(url))
    study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=n)


def test_parallel_workers_on_sqlite_run_each_enqueued_trial_once(tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    st.quiet()
    study = optuna.create_study(storage=st.make_storage(url), study_name="race",
                                direction="maximize")
    for i in range(12):
        study.enqueue_trial({"x": i / 12})
    ctx = multiprocessing.get_context("spawn")
    workers = [ctx.Process(target=_worker, args=(url, 4)) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
    assert [w.exitcode for w in workers] == [0, 0, 0]
    trials = study.get_trials(deepcopy=False)
    assert len(trials) == 12 and all(t.state.name == "COMPLETE" for t in trials)
    assert sorted(t.params["x"] for t in trials) == [i / 12 for i in range(12)]


def test_a_trial_its_killed_worker_never_tagged_is_failed_but_another_tuners_is_not(tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    st.quiet()
    study = optuna.create_study(storage=st.make_storage(url), study_name="orphan",
                                direction="maximize")
    storage = study._storage
    sid = study._study_id
    untagged = storage.create_new_trial(sid)  # created, then SIGKILL before Tagging.before_trial
    other = storage.create_new_trial(sid)
    storage.set_trial_user_attr(other, "tuner", "other-host:/out")
    ours = storage.create_new_trial(sid)
    storage.set_trial_user_attr(ours, "tuner", "this-host:/out")
    assert st.fail_left_running(study, "this-host:/out") == 2
    state = {t._trial_id: t.state.name for t in study.get_trials(deepcopy=False)}
    assert state == {untagged: "FAIL", other: "RUNNING", ours: "FAIL"}
