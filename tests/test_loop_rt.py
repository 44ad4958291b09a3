"""Real-time set-up of the loop thread (one honest log line, never a crash) and the GC guard.
Scheduling changes run in child processes so this test process keeps its normal policy."""

import gc
import json
import os
import subprocess
import sys
import weakref

import pytest

from crawld.config import LoopConfig
from crawld.rt import gc_guard, realtime_setup

from .conftest import ROOT

CHILD = """
import json, os, resource, sys
from crawld.config import LoopConfig
from crawld.rt import leave_realtime, realtime_setup
import threading
cfg = LoopConfig(**json.loads(sys.argv[1]))
if sys.argv[2] == "unprivileged":
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
    if os.geteuid() == 0:  # root keeps CAP_SYS_NICE: become nobody to lose it
        os.setgroups([]); os.setgid(65534); os.setuid(65534)
line = realtime_setup(cfg)
helper = {}
def run_helper():
    helper["inherited"] = os.sched_getscheduler(0)
    leave_realtime()
    helper["after"] = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
t = threading.Thread(target=run_helper); t.start(); t.join()
print(json.dumps({"line": line, "policy": os.sched_getscheduler(0),
                  "cpus": sorted(os.sched_getaffinity(0)), "helper": helper}))
"""


def _child(cfg: dict, mode: str) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cfg), mode], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_refusals_are_named_with_their_reason_in_one_line_and_nothing_raises():
    out = _child({"rt_priority": 10, "cpu": 1023, "mlockall": True}, "unprivileged")
    line = out["line"]
    assert "\n" not in line and line.startswith("realtime: ")
    assert "SCHED_FIFO 10 refused (EPERM)" in line
    assert "cpu 1023 pin refused (EINVAL)" in line  # no such CPU on this machine
    assert "mlockall refused (E" in line
    assert out["policy"] == os.SCHED_OTHER


def test_granted_fifo_and_pinning_apply_to_the_calling_thread_and_helpers_can_leave_them():
    if os.geteuid() != 0:
        pytest.skip("needs root (or CAP_SYS_NICE) to be granted SCHED_FIFO")
    out = _child({"rt_priority": 1, "cpu": 0}, "as-is")
    if "refused" in out["line"]:
        pytest.skip(f"this container refuses real-time scheduling even to root: {out['line']}")
    assert "SCHED_FIFO 1 granted" in out["line"] and "cpu 0 pinned" in out["line"]
    assert out["policy"] == os.SCHED_FIFO
    assert out["cpus"] == [0]
    # A thread started afterwards inherits both; leave_realtime gives it back the normal ones.
    assert out["helper"]["inherited"] == os.SCHED_FIFO
    assert out["helper"]["after"] == [os.SCHED_OTHER, list(range(os.cpu_count()))]


LOCK_CHILD = """
import json, mmap
from crawld.config import LoopConfig
from crawld.rt import realtime_setup
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 1024
# mapped and never touched, as most of a library or a thread's malloc arena is
untouched = mmap.mmap(-1, 256 << 20)
before = status("VmRSS:")
line = realtime_setup(LoopConfig(rt_priority=0, mlockall=True))
print(json.dumps({"line": line, "before": before, "after": status("VmRSS:")}))
"""


def _granted(script: str) -> dict:
    """Run a child script printing JSON with its realtime_setup line; skip if refused here."""
    r = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if "refused" in out["line"]:
        pytest.skip(f"not granted here: {out['line']}")
    return out


def test_mlockall_locks_pages_as_touched_and_does_not_make_every_mapping_resident():
    out = _granted(LOCK_CHILD)
    assert "mlockall granted (on fault)" in out["line"]
    # a plain mlockall would make the 256 MB mapping resident at once
    assert out["after"] < out["before"] + 50, out


HELPERS_CHILD = """
import json, os, threading
from crawld.config import LoopConfig
from crawld.rt import leave_realtime, realtime_setup
started, done = threading.Event(), threading.Event()
tid = {}
def idle():
    tid["before"] = threading.get_native_id()
    started.set()
    done.wait()
t = threading.Thread(target=idle); t.start(); started.wait()
line = realtime_setup(LoopConfig(rt_priority=10, helper_rt_priority=5))
before = (os.sched_getscheduler(tid["before"]), os.sched_getparam(tid["before"]).sched_priority)
after = {}
def later():  # started by the loop thread afterwards: inherits FIFO 10, steps down to 5
    leave_realtime(5)
    after["policy"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
u = threading.Thread(target=later); u.start(); u.join(); done.set(); t.join()
print(json.dumps({"line": line, "existing": before, "started_later": after["policy"],
                  "loop": [os.sched_getscheduler(0), os.sched_getparam(0).sched_priority]}))
"""


def test_helper_threads_run_fifo_below_the_loop_so_a_gil_holder_is_not_preempted():
    out = _granted(HELPERS_CHILD)
    assert "helper threads SCHED_FIFO 5" in out["line"]
    assert out["loop"] == [os.SCHED_FIFO, 10]
    assert out["existing"] == [os.SCHED_FIFO, 5] and out["started_later"] == [os.SCHED_FIFO, 5]


@pytest.mark.parametrize("helper", [10, 40])
def test_helpers_at_or_above_the_loop_are_refused_naming_the_field(helper):
    with pytest.raises(ValueError, match=r"helper_rt_priority = %d: allowed: 0, or 1 … rt_priority − 1 = 9" % helper):
        LoopConfig(rt_priority=10, helper_rt_priority=helper)


def test_helpers_stay_sched_other_when_the_loop_itself_is_refused_fifo():
    out = _child({"rt_priority": 10, "helper_rt_priority": 5}, "unprivileged")
    assert "SCHED_FIFO 10 refused" in out["line"]
    assert "helpers SCHED_OTHER (the loop is not SCHED_FIFO)" in out["line"]


def test_a_loop_that_is_not_real_time_keeps_its_helpers_sched_other_too():
    # the deployed config's helpers with `--set loop.rt_priority=0` (as tests and users do)
    from crawld.rt import helper_priority
    cfg = LoopConfig(rt_priority=0, helper_rt_priority=30, mlockall=False, gc_freeze=False)
    assert helper_priority(cfg) == 0
    assert "helper" not in realtime_setup(cfg)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_nothing_configured_changes_nothing_and_says_so():
    line = realtime_setup(LoopConfig(rt_priority=0, cpu=-1, mlockall=False, gc_freeze=False,
                                     gil_switch_us=5000))
    assert line == "realtime: SCHED_OTHER (rt_priority 0), gc left on, GIL switch 5000 µs"
    assert sys.getswitchinterval() == pytest.approx(0.005)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


class _Node:
    pass


def _cycle() -> weakref.ref:
    a, b = _Node(), _Node()
    a.other, b.other = b, a
    return weakref.ref(a)


def test_gc_guard_keeps_cycles_until_the_explicit_collect_then_restores_the_gc():
    assert gc.isenabled()
    with gc_guard(True) as guard:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        ref = _cycle()
        junk = [[i] for i in range(50_000)]  # would trigger generation-0 collections
        del junk
        assert ref() is not None, "the cyclic GC ran inside the loop"
        guard.collect()
        assert ref() is None
        assert not gc.isenabled()
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_gc_guard_off_leaves_the_collector_alone():
    with gc_guard(False) as guard:
        assert gc.isenabled() and gc.get_freeze_count() == 0
        assert guard.collect() == 0


def test_gc_guard_leaves_a_disabled_collector_disabled():
    gc.disable()
    try:
        with gc_guard(True):
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()
