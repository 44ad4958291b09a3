"""Telemetry to a real .rrd: Rerun's own tooling verifies it, Rerun's reader reads it back."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

from crawld.core import gaits
from crawld.robots import NAO as nao
from crawld.telemetry import sink
from crawld.telemetry import stream as tm
from crawld.config import TelemetryConfig
from crawld.telemetry.report import read
from crawld.telemetry.stream import Telemetry, TickRecord

DATA = os.path.join(os.path.dirname(__file__), "data")
MINI_URDF = os.path.join(DATA, "mini_nao.urdf")
RERUN = os.path.join(os.path.dirname(sys.executable), "rerun")
MINI_JOINTS = ("HeadYaw", "HeadPitch", "LShoulderPitch", "LElbowRoll", "RShoulderPitch",
               "RElbowRoll", "LHipPitch", "LKneePitch", "RHipPitch", "RKneePitch")


def synthetic_records(n: int, rate_hz: float = 100.0, f: float = 0.8, speed: float = 0.05,
                      turn_rate: float = 0.0, noise: float = 0.0, seed: int = 0,
                      pose_valid: bool = True):
    """A crawl-like run: crawl-gait CPG phases, joints following x, torso moving forward at
    `speed` m/s while turning at `turn_rate` rad/s, pitch and roll oscillating once per cycle."""
    rng = np.random.default_rng(seed)
    lag = np.array([0.0, math.pi, math.pi, 0.0])  # RArm, LLeg half a cycle behind LArm
    heading = x = y = 0.0
    for k in range(n):
        t = k / rate_hz
        ph = 2 * math.pi * f * t - lag
        cx, cy = np.cos(ph), -np.sin(ph)
        q = np.zeros(nao.n_joints)
        for i, limb in enumerate(gaits.LIMBS):
            q[nao.index[nao.main_joint[limb]]] = 0.2 * cx[i]
        imu = np.array([0.05 * math.sin(ph[0]), 0.5 + 0.04 * math.cos(ph[0]), heading])
        imu += noise * rng.standard_normal(3)
        pose = np.array([x, y, 0.25, 0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)])
        yield TickRecord(tick=k, t=t, x=cx, y=cy, q_target=q, q_meas=0.9 * q, imu=imu,
                         pose=pose, pose_valid=pose_valid, speed_cmd=1.0, turn_cmd=0.0,
                         speed=min(1.0, t), turn=0.0, jitter_us=5.0 + k % 7,
                         compute_us=12.0, mode="crawling")
        x += speed / rate_hz * math.cos(heading)
        y += speed / rate_hz * math.sin(heading)
        heading += turn_rate / rate_hz


def record(path, n: int, decimation: int = 1, urdf: str = MINI_URDF, entities: str = "full",
           **kw) -> Telemetry:
    tel = Telemetry(f"save={path}", TelemetryConfig(decimation=decimation, urdf=urdf, batch=32,
                                                    save_batch=32, entities=entities))
    for rec in synthetic_records(n, **kw):
        tel.log(rec)
    tel.close()
    return tel


def verify(path) -> subprocess.CompletedProcess:
    return subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True,
                          timeout=60)


def test_saved_recording_verifies_and_holds_every_nth_tick_of_each_entity(tmp_path):
    n, d = 237, 4
    path = tmp_path / "run.rrd"
    tel = record(path, n, decimation=d)
    assert tel.drops == 0 and tel.errors == 0 and tel.sent == math.ceil(n / d)
    v = verify(path)
    assert v.returncode == 0, v.stderr
    entities = [tm.CPG_X, tm.CPG_Y, tm.PITCH, tm.ROLL, tm.POSE, tm.TORSO]
    entities += [tm.JOINT_TF.format(joint=j) for j in MINI_JOINTS]
    data = read(path, entities)
    expect_ticks = np.arange(0, n, d)
    src = list(synthetic_records(n))
    for e in entities:
        assert e in data, e
        np.testing.assert_array_equal(data[e].tick, expect_ticks, err_msg=e)
        np.testing.assert_allclose(data[e].t, expect_ticks / 100.0, atol=1e-9, err_msg=e)
    np.testing.assert_allclose(data[tm.CPG_X].v, [src[k].x for k in expect_ticks])
    np.testing.assert_allclose(data[tm.CPG_Y].v, [src[k].y for k in expect_ticks])
    imu = np.degrees([src[k].imu for k in expect_ticks])
    np.testing.assert_allclose(data[tm.PITCH].v[:, 0], imu[:, 1])
    np.testing.assert_allclose(data[tm.ROLL].v[:, 0], imu[:, 0])


def test_joint_transforms_turn_each_urdf_joint_by_its_measured_angle(tmp_path):
    path = tmp_path / "run.rrd"
    n = 90
    record(path, n)
    src = list(synthetic_records(n))
    j = nao.index["LShoulderPitch"]
    data = read(path, [tm.JOINT_TF.format(joint="LShoulderPitch")])
    quat = data[tm.JOINT_TF.format(joint="LShoulderPitch")].v[:, 3:7]  # translation, then xyzw
    # the mini URDF's LShoulderPitch turns about +y with no origin rotation
    angle = 2 * np.arctan2(quat[:, 1], quat[:, 3])
    np.testing.assert_allclose(angle, [r.q_meas[j] for r in src], atol=1e-5)
    np.testing.assert_allclose(quat[:, [0, 2]], 0, atol=1e-6)


def test_targets_and_measured_angles_of_every_joint_are_recorded(tmp_path):
    path = tmp_path / "run.rrd"
    record(path, 40)
    src = list(synthetic_records(40))
    e = tm.JOINT.format(joint="RHipPitch")
    got = read(path, [e])[e].v
    i = nao.index["RHipPitch"]
    np.testing.assert_allclose(got[:, 0], [r.q_target[i] for r in src])
    np.testing.assert_allclose(got[:, 1], [r.q_meas[i] for r in src])


def test_log_never_blocks_when_the_queue_is_full_and_counts_every_drop(tmp_path):
    path = tmp_path / "full.rrd"
    tel = Telemetry(f"save={path}", TelemetryConfig(queue=16, batch=8, urdf=MINI_URDF))
    n = 20000
    recs = list(synthetic_records(200))
    for k in range(n):  # far faster than the drain thread's 50 ms poll can keep up with
        tel.log(recs[k % 200])
    tel.close()
    assert tel.drops > 0
    assert tel.sent + tel.drops == n
    assert verify(path).returncode == 0
    assert read(path, [tm.CPG_X])[tm.CPG_X].tick.size == tel.sent


def test_event_is_logged_at_the_tick_it_happened(tmp_path):
    path = tmp_path / "ev.rrd"
    tel = Telemetry(f"save={path}", TelemetryConfig(urdf=MINI_URDF))
    for rec in synthetic_records(50):
        tel.log(rec)
        if rec.tick == 30:
            tel.event("mode crawling → paused: test")
    tel.close()
    from rerun.chunk import RrdReader

    rows = [ch.to_record_batch() for ch in RrdReader(str(path)).stream()
            if ch.entity_path == tm.EVENTS]
    assert len(rows) == 1
    assert rows[0].column("TextLog:text").to_pylist() == [["mode crawling → paused: test"]]
    assert rows[0].column("tick").to_pylist() == [30]


def test_without_a_valid_pose_the_model_shows_the_imu_attitude_and_no_path(tmp_path):
    path = tmp_path / "real.rrd"
    record(path, 20, pose_valid=False)
    data = read(path, [tm.POSE, tm.TORSO])
    assert tm.TORSO not in data
    src = list(synthetic_records(20))
    want = tm.quat_from_rpy(np.array([r.imu for r in src]))
    np.testing.assert_allclose(data[tm.POSE].v[:, 3:7], want, atol=1e-6)


def test_missing_urdf_still_records_everything_but_the_model(tmp_path):
    path = tmp_path / "nomodel.rrd"
    record(path, 20, urdf=str(tmp_path / "absent.urdf"))
    data = read(path, [tm.CPG_X, tm.POSE])
    assert data[tm.CPG_X].tick.size == 20 and data[tm.POSE].tick.size == 20
    assert verify(path).returncode == 0


@pytest.mark.skipif(not os.path.isfile(nao.urdf), reason="robot URDF not generated yet")
def test_default_model_is_the_robot_description_with_every_joint_animated(tmp_path):
    path = tmp_path / "nao.rrd"
    record(path, 10, urdf="")
    from rerun.urdf import UrdfTree

    tree = UrdfTree.from_file_path(nao.urdf)
    moving = [j.name for j in tree.joints() if j.joint_type != "fixed" and j.name in nao.index]
    assert len(moving) >= 20
    data = read(path, [tm.JOINT_TF.format(joint=j) for j in moving])
    assert sorted(k.rsplit("/", 1)[1] for k in data) == sorted(moving)
    assert all(s.tick.size == 10 for s in data.values())


def test_off_costs_nothing_no_thread_no_rerun_sink(tmp_path):
    before = threading.active_count()
    tel = Telemetry("off", TelemetryConfig())
    for rec in synthetic_records(5):
        tel.log(rec)
    tel.event("ignored")
    tel.close()
    assert threading.active_count() == before
    assert (tel.drops, tel.sent, tel.url) == (0, 0, None)


@pytest.mark.parametrize("spec", ["", "on", "save", "save=", "save=run.txt", "connect=http://x:1/proxy",
                                  "serve=1234", "spawn=now", "file=a.rrd"])
def test_invalid_spec_is_refused_naming_the_allowed_forms(spec):
    with pytest.raises(ValueError) as e:
        Telemetry(spec, TelemetryConfig())
    assert "--rerun" in str(e.value)
    assert "save" in str(e.value) or "connect" in str(e.value)


def test_save_into_a_missing_directory_is_refused_naming_it(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        Telemetry(f"save={tmp_path}/nope/run.rrd", TelemetryConfig())


@pytest.mark.parametrize("spec, kind, target", [
    ("off", "off", ""), (" serve ", "serve", ""), ("spawn", "spawn", ""),
    ("connect", "connect", sink.DEFAULT_CONNECT),
    ("connect=rerun+http://127.0.0.1:9877/proxy", "connect", "rerun+http://127.0.0.1:9877/proxy"),
    ("save=run.rrd", "save", "run.rrd"),
])
def test_valid_specs_parse_to_kind_and_target(spec, kind, target):
    assert sink.parse_spec(spec) == (kind, target)


def test_serve_gives_a_web_viewer_url_and_a_grpc_endpoint_a_rerun_client_streams_from(tmp_path):
    import urllib.request

    from crawld.link.zsession import free_port
    from tests.conftest import wait_for

    g, w = free_port(), free_port()
    tel = Telemetry("serve", TelemetryConfig(grpc_port=g, web_port=w, urdf=MINI_URDF, flush_s=0.1))
    viewer = None
    try:
        assert tel.grpc_url == f"rerun+http://127.0.0.1:{g}/proxy"
        assert tel.url == f"http://127.0.0.1:{w}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{g}%2Fproxy"
        page = urllib.request.urlopen(tel.url, timeout=20).read().decode()
        assert "<html" in page and "Rerun" in page
        for rec in synthetic_records(120):
            tel.log(rec)
        out = tmp_path / "streamed.rrd"
        viewer = saving_viewer(tel.grpc_url, out)
        wait_for(lambda: (ticks_saved(out) or [0])[-1] == 119 and len(ticks_saved(out)) == 120,
                 timeout=60, every=0.2, what="120 ticks streamed over gRPC")
    finally:
        stop_viewer(viewer)
        tel.close()


def saving_viewer(grpc_url: str, out) -> subprocess.Popen:
    """The rerun CLI as a client of a serve endpoint, saving what it receives to out."""
    return subprocess.Popen([RERUN, grpc_url, "--save", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def ticks_saved(out) -> list[int]:
    """The ticks of /cpg/x the viewer has saved so far ([] while the file is being written)."""
    try:
        s = read(out, [tm.CPG_X]).get(tm.CPG_X)
    except Exception:  # still being written
        return []
    return [] if s is None else s.tick.tolist()


def stop_viewer(viewer: subprocess.Popen | None) -> None:
    if viewer is not None:
        os.killpg(viewer.pid, signal.SIGKILL)
        viewer.wait()


def test_joint_temperatures_are_plotted_at_10_hz_of_robot_time_with_unknown_as_nan(tmp_path):
    """Rerun plots the temperatures (issue 30): one series per joint, at most every
    TEMPERATURE_S of robot time (the state rate or lower), a joint without a reading NaN."""
    path = tmp_path / "hot.rrd"
    tel = Telemetry(f"save={path}", TelemetryConfig(urdf=MINI_URDF, batch=32, save_batch=32))
    knee, shoulder = nao.index["LKneePitch"], nao.index["RShoulderPitch"]
    src = []
    for rec in synthetic_records(250):  # 2.5 s at 100 Hz
        temp = np.full(nao.n_joints, 40.0)
        temp[knee] = 50.0 + rec.t  # heating 1 °C/s
        temp[shoulder] = math.nan  # no sensor
        rec.temperature = temp
        src.append(rec)
        tel.log(rec)
    tel.close()
    assert tel.errors == 0 and verify(path).returncode == 0
    got = read(path, [tm.TEMPERATURE])[tm.TEMPERATURE]
    assert got.v.shape == (25, nao.n_joints)  # 2.5 s at 10 Hz, every joint
    np.testing.assert_array_equal(got.tick, np.arange(0, 250, 10))
    np.testing.assert_allclose(got.v[:, knee], [50.0 + src[k].t for k in got.tick])
    assert np.isnan(got.v[:, shoulder]).all() and (got.v[:, 0] == 40.0).all()


def test_a_robot_without_temperatures_records_none(tmp_path):
    path = tmp_path / "cool.rrd"
    record(path, 50)  # synthetic records carry no temperature
    assert tm.TEMPERATURE not in read(path, [tm.TEMPERATURE])
