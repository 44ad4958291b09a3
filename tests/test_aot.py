"""Issue 30: the kernels compiled ahead of time (crawld.core.aot) compute what numba's JIT
computes, bit for bit, and a daemon using them maps no numba nor LLVM; a module built from
other sources is never loaded."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from crawld.core import aot
from crawld.tools.benches.memory import libraries, memory
from tests.test_memory import HEAVY, PROBE, _env, daemon  # noqa: F401 (daemon: a fixture)

# the other kernels through their callers: the heading estimator, the NAO's contact frames,
# the odometry built on them and the loop's percentiles, from fixed random inputs
PROBE_SENSORS = """
import sys
import numpy as np
from crawld.config import Config
from crawld.core import jit
from crawld.core.heading import HeadingEstimator
from crawld.core.odometry import Odometry
from crawld.daemon.percentiles import p50_p99
from crawld.robots import NAO
from crawld.robots.nao.contacts import contact_points
assert jit.MODE == sys.argv[2] and (("numba" in sys.modules) == (jit.MODE == "numba"))
rng = np.random.default_rng(30)
est = HeadingEstimator(Config().imu, 0.01)
odo = Odometry(np.full(4, 0.02), 0.01)
rows = []
for t in range(400):
    gyro, angle = rng.normal(0, 0.3, 3), rng.normal(0, 0.1, 3)
    est.update(gyro, angle, t < 50, 0.5 + t / 400)
    frames = contact_points(NAO.crawl() + rng.normal(0, 0.2, NAO.n_joints))
    odo.update(frames, rng.random(4) > 0.4, angle[0], angle[1], est.heading, 1.0)
    rows.append(np.concatenate([frames.ravel(), [est.heading, est.rate_mean, est.heading_mean,
                                                odo.x, odo.y, odo.vx, odo.wz]]))
ring, scratch = rng.integers(0, 10**7, 1000), np.zeros(1000, np.int64)
pct = [v for n in (1, 2, 7, 999, 1000) for v in p50_p99(ring, n, scratch)]
np.save(sys.argv[1], np.concatenate([np.array(rows).ravel(), pct]))
"""


@pytest.fixture(scope="module")
def built():
    """The AOT module for the current sources (make venv builds it; else built here, minutes)."""
    path, _ = aot.build()
    return path


def _outputs(tmp_path, probe: str, mode: str) -> np.ndarray:
    out = tmp_path / f"{mode}.npy"
    subprocess.run([sys.executable, "-c", probe, str(out), mode],
                   env=_env(CRAWLD_JIT=mode), check=True, timeout=600)
    return np.load(out)


@pytest.mark.parametrize("probe", [PROBE, PROBE_SENSORS], ids=["crawl_step", "sensors"])
def test_aot_kernels_compute_the_jit_ones_bit_for_bit(built, tmp_path, probe):
    ahead, jitted = _outputs(tmp_path, probe, "aot"), _outputs(tmp_path, probe, "numba")
    assert ahead.size > 1000 and np.isfinite(ahead).all()
    assert ahead.tobytes() == jitted.tobytes()


def test_a_stale_aot_module_is_never_loaded(built, tmp_path, monkeypatch):
    """A kernel source edited after the build changes the key: the module is passed over
    (numba's JIT instead), or refused when CRAWLD_JIT=aot asks for it."""
    import shutil
    from tests.conftest import ROOT
    shutil.copytree(f"{ROOT}/crawld", tmp_path / "crawld",
                    ignore=shutil.ignore_patterns("__pycache__"))
    check = "from crawld.core import jit; print(jit.MODE)"
    env = {**_env(), "PYTHONPATH": str(tmp_path)}

    def mode(**extra):
        return subprocess.run([sys.executable, "-c", check], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300, env={**env, **extra})

    assert mode().stdout.split() == ["aot"]  # the copy's sources are the build's
    src = tmp_path / "crawld" / "daemon" / "percentiles.py"
    src.write_text(src.read_text() + "\n# edited\n")
    assert mode().stdout.split() == ["numba"]
    r = mode(CRAWLD_JIT="aot")
    assert r.returncode != 0 and "python -m crawld.core.aot" in r.stderr


def test_a_daemon_with_aot_kernels_maps_no_llvm(built, daemon):  # noqa: F811
    p = daemon()  # the default: the AOT module, being current
    loaded = set(libraries(p.pid))
    assert "llvmlite" not in loaded and not loaded & HEAVY
    with open(f"/proc/{p.pid}/maps") as f:
        assert "/numba/" not in f.read()  # none of numba's own extension modules either
    assert memory(p.pid)["VmRSS"] < 150.0  # generous: bench memory measures the 60 s figure


def test_an_aot_kernel_refuses_an_array_of_another_dtype_naming_the_argument(built):
    """A pycc function reads whatever bytes it is given (numba's dispatcher would compile
    another specialization instead): crawld.core.jit checks each array first."""
    probe = """
import numpy as np
from crawld.core import jit, tick
assert jit.MODE == "aot"
a, out = np.zeros(4), np.full(4, 7.0)
for bad in (np.zeros(4, np.float32), np.zeros(4, np.int64), [0.0] * 4, np.zeros((2, 2))):
    try:
        tick.limit(a, a, np.ones(4), -np.ones(4), bad, out)
    except TypeError as e:
        assert "crawld.core.tick.limit: argument 4 must be a 1-d float64" in str(e), e
    else:
        raise AssertionError(f"{bad!r} accepted")
assert (out == 7.0).all()  # nothing written
tick.limit(a, a, np.ones(4), -np.ones(4), np.ones(8)[::2], out)  # a strided view is fine
print(out.tolist())
"""
    r = subprocess.run([sys.executable, "-c", probe], env=_env(CRAWLD_JIT="aot"),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split("\n")[0] == "[0.0, 0.0, 0.0, 0.0]"
