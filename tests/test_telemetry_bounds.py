"""Telemetry that stays bounded (issue 14): real Rerun recordings read back with Rerun's own
reader and CLI — the default entity set's decimated model, save's big chunks and footer at
close, and the serve buffer's memory limit."""

from __future__ import annotations

import math
import os

import numpy as np

from crawld.robots import NAO as nao
from crawld.telemetry import sink
from crawld.telemetry import stream as tm
from crawld.config import TelemetryConfig
from crawld.telemetry.report import read
from crawld.telemetry.stream import Telemetry
from tests.test_telemetry_recording import (MINI_JOINTS, MINI_URDF, saving_viewer, stop_viewer,
                                            synthetic_records, ticks_saved, verify)


def _save(path, n: int, **cfg) -> Telemetry:
    tel = Telemetry(f"save={path}", TelemetryConfig(urdf=MINI_URDF, **cfg), lossless=True)
    for rec in synthetic_records(n):
        tel.log(rec)
    tel.close()
    return tel


def _chunks(path, entity: str) -> list[int]:
    from rerun.chunk import RrdReader

    return [ch.num_rows for ch in RrdReader(str(path)).stream()
            if ch.entity_path == entity and not ch.is_static]


def test_default_entity_set_logs_the_model_every_nth_logged_tick_and_the_rest_every_tick(tmp_path):
    n, d, m = 250, 3, 4
    path = tmp_path / "default.rrd"
    tel = _save(path, n, decimation=d, model_decimation=m)
    assert (tel.drops, tel.errors, tel.sent) == (0, 0, math.ceil(n / d))
    logged = np.arange(0, n, d)
    tfs = [tm.JOINT_TF.format(joint=j) for j in MINI_JOINTS]
    data = read(path, [tm.CPG_X, tm.JOINT.format(joint="RHipPitch"), tm.POSE, tm.TORSO, *tfs])
    for e in (tm.CPG_X, tm.JOINT.format(joint="RHipPitch"), tm.POSE, tm.TORSO):
        np.testing.assert_array_equal(data[e].tick, logged, err_msg=e)
    for e in tfs:  # the URDF joints: every m-th logged tick, starting with the first
        np.testing.assert_array_equal(data[e].tick, logged[::m], err_msg=e)
    unviewed = tm.JOINT.format(joint="LKneePitch")  # not plotted by the default blueprint
    got = read(path, [unviewed])[unviewed]
    np.testing.assert_array_equal(got.tick, logged[::m])
    src = list(synthetic_records(n))
    i = nao.index["LKneePitch"]
    np.testing.assert_allclose(got.v, [[src[k].q_target[i], src[k].q_meas[i]] for k in logged[::m]])


def test_full_entity_set_logs_the_model_every_logged_tick(tmp_path):
    path = tmp_path / "full.rrd"
    _save(path, 90, decimation=2, entities="full")
    e = tm.JOINT_TF.format(joint="LShoulderPitch")
    np.testing.assert_array_equal(read(path, [e])[e].tick, np.arange(0, 90, 2))


def test_save_writes_save_batch_rows_per_chunk_and_adds_the_footer_at_close(tmp_path):
    path = tmp_path / "big.rrd"
    _save(path, 2500, save_batch=1000, batch=10)
    assert _chunks(path, tm.CPG_X) == [1000, 1000, 500]  # save_batch, not the live batch
    assert _chunks(path, tm.JOINT_TF.format(joint="HeadYaw")) == [250, 250, 125]
    v = verify(path)
    assert v.returncode == 0, v.stderr  # footer = "close": Rerun's manifest is there
    assert not os.path.exists(f"{path}.footer.tmp")


def test_footer_none_leaves_a_readable_file_that_add_footer_completes(tmp_path):
    path = tmp_path / "nofooter.rrd"
    _save(path, 300, footer="none")
    v = verify(path)
    assert v.returncode != 0 and "footer" in v.stderr.lower()
    assert read(path, [tm.CPG_X])[tm.CPG_X].tick.size == 300  # the data is all there
    assert sink.add_footer(str(path))
    assert verify(path).returncode == 0
    np.testing.assert_array_equal(read(path, [tm.CPG_X])[tm.CPG_X].tick, np.arange(300))


def test_footer_sink_is_rerun_own_footer(tmp_path):
    path = tmp_path / "sink.rrd"
    _save(path, 120, footer="sink")
    assert verify(path).returncode == 0


def test_serve_keeps_only_serve_memory_mb_for_a_late_viewer(tmp_path):
    """1 MiB of buffer, ≈ 10 MB logged before any viewer connects: the late viewer gets the
    newest ticks and the static model, the oldest ticks were dropped by the server."""
    from crawld.link.zsession import free_port
    from tests.conftest import wait_for

    n = 3000
    tel = Telemetry("serve", TelemetryConfig(grpc_port=free_port(), web_port=free_port(),
                                             urdf=MINI_URDF, flush_s=0.1, queue=n + 10,
                                             serve_memory_mb=1), lossless=True)
    viewer = None
    try:
        for rec in synthetic_records(n):
            tel.log(rec)
        wait_for(lambda: tel.sent == n, timeout=120, every=0.1, what=f"{n} ticks sent")
        tel._rec.flush(timeout_sec=60)  # all of it handed to the server before a viewer exists
        out = tmp_path / "late.rrd"
        viewer = saving_viewer(tel.grpc_url, out)
        wait_for(lambda: (ticks_saved(out) or [-1])[-1] == n - 1, timeout=60, every=0.2,
                 what="the newest tick at the late viewer")
        got = read(out, [tm.CPG_X, tm.PITCH])
        assert got[tm.CPG_X].tick[0] > n // 2, got[tm.CPG_X].tick[:3]  # the oldest dropped
        assert got[tm.PITCH].tick[-1] == n - 1
        from rerun.chunk import RrdReader

        static = {ch.entity_path for ch in RrdReader(str(out)).stream() if ch.is_static}
        assert any(p.startswith("/robot/") for p in static)  # static data is never dropped
    finally:
        stop_viewer(viewer)
        tel.close()
