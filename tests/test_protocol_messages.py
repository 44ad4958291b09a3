"""The bridge protocol refuses anything it cannot trust and round-trips what it can."""

import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crawld.link import protocol
from crawld.robots import NAO

from .conftest import wait_for

N_JOINTS = NAO.n_joints
WRITER = protocol.CommandWriter(N_JOINTS)  # one buffer for every example, as the daemon has


def sensor(seq=7, **kw) -> protocol.Sensor:
    rng = np.random.default_rng(seq)
    base = dict(seq=seq, stamp_ns=123456789, sim_time=1.25, ack=6,
                q=rng.uniform(-1, 1, N_JOINTS), dq=rng.uniform(-1, 1, N_JOINTS),
                stiffness=rng.uniform(0, 1, N_JOINTS), imu_angle=np.array([0.01, 0.5, -0.2]),
                gyro=np.array([0.1, 0.2, 0.3]), acc=np.array([0.0, 0.1, 9.81]), contacts=0b1111,
                battery=0.8, pose=np.array([0.1, 0.2, 0.3, 0, 0, 0, 1.0]), pose_valid=True)
    base.update(kw)
    return protocol.Sensor(**base)


def command(seq=3, **kw) -> protocol.Command:
    base = dict(seq=seq, stamp_ns=42, ack=2, q=np.linspace(-0.5, 0.5, N_JOINTS),
                stiffness=np.full(N_JOINTS, 0.75), speed_limit=None)
    base.update(kw)
    return protocol.Command(**base)


def test_sensor_round_trip_keeps_every_field_to_float32_precision():
    s = sensor()
    back = protocol.decode_sensor(protocol.encode_sensor(s), NAO.n_joints)
    assert (back.seq, back.stamp_ns, back.ack, back.contacts) == (7, 123456789, 6, 0b1111)
    assert back.sim_time == 1.25 and back.pose_valid
    for f in ("q", "dq", "stiffness", "imu_angle", "gyro", "acc", "pose"):
        np.testing.assert_allclose(getattr(back, f), getattr(s, f), atol=1e-6)
    assert back.contact("LHand") and back.contact("RKnee") and not back.contact("Torso")
    assert len(protocol.encode_sensor(s)) == protocol.sensor_size(NAO.n_joints)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**64 - 1), st.integers(-2**63, 2**63 - 1), st.integers(0, 2**64 - 1),
       st.lists(st.floats(width=64), min_size=2 * N_JOINTS, max_size=2 * N_JOINTS),
       st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_command_bytes_are_the_documented_layout_field_by_field(seq, stamp, ack, values, limit):
    """encode_command copies the joints as one float32 block, and CommandWriter (the daemon's)
    casts them into its preallocated buffer: both are the bytes of packing each field."""
    c = command(seq=seq, stamp_ns=stamp, ack=ack, q=np.array(values[:N_JOINTS]),
                stiffness=np.array(values[N_JOINTS:]), speed_limit=limit)
    flags = protocol.FLAG_SPEED_LIMIT if limit is not None else 0
    with np.errstate(over="ignore"):  # beyond float32: inf on the wire, as before
        f32 = [float(v) for v in np.array(values).astype("<f4")]
        got = protocol.encode_command(c)
        written = WRITER.encode(seq, stamp, ack, c.q, c.stiffness, limit)
    layout = protocol.HEADER.pack(b"CRW", 2, protocol.KIND_COMMAND, flags, N_JOINTS, seq, stamp) + (
        struct.pack("<Q" + "f" * 2 * N_JOINTS + "f", ack, *f32, 1.0 if limit is None else limit))
    assert got == layout
    assert written == layout and isinstance(written, bytes)  # a copy: the next encode reuses the buffer


def test_command_writer_refuses_another_joint_count():
    with pytest.raises(ValueError, match="25 / 26 joints, writer for 26"):
        WRITER.encode(1, 2, 3, np.zeros(25), np.zeros(26))


F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


