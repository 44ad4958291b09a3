"""The study behind `crawld tune`: storage, sampler and pruner, which trials are this tuner's,
and the worker processes that run them.

A tuner is one `crawld tune` command on one host with one --out: its --trials N counts the
COMPLETE and PRUNED trials tagged with it (user attribute "tuner"), so the same command run
again after a kill runs only what is missing, and two tuners on one study make 2N. Trials a
killed tuner left RUNNING are failed when it comes back (its --out lock says no live copy
holds them); those of a tuner that never comes back are failed by Optuna's heartbeat.
"""

from __future__ import annotations

import multiprocessing
import signal
import socket
import time
from datetime import datetime
from pathlib import Path

import optuna
from optuna.trial import TrialState

HEARTBEAT_S = 10  # a RUNNING trial's heartbeat interval ...
GRACE_S = 60  # ... and how long without one before another tuner fails it
UNTAGGED_S = 2.0  # a live worker tags its new trial within milliseconds (Tagging.before_trial)
DONE = (TrialState.COMPLETE, TrialState.PRUNED)


def quiet() -> None:
    """Optuna's per-trial log lines and its warnings about the features used here on purpose
    (heartbeat: experimental; trial 0's fixed values may sit outside the searched range)."""
    import warnings

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message="Fixed parameter", module="optuna")


def storage_url(url: str) -> str:
    """The SQLAlchemy URL: plain postgresql:// goes through psycopg 3 (the driver we ship)."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix):]
    return url


def shown(url: str) -> str:
    """The URL without its password (it goes to stdout and JSON)."""
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy reads: RDBStorage will say so
        return url


def _with_tables(make, attempts: int = 5):
    """RDBStorage() creates Optuna's tables when missing. Two tuners starting together on a
    fresh PostgreSQL database both run CREATE TYPE/TABLE; the loser's fails with a duplicate
    (seen in tests/test_tune_postgres.py). The tables exist then: try again."""
    import time

    from sqlalchemy.exc import DBAPIError

    for i in range(attempts):
        try:
            return make()
        except DBAPIError:
            if i == attempts - 1:
                raise
            time.sleep(0.2 * (i + 1))  # let the winner's transaction commit


def make_storage(url: str) -> optuna.storages.RDBStorage:
    sqlite = url.startswith("sqlite")
    # SQLite: worker processes share one file, so wait for its lock instead of failing at
    # once, and let the driver emit no BEGIN of its own (see below)
    kwargs = ({"connect_args": {"timeout": 120, "isolation_level": None}} if sqlite
              else {"pool_pre_ping": True})
    storage = _with_tables(lambda: optuna.storages.RDBStorage(
        storage_url(url), engine_kwargs=kwargs, heartbeat_interval=HEARTBEAT_S,
        grace_period=GRACE_S))
    if sqlite:
        # Optuna's read-then-write steps (popping the enqueued trial 0: WAITING → RUNNING) rely
        # on SELECT ... FOR UPDATE, which SQLite ignores, and Python's driver begins the
        # transaction only at the write: two workers both popped trial 0 and one then failed
        # with "Cannot tell a COMPLETE trial". BEGIN IMMEDIATE takes the file's write lock
        # at the start of every transaction, so those steps run one process at a time.
        from sqlalchemy import event

        event.listen(storage.engine, "begin",
                     lambda conn: conn.exec_driver_sql("BEGIN IMMEDIATE"))
    return storage


class Tagging(optuna.samplers.BaseSampler):
    """A sampler that tags each trial with its tuner as the trial starts, before any physics
    (a tuner killed later leaves a RUNNING trial it knows is its own), and samples through
    the sampler it wraps."""

    def __init__(self, inner: optuna.samplers.BaseSampler, tuner: str):
        self.inner, self.tuner = inner, tuner

    def infer_relative_search_space(self, study, trial):
        return self.inner.infer_relative_search_space(study, trial)

    def sample_relative(self, study, trial, search_space):
        return self.inner.sample_relative(study, trial, search_space)

    def sample_independent(self, study, trial, name, distribution):
        return self.inner.sample_independent(study, trial, name, distribution)

    def before_trial(self, study, trial) -> None:
        study._storage.set_trial_user_attr(trial._trial_id, "tuner", self.tuner)
        self.inner.before_trial(study, trial)

    def after_trial(self, study, trial, state, values) -> None:
        self.inner.after_trial(study, trial, state, values)

    def reseed_rng(self) -> None:
        self.inner.reseed_rng()


def make_sampler(name: str, tuner: str | None = None) -> optuna.samplers.BaseSampler:
    if tuner is not None:
        return Tagging(make_sampler(name), tuner)
    if name == "tpe":
        # constant_liar: parallel workers do not all sample next to the same running trial
        return optuna.samplers.TPESampler(multivariate=True, constant_liar=True)
    # CMA-ES (through `cmaes`) from the middle of the ranges, σ0 a sixth of each (Optuna's)
    return optuna.samplers.CmaEsSampler(warn_independent_sampling=False)


def make_pruner() -> optuna.pruners.BasePruner:
    # the first five trials always finish, so the median means something
    return optuna.pruners.MedianPruner(n_startup_trials=5)


def tuner_id(out: str | Path) -> str:
    return f"{socket.gethostname()}:{Path(out).resolve()}"


def open_study(url: str, name: str, sampler: str, key: dict) -> tuple[optuna.Study, bool]:
    """(study, whether this call created it). Joining one made for another objective, ranges
    or runs is refused (its values would not compare with ours): ValueError naming what
    differs."""
    kw = dict(storage=make_storage(url), study_name=name, direction="maximize",
              sampler=make_sampler(sampler), pruner=make_pruner())
    try:
        study, created = optuna.create_study(**kw), True
    except optuna.exceptions.DuplicatedStudyError:  # made before, or by a tuner starting with us
        study, created = optuna.create_study(**kw, load_if_exists=True), False
    if study.direction != optuna.study.StudyDirection.MAXIMIZE:
        raise ValueError(f"--study {name}: that study minimizes; crawld tune maximizes")
    have = study.user_attrs.get("crawld")
    if have is None:
        study.set_user_attr("crawld", key)
    elif have != key:
        diff = sorted(k for k in set(have) | set(key) if have.get(k) != key.get(k))
        raise ValueError(f"--study {name}: made with other {', '.join(diff)} "
                         f"({'; '.join(f'{k}: {have.get(k)!r}' for k in diff)}); "
                         f"allowed: the same options, or another --study")
    return study, created


def mine(study: optuna.Study, tuner: str, states=DONE) -> list[optuna.trial.FrozenTrial]:
    return [t for t in study.get_trials(deepcopy=False, states=states)
            if t.user_attrs.get("tuner") == tuner]


def fail_left_running(study: optuna.Study, tuner: str) -> int:
    """Fail the trials a killed run of this tuner left RUNNING (none of ours is alive: the
    caller holds the --out lock). Returns how many."""
    n = sum(_fail(study, t) for t in mine(study, tuner, (TrialState.RUNNING,)))
    n += sum(_fail(study, t) for t in untagged(study))
    optuna.storages.fail_stale_trials(study)  # other tuners' dead ones, by heartbeat
    return n


def _fail(study: optuna.Study, t: optuna.trial.FrozenTrial) -> bool:
    try:
        study._storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL)
        return True
    except optuna.exceptions.UpdateFinishedTrialError:
        return False  # it finished or was failed meanwhile


def untagged(study: optuna.Study, after_s: float = UNTAGGED_S) -> list[optuna.trial.FrozenTrial]:
    """RUNNING trials still without a tuner once they are `after_s` old: a worker killed between
    creating its trial and tagging it (no heartbeat either, so Optuna never fails them). Waits
    for a young one to come of age first, so a live tuner's trial being tagged is left alone."""
    def running():
        return [t for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
                if "tuner" not in t.user_attrs]

    young = running()
    if not young:
        return []
    wait = after_s - (datetime.now() - max(t.datetime_start for t in young)).total_seconds()
    time.sleep(max(0.0, wait))  # Optuna stamps datetime_start with the local datetime.now()
    ids = {t._trial_id for t in young}
    return [t for t in running() if t._trial_id in ids]


