"""Issue 30: a daemon light enough for a NAO's 1 GB. With telemetry off it loads neither Rerun
nor matplotlib nor a physics engine; with daemon.jit = false not numba's LLVM either, and its
kernels, interpreted, compute what the compiled ones do, bit for bit. The ≤ 100 MB figure after a
minute of crawling is `crawld bench memory`'s (docs/benchmarks.md); here only a generous bound."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import endpoint, wait_for
from crawld.tools.benches.memory import libraries, memory

ROOT = Path(__file__).resolve().parents[1]
HEAVY = {"rerun", "matplotlib", "pybullet", "mujoco"}

# 300 crawling ticks through tick.crawl_step (measured x, the CPG, the map, the limits) from a
# fixed state, every output kept
PROBE = """
import sys
import numpy as np
from crawld.config import Config
from crawld.core import jit, safety, tick
from crawld.core.cpg import Cpg
from crawld.robots import NAO
assert jit.MODE == sys.argv[2] and (("numba" in sys.modules) == (jit.MODE == "numba"))
c = Config()
ref = Cpg(c.cpg, c.feedback)
x, y = np.array([0.3, -0.2, 0.1, -0.4]), np.array([-0.1, 0.25, 0.4, -0.3])
cp = tick.cpg_params(c.cpg, c.feedback)
cp[tick.C_STEPS], cp[tick.C_MEASURE] = 2, 1.0
cp[tick.C_OMEGA_STANCE], cp[tick.C_OMEGA_SWING] = c.cpg.omega_stance, c.cpg.omega_swing
m = np.array([c.cpg.omega_swing, c.cpg.mu, 0.1, 0.05, 0.9, 0.8, 0.1, 0.7])
p, posture, q = tick.map_params(c.extended), NAO.crawl(), NAO.crawl()
out, xm, rows = np.zeros(NAO.n_joints), np.zeros(4), []
step = safety.slew_step(NAO, 0.01, 1.0)
for _ in range(300):
    s = tick.crawl_step(x, y, ref.mu, *ref.coupling, cp, q, posture, p, NAO.map_index, m, q,
                        step, NAO.lower, NAO.upper, out, xm)
    q = out.copy()
    rows.append(np.concatenate([x, y, xm, out, [s]]))
np.save(sys.argv[1], np.array(rows))
"""


def _env(**extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("CRAWLD_JIT", None)
    env.update(extra)
    return env


def test_interpreted_kernels_compute_the_compiled_ticks_bit_for_bit(tmp_path):
    runs = {}
    for mode, env in (("numba", "numba"), ("plain", "0")):
        out = tmp_path / f"{mode}.npy"
        subprocess.run([sys.executable, "-c", PROBE, str(out), mode], env=_env(CRAWLD_JIT=env),
                       check=True, timeout=600)
        runs[mode] = np.load(out)
    assert runs["numba"].shape == (300, 4 + 4 + 4 + 26 + 1)
    assert np.all(runs["numba"][:, -1] == 0)  # every tick integrated and commanded
    assert runs["plain"].tobytes() == runs["numba"].tobytes()


@pytest.fixture
def daemon():
    """`crawld run --rerun off` (no bridge: it waits for one), stopped after the test."""
    procs = []

    def start(*sets: str) -> subprocess.Popen:
        argv = [sys.executable, "-m", "crawld", "run", "--robot", "lean", "--rerun", "off",
                "--listen", endpoint(), "--connect", endpoint()]
        for s in sets:
            argv += ["--set", s]
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                             env=_env(), cwd=ROOT)
        procs.append(p)
        wait_for(lambda: "crawld daemon ready" in p.stdout.readline() or p.poll() is not None,
                 timeout=600, every=0.0, what="the daemon's ready line")
        assert p.poll() is None, "the daemon exited"
        return p

    yield start
    for p in procs:
        p.terminate()
        p.wait(30)


def test_a_daemon_with_telemetry_off_loads_no_rerun_matplotlib_or_physics_engine(daemon):
    p = daemon()
    loaded = set(libraries(p.pid))
    assert not loaded & HEAVY, f"heavy modules mapped: {sorted(loaded & HEAVY)}"
    assert {"zenoh", "numpy"} <= loaded  # what it does use, found the same way


def test_a_daemon_without_jit_maps_no_llvm_and_stays_well_under_a_robots_memory(daemon):
    p = daemon("daemon.jit=false")
    loaded = set(libraries(p.pid))
    assert "llvmlite" not in loaded and not loaded & HEAVY
    assert memory(p.pid)["VmRSS"] < 150.0  # generous: bench memory measures ≈ 70 MB crawling