def f32s(n: int, nan: float = 0.0):
    """n distinct float32 values (as Python floats) of magnitudes 1e-30 … 1e30, a share `nan`
    of them NaN, from a drawn seed: a list strategy of 180 floats costs Hypothesis ≈ 0.1 s an
    example, and an array strategy fills most places with one value (a swapped field unseen).
    The float32 edge values (−0, denormals, the extremes) are the command test's F32 lists."""
    def make(seed: int) -> list[float]:
        rng = np.random.default_rng(seed)
        v = (rng.standard_normal(n) * 10.0 ** rng.uniform(-30, 30, n)).astype(np.float32)
        v[rng.random(n) < nan] = np.nan
        return [float(x) for x in v]

    return st.integers(0, 2**32 - 1).map(make)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**64 - 1), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=False,
       allow_infinity=False), st.integers(0, 2**64 - 1),
       f32s(3 * N_JOINTS + 9),
       st.integers(0, 255), F32, f32s(7), st.booleans(),
       st.integers(0, 127), st.booleans(),
       f32s(2 * N_JOINTS + 2, nan=0.2),
       st.lists(st.integers(0, 255), min_size=N_JOINTS, max_size=N_JOINTS))
def test_sensor_bytes_are_the_documented_layout_and_decode_to_exactly_its_values(
        seq, stamp, sim_time, ack, floats, contacts, battery, pose, valid, has, charging, health,
        status):
    """Both ways: encode_sensor writes the layout field by field (docs/protocol.md), decode_sensor
    reads back exactly the values packed, each field in its place (NaN health values as NaN)."""
    n = N_JOINTS
    layout = protocol.HEADER.pack(b"CRW", 2, protocol.KIND_SENSOR, int(valid), n, seq, stamp) + (
        struct.pack("<dQ" + "f" * (3 * n + 9) + "Bf7f" + "BB" + "f" * (2 * n + 2) + "B" * n,
                    sim_time, ack, *floats, contacts, battery, *pose, has, int(charging), *health,
                    *status))
    f, h = np.array(floats), np.array(health)
    fields = dict(q=f[:n], dq=f[n:2 * n], stiffness=f[2 * n:3 * n], imu_angle=f[3 * n:3 * n + 3],
                  gyro=f[3 * n + 3:3 * n + 6], acc=f[3 * n + 6:])
    s = protocol.Sensor(seq=seq, stamp_ns=stamp, sim_time=sim_time, ack=ack, contacts=contacts,
                        battery=battery, pose=np.array(pose), pose_valid=valid, has=has,
                        charging=charging, temperature=h[:n], current=h[n:2 * n],
                        battery_current=h[2 * n], battery_temperature=h[2 * n + 1],
                        temp_status=np.array(status), **fields)
    assert protocol.encode_sensor(s) == layout
    back = protocol.decode_sensor(layout, n)
    assert (back.seq, back.stamp_ns, back.sim_time, back.ack, back.contacts, back.battery,
            back.pose_valid, back.has, back.charging) == (seq, stamp, sim_time, ack, contacts,
                                                          battery, valid, has, charging)
    for k, v in (*fields.items(), ("pose", np.array(pose)), ("temperature", h[:n]),
                 ("current", h[n:2 * n])):
        got = getattr(back, k)
        assert got.dtype == np.float64 and np.array_equal(got, v, equal_nan=True), k
    assert np.array_equal([back.battery_current, back.battery_temperature], h[2 * n:],
                          equal_nan=True)
    assert back.temp_status.tolist() == status


def test_a_backend_without_health_sends_unknown_never_zero():
    """Nothing invented: no temperature is NaN on the wire (not 0 °C), no status is 255."""
    back = protocol.decode_sensor(protocol.encode_sensor(sensor()), N_JOINTS)
    assert back.has == 0 and np.isnan(back.temperature).all() and np.isnan(back.current).all()
    assert (back.temp_status == protocol.STATUS_UNKNOWN).all()
    assert math.isnan(back.battery_current) and not back.charging


def test_an_infinite_health_value_is_refused():
    t = np.full(N_JOINTS, 40.0)
    t[3] = np.inf
    with pytest.raises(protocol.ProtocolError, match="health contains inf"):
        protocol.decode_sensor(protocol.encode_sensor(sensor(temperature=t)), N_JOINTS)


def test_command_round_trip_with_and_without_speed_limit():
    back = protocol.decode_command(protocol.encode_command(command()), NAO.n_joints)
    assert back.speed_limit is None and back.seq == 3 and back.ack == 2
    np.testing.assert_allclose(back.q, np.linspace(-0.5, 0.5, N_JOINTS), atol=1e-6)
    back = protocol.decode_command(protocol.encode_command(command(speed_limit=0.5)), NAO.n_joints)
    assert back.speed_limit == 0.5


