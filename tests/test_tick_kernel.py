"""The compiled crawling tick (crawld.core.tick) computes what the readable functions define:
extended.measured_x, extended.joint_targets, the engage blend and safety.limit. Bit for bit,
except that eq 8's exponential is libm's in the kernel and NumPy's own SIMD exp in the readable
map (they differ by one ulp for a few per cent of arguments on an AVX-512 machine): with the
Gaussians on, the two agree to a few ulp of a radian, checked at 1e-14 rad."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crawld.core import extended, safety, tick
from crawld.robots import NAO as robot
from crawld.config import ExtendedConfig

N = robot.n_joints
JOINTS = robot.map_index
DT = 0.01

cells = st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4).map(np.array)
joint_vectors = st.lists(st.floats(-2.2, 2.2), min_size=N, max_size=N).map(np.array)
phase = st.sampled_from(["swing", "x", "y"])


@st.composite
def extended_configs(draw, gaussians: bool = True):
    knee = st.one_of(st.just(0.0), st.floats(0.0, 0.5))
    return ExtendedConfig(
        shoulder_amp=draw(st.floats(0.0, 1.0)), hip_amp=draw(st.floats(0.0, 1.0)),
        gamma=draw(st.floats(0.0, 10.0)), tau=draw(st.floats(0.1, 100.0)),
        elbow_gain=draw(st.floats(0.0, 100.0)) if gaussians else 0.0,
        shoulder_roll_amp=draw(st.floats(0.0, 0.5)), shoulder_roll_phase=draw(phase),
        hip_roll_amp=draw(st.floats(0.0, 0.25)), hip_roll_phase=draw(phase),
        knee_lift_roll=draw(knee) if gaussians else 0.0,
        knee_lift_knee=draw(knee) if gaussians else 0.0,
        knee_lift_tau=draw(st.floats(0.1, 100.0)))


@st.composite
def ticks(draw, gaussians: bool = True):
    """A crawling tick's inputs: cells, posture, config, ω, μ, Al/Ar, stride, arm sweep, engage,
    q_prev."""
    return dict(
        x=draw(cells), y=draw(cells),
        posture=robot.crawl() + draw(joint_vectors) * 0.2,
        cfg=draw(extended_configs(gaussians)), omega=draw(st.floats(0.01, 40.0)),
        mu=draw(st.floats(0.1, 4.0)), al=draw(st.floats(0.0, 0.25)), ar=draw(st.floats(0.0, 0.25)),
        stride=(draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1.0))),
        sweep=draw(st.one_of(st.just(0.0), st.floats(-0.2, 0.2))),
        engage=draw(st.one_of(st.just(1.0), st.floats(0.0, 1.0))),
        q_prev=draw(joint_vectors), scale=draw(st.floats(0.01, 1.0)))


def readable(t) -> np.ndarray:
    """The tick as controller.py computed it before the kernel: pure functions in NumPy."""
    q = extended.joint_targets(robot, t["x"], t["y"], t["posture"], t["cfg"], t["omega"], t["mu"],
                               t["al"], t["ar"], t["stride"], t["sweep"])
    q = t["posture"] + t["engage"] * (q - t["posture"])
    return safety.limit(robot, q, t["q_prev"], safety.slew_step(robot, DT, t["scale"]))


def compiled(t) -> np.ndarray:
    out = np.full(N, np.nan)
    tick.crawl_command(t["x"], t["y"], t["posture"], tick.map_params(t["cfg"]), JOINTS,
                       t["omega"], t["mu"], t["al"], t["ar"], *t["stride"], t["sweep"], t["engage"],
                       t["q_prev"], safety.slew_step(robot, DT, t["scale"]), robot.lower, robot.upper,
                       out)
    return out


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(a.view(np.int64), b.view(np.int64))


@settings(max_examples=300, deadline=None)
@given(ticks(gaussians=False))
def test_kernel_matches_readable_map_bit_for_bit_where_no_exponential_enters(t):
    assert same_bits(compiled(t), readable(t))


@settings(max_examples=300, deadline=None)
@given(ticks())
def test_kernel_matches_readable_map_to_an_ulp_of_the_exponential(t):
    np.testing.assert_allclose(compiled(t), readable(t), rtol=0, atol=1e-14)


@settings(max_examples=300, deadline=None)
@given(ticks())
def test_kernel_never_leaves_the_joint_range_or_the_slew_limit(t):
    q = compiled(t)
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    inside = (t["q_prev"] >= robot.lower) & (t["q_prev"] <= robot.upper)  # else: back into it
    step = np.abs(q - t["q_prev"])[inside]
    assert np.all(step <= safety.slew_step(robot, DT, t["scale"])[inside] + 1e-12)


@settings(max_examples=300, deadline=None)
@given(joint_vectors, st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0),
       st.floats(0.0, 1.0), extended_configs())
def test_kernel_measured_x_matches_readable_bit_for_bit(q, kl, kr, sa, ha, cfg):
    cfg = cfg.model_copy(update={"shoulder_amp": sa, "hip_amp": ha})  # 0 included: the 1e-6 floor
    p = robot.crawl()
    out = np.full(4, np.nan)
    tick.measured_x(q, p, tick.map_params(cfg), JOINTS, kl, kr, out)
    assert same_bits(out, extended.measured_x(robot, q, p, cfg, (kl, kr)))


@settings(max_examples=300, deadline=None)
@given(joint_vectors, joint_vectors, st.floats(0.001, 1.0))
def test_kernel_limit_matches_safety_limit_bit_for_bit(q_new, q_prev, scale):
    step = safety.slew_step(robot, DT, scale)
    out = np.full(N, np.nan)
    tick.limit(q_new, q_prev, step, robot.lower, robot.upper, out)
    assert same_bits(out, safety.limit(robot, q_new, q_prev, step))


def test_a_nan_target_stays_nan_so_the_protocol_refuses_it():
    q_new = robot.crawl().copy()
    q_new[3] = math.nan
    out = np.zeros(N)
    tick.limit(q_new, robot.crawl(), safety.slew_step(robot, DT, 1.0), robot.lower, robot.upper, out)
    assert math.isnan(out[3]) and np.isnan(safety.limit(robot, q_new, robot.crawl(),
                                                        safety.slew_step(robot, DT, 1.0))[3])


def test_the_defaults_crawl_through_the_kernel_as_through_the_readable_map():
    """A whole default gait cycle on the unit circle, the engage ramp included."""
    t = dict(posture=robot.crawl(), cfg=ExtendedConfig(), omega=13.734, mu=1.0, al=0.141,
             ar=0.141, stride=(1.0, 1.0), sweep=0.0, scale=1.0)
    q_prev = robot.crawl().copy()
    for k, theta in enumerate(np.linspace(0, 2 * math.pi, 200)):
        phases = theta + np.array([0.0, math.pi, math.pi, 0.0])
        t.update(x=np.cos(phases), y=np.sin(phases), engage=min(1.0, k / 100), q_prev=q_prev)
        q = compiled(t)
        np.testing.assert_allclose(q, readable(t), rtol=0, atol=1e-14)
        q_prev = q


def test_buffers_never_hand_out_the_array_the_tick_reads_as_q_prev():
    b = tick.Buffers(robot.n_joints)
    first = b.other_than(None)
    second = b.other_than(first)
    assert second is not first and b.other_than(second) is first


def _step_inputs(cfg, x, y, q_meas, speed, steps, measured):
    from crawld.config import Config
    c = Config()
    cp = tick.cpg_params(c.cpg, c.feedback)
    cp[tick.C_STEPS], cp[tick.C_MEASURE] = steps, measured
    cp[tick.C_OMEGA_STANCE], cp[tick.C_OMEGA_SWING] = speed * c.cpg.omega_stance, speed * c.cpg.omega_swing
    return c, cp


@settings(max_examples=60, deadline=None)
@given(cells, cells, joint_vectors, st.floats(0.05, 1.6), st.integers(0, 12), st.booleans(),
       st.floats(0.5, 1.0), st.floats(0.5, 1.0), st.floats(0.0, 0.25), st.floats(0.0, 0.25),
       extended_configs())
def test_crawl_step_is_measured_x_then_cpg_advance_then_the_map_bit_for_bit(
        x, y, q_meas, speed, steps, measured, kl, kr, al, ar, cfg):
    from crawld.core.cpg import Cpg
    c, cp = _step_inputs(cfg, x, y, q_meas, speed, steps, measured)
    posture, p, q_prev = robot.crawl(), tick.map_params(cfg), robot.crawl()
    max_step = safety.slew_step(robot, DT, 1.0)
    # the separate calls, as the controller made them before crawl_step
    ref = Cpg(c.cpg, c.feedback, x0=x, y0=y)
    xm_ref = np.zeros(4)
    tick.measured_x(q_meas, posture, p, JOINTS, kl, kr, xm_ref)
    status = ref._integrate(steps, speed, xm_ref if measured else ref._none, measured) if steps else 0
    out_ref = np.zeros(N)
    omega = c.cpg.omega_swing * speed
    tick.crawl_command(ref.x, ref.y, posture, p, JOINTS, omega, c.cpg.mu, al, ar, kl, kr, 0.1, 0.7,
                       q_prev, max_step, robot.lower, robot.upper, out_ref)
    # one call
    xs, ys, xm, out = x.copy(), y.copy(), np.zeros(4), np.zeros(N)
    m = np.array([omega, c.cpg.mu, al, ar, kl, kr, 0.1, 0.7])
    got = tick.crawl_step(xs, ys, ref.mu, *ref.coupling, cp, q_meas, posture, p, JOINTS, m, q_prev,
                          max_step, robot.lower, robot.upper, out, xm)
    assert got == status
    if status == 0:
        assert xs.tobytes() == ref.x.tobytes() and ys.tobytes() == ref.y.tobytes()
        assert out.tobytes() == out_ref.tobytes()
    if measured:
        assert xm.tobytes() == xm_ref.tobytes()


PROBE = """
import numpy as np
from crawld.config import Config
from crawld.core import tick
from crawld.robots import NAO
c = Config()
cp = tick.cpg_params(c.cpg, c.feedback)
cp[tick.C_STEPS], cp[tick.C_OMEGA_STANCE], cp[tick.C_OMEGA_SWING] = 1, 1.0, 1.0
n, x = NAO.n_joints, np.full(4, 0.5)
m = np.array([1.0, 1.0, 0.2, 0.2, 1.0, 1.0, 0.0, 1.0])
print(tick.crawl_step(x, x.copy(), np.ones(4), np.zeros((4, 4)), np.zeros((4, 4)), cp, NAO.crawl(),
                      NAO.crawl(), tick.map_params(c.extended), NAO.map_index, m, NAO.crawl(),
                      np.ones(n), NAO.lower, NAO.upper, np.zeros(n), np.zeros(4)))
"""


def test_crawl_step_does_not_run_a_stale_cached_cpg_after_cpg_py_changes(tmp_path):
    """numba's cache of crawl_step is keyed on tick.py alone (numba#1833): the CPG it inlines
    must still be the one cpg.py holds now."""
    import shutil
    import subprocess
    import sys
    from .conftest import ROOT
    shutil.copytree(f"{ROOT}/crawld", tmp_path / "crawld",
                    ignore=shutil.ignore_patterns("__pycache__"))

    def probe():
        r = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300, env={**__import__("os").environ,
                                                        "PYTHONPATH": str(tmp_path)})
        assert r.returncode == 0, r.stderr[-2000:]
        return int(r.stdout.split()[-1])

    assert probe() == 0  # OK, and crawl_step now cached
    src = tmp_path / "crawld" / "core" / "cpg.py"
    text = src.read_text()
    tail = "            return NOT_FINITE\n    return OK\n"
    assert tail in text
    src.write_text(text.replace(tail, "            return NOT_FINITE\n    return NOT_FINITE\n"))
    assert probe() == 2  # the changed integrate, not the cached one