def ensure_default(study: optuna.Study, values: dict, created: bool) -> None:
    """Trial 0 is the config in effect. The tuner that created the study enqueues it; a tuner
    joining one enqueues it again only when every copy failed (a killed run's), so two tuners
    starting together on one database make one default, not two."""
    if created:
        study.enqueue_trial(values, user_attrs={"default": True})
        return
    ours = [t for t in study.get_trials(deepcopy=False) if t.user_attrs.get("default")]
    if ours and all(t.state == TrialState.FAIL for t in ours):
        study.enqueue_trial(values, user_attrs={"default": True})


def default_trial(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    done = [t for t in study.get_trials(deepcopy=False, states=DONE) if t.user_attrs.get("default")]
    return min(done, key=lambda t: t.number) if done else None


def _die_with_parent() -> None:
    """A worker gets SIGKILL when its tuner dies, so no worker outlives a killed tuner (its
    RUNNING trial is then failed by the tuner's next run, not raced)."""
    import ctypes

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _stop_once(signum, _frame):
    # the first SIGINT/SIGTERM ends the trial (Optuna marks it FAIL, then we leave); later
    # ones are ignored so they cannot cut that bookkeeping short
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    raise KeyboardInterrupt


def _take(slots) -> bool:
    with slots.get_lock():
        if slots.value <= 0:
            return False
        slots.value -= 1
        return True


def work(spec, url: str, name: str, sampler: str, slots, events) -> None:
    """A worker process: trials, one at a time, while this tuner has slots left."""
    _die_with_parent()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop_once)
    from crawld.tools.tune.trial import Objective

    quiet()
    study = optuna.load_study(study_name=name, storage=make_storage(url),
                              sampler=make_sampler(sampler, spec.tuner), pruner=make_pruner())
    objective = Objective(spec)

    def tell(_study, t: optuna.trial.FrozenTrial) -> None:
        events.put((t.number, t.state.name, t.value, t.user_attrs.get("fell")))

    try:
        while _take(slots):
            # one trial per call: Optuna's heartbeat, stale-trial check and FAIL on error
            study.optimize(objective, n_trials=1, catch=(Exception,), callbacks=[tell],
                           gc_after_trial=False)
    except KeyboardInterrupt:
        pass


def start_workers(n: int, spec, url: str, name: str, sampler: str, slots: int):
    """n spawned worker processes (clean: no inherited threads, sessions or physics) sharing
    `slots` trials; returns (processes, event queue, the shared slot count: keep it referenced
    until the workers end, they open its semaphore by name)."""
    ctx = multiprocessing.get_context("spawn")
    shared, events = ctx.Value("i", slots), ctx.Queue()
    procs = [ctx.Process(target=work, args=(spec, url, name, sampler, shared, events),
                         name=f"crawld-tune-{i}") for i in range(n)]
    for p in procs:
        p.start()
    return procs, events, shared
