"""Scale-out on a real database: two `crawld tune` processes on one PostgreSQL study make 2 × N
trials, none lost and none counted twice. The test starts a PostgreSQL server of its own in a
temp folder on a free loopback port (as the `postgres` user: initdb refuses root) and always
stops it."""

from __future__ import annotations

import json
import os
import pwd
import shutil
import subprocess
import tempfile

import optuna
import pytest

from crawld.link.zsession import free_port
from tests.conftest import Proc

def _pg_bin() -> str:
    """CRAWLD_PG_BIN, else Debian's newest /usr/lib/postgresql/N/bin, else initdb's folder."""
    import glob

    if os.environ.get("CRAWLD_PG_BIN"):
        return os.environ["CRAWLD_PG_BIN"]
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"),
                   key=lambda p: int(p.split("/")[4]) if p.split("/")[4].isdigit() else 0)
    if found:
        return os.path.dirname(found[-1])
    which = shutil.which("initdb")
    return os.path.dirname(which) if which else "/usr/lib/postgresql/15/bin"


PG_BIN = _pg_bin()


def _as_postgres(*cmd: str, **kw) -> subprocess.CompletedProcess:
    """Run a server command as `postgres` when we are root (initdb refuses root)."""
    prefix = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    return subprocess.run([*prefix, *cmd], capture_output=True, text=True, timeout=120, **kw)


@pytest.fixture
def postgres():
    """A fresh PostgreSQL 15 on 127.0.0.1:<free port>, sockets in its own temp folder; yields a
    SQLAlchemy URL. Missing server binaries fail the test (CI installs them: .ci/run)."""
    for tool in ("initdb", "pg_ctl"):
        if not os.access(os.path.join(PG_BIN, tool), os.X_OK):
            pytest.fail(f"{PG_BIN}/{tool} not found: install Debian's postgresql (apt-get install "
                        f"postgresql) or point CRAWLD_PG_BIN at its bin folder")
    root = tempfile.mkdtemp(prefix="crawld-pg-")  # short: the Unix socket path must fit
    data, log = os.path.join(root, "data"), os.path.join(root, "server.log")
    if os.geteuid() == 0:
        pw = pwd.getpwnam("postgres")
        os.chown(root, pw.pw_uid, pw.pw_gid)
    port = free_port()
    started = False
    try:
        r = _as_postgres(f"{PG_BIN}/initdb", "-D", data, "-U", "postgres", "-A", "trust",
                         "--no-sync", "-E", "UTF8")
        assert r.returncode == 0, r.stdout + r.stderr
        opts = (f"-c listen_addresses=127.0.0.1 -p {port} -c unix_socket_directories={root} "
                "-c fsync=off -c max_connections=50")
        r = _as_postgres(f"{PG_BIN}/pg_ctl", "-D", data, "-l", log, "-o", opts, "-w", "-t", "60",
                         "start")
        started = r.returncode == 0
        assert started, r.stdout + r.stderr + (open(log).read() if os.path.exists(log) else "")
        yield f"postgresql://postgres@127.0.0.1:{port}/postgres"
    finally:
        if started:
            _as_postgres(f"{PG_BIN}/pg_ctl", "-D", data, "-m", "immediate", "-w", "stop")
        shutil.rmtree(root, ignore_errors=True)


@pytest.mark.slow
def test_two_tuners_on_one_postgresql_study_make_two_n_trials_none_lost_or_doubled(
        postgres, tmp_path):
    n = 3
    common = ["tune", "--param", "cpg.omega_stance=4:7", "--param", "cpg.omega_swing=10:16",
              "--objective", "speed", "--seconds", "5", "--seeds", "1", "--trials", str(n),
              "--workers", "1", "--storage", postgres, "--study", "shared", "--json"]
    tuners = [Proc(*common, "--out", str(tmp_path / name)) for name in ("a", "b")]
    try:
        codes = [t.p.wait(900) for t in tuners]
        outs = [t.output() for t in tuners]
    finally:
        for t in tuners:
            t.kill()
    assert codes == [0, 0], outs
    storage = optuna.storages.RDBStorage(postgres.replace("postgresql://",
                                                          "postgresql+psycopg://"))
    trials = optuna.load_study(study_name="shared", storage=storage).get_trials(deepcopy=False)
    assert all(t.state.name in ("COMPLETE", "PRUNED") for t in trials), [t.state for t in trials]
    assert len(trials) == 2 * n  # none lost, none run twice, none left running or waiting
    assert sorted(t.number for t in trials) == list(range(2 * n))
    tuner_of = [t.user_attrs["tuner"] for t in trials]
    assert sorted(tuner_of.count(k) for k in set(tuner_of)) == [n, n]  # each ran its own N
    assert sum(bool(t.user_attrs.get("default")) for t in trials) == 1  # one trial 0, not two
    results = [json.loads(o.strip().splitlines()[-1]) for o in outs]
    assert {r["study"] for r in results} == {"shared"}
    assert all(r["storage"].startswith("postgresql") for r in results)
    assert max(r["trials"] for r in results) == 2 * n  # the last to finish sees them all


def _open_storage(url: str, answers) -> None:
    from crawld.tools.tune import study as st

    try:
        st.quiet()
        st.make_storage(url)
        answers.put("ok")
    except Exception as e:  # the answer is the test's
        answers.put(f"{type(e).__name__}: {e}")


def test_tuners_starting_together_on_a_fresh_database_all_open_it(postgres):
    # all three run Optuna's CREATE TYPE/TABLE at once: the losers see a duplicate, then the
    # tables (without crawld's retry two of three failed, every time of four)
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    answers = ctx.Queue()
    workers = [ctx.Process(target=_open_storage, args=(postgres, answers)) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
    assert [answers.get(timeout=10) for _ in workers] == ["ok"] * 3