@pytest.mark.parametrize("mutate, reason", [
    (lambda b: b[:-1], "size"),
    (lambda b: b + b"\0", "size"),
    (lambda b: b[:10], "shorter than the header"),
    (lambda b: b"XXX" + b[3:], "magic"),
    (lambda b: b[:3] + bytes([9]) + b[4:], "version"),
    (lambda b: b[:4] + bytes([protocol.KIND_SENSOR]) + b[5:], "kind"),
    (lambda b: b[:6] + struct.pack("<H", 24) + b[8:], "joint count"),
])
def test_malformed_commands_are_refused_with_the_reason(mutate, reason):
    good = protocol.encode_command(command())
    with pytest.raises(protocol.ProtocolError, match=reason):
        protocol.decode_command(mutate(good), NAO.n_joints)


@pytest.mark.parametrize("field, value", [("q", np.nan), ("q", np.inf), ("stiffness", np.nan)])
def test_non_finite_values_are_refused(field, value):
    c = command()
    getattr(c, field)[4] = value
    with pytest.raises(protocol.ProtocolError, match="NaN or inf"):
        protocol.decode_command(protocol.encode_command(c), NAO.n_joints)
    for bad in (dict(sim_time=np.nan), dict(battery=np.inf), dict(pose=np.full(7, np.nan)),
                dict(acc=np.array([0.0, np.inf, 9.81]))):
        with pytest.raises(protocol.ProtocolError, match="NaN or inf"):
            protocol.decode_sensor(protocol.encode_sensor(sensor(**bad)), NAO.n_joints)
    s = sensor()
    s.q[0] = value
    with pytest.raises(protocol.ProtocolError, match="NaN or inf"):
        protocol.decode_sensor(protocol.encode_sensor(s), NAO.n_joints)


def test_stiffness_and_speed_limit_ranges_are_enforced():
    c = command()
    c.stiffness[0] = 1.5
    with pytest.raises(protocol.ProtocolError, match="stiffness"):
        protocol.decode_command(protocol.encode_command(c), NAO.n_joints)
    with pytest.raises(protocol.ProtocolError, match="speed_limit"):
        protocol.decode_command(protocol.encode_command(command(speed_limit=2.0)), NAO.n_joints)


@settings(max_examples=2000, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.binary(max_size=2 * protocol.command_size(NAO.n_joints)))
def test_random_bytes_never_decode_into_anything_but_a_protocol_error(raw):
    for decode in (protocol.decode_command, protocol.decode_sensor):
        try:
            decode(raw, N_JOINTS)
        except protocol.ProtocolError:
            pass


def test_bridge_server_counts_refused_commands_and_keeps_the_last_good_one(session_pair):
    from bridges.common import BridgeServer

    bridge_side, daemon_side = session_pair
    server = BridgeServer(bridge_side, "t1", "test")
    keys = protocol.keys("t1")
    pub = daemon_side.declare_publisher(keys["command"])
    good = command(seq=1)
    wait_for(lambda: (pub.put(protocol.encode_command(good)), server.latest())[1] is not None,
             what="first command")
    for junk in (b"", b"\x00" * 5, protocol.encode_command(good)[:-3], b"CRW" + b"\xff" * 200):
        pub.put(junk)
    wait_for(lambda: server.rejected >= 4, what="4 refusals counted")
    assert server.latest().seq == 1 and "refused" in server.last_error
    got = []
    sub = daemon_side.declare_subscriber(keys["sensors"], lambda s: got.append(
        protocol.decode_sensor(s.payload.to_bytes(), NAO.n_joints)))
    wait_for(lambda: (server.publish(sensor()), got)[1], what="sensor sample")
    assert got[-1].seq >= 1 and got[-1].stamp_ns > 0
    sub.undeclare()
    server.close()


def test_watchdog_holds_then_ramps_stiffness_to_zero():
    from bridges.common import Watchdog

    w = Watchdog(0.1, 2.0, 1.0)
    assert w.state(0.0) == "waiting" and w.stiffness_scale(5.0) == 1.0
    w.command_received(10.0)
    assert w.state(10.05) == "ok" and w.stiffness_scale(10.05) == 1.0
    assert w.state(10.2) == "hold" and w.stiffness_scale(11.0) == 1.0
    assert w.state(12.3) == "relax" and w.stiffness_scale(12.6) == pytest.approx(0.5)
    assert w.state(13.2) == "relaxed" and w.stiffness_scale(13.2) == 0.0
    w.command_received(14.0)
    assert w.state(14.0) == "ok" and w.stiffness_scale(14.0) == 1.0
