import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.types import NavdataSample, navdata_array
from recordings.errors import RecordingFormatError
from recordings.mavlink import read_mavlink_navdata, write_mavlink_log


def flight(n=400, dt=0.005):
    t = np.arange(n) * dt
    return [NavdataSample(ti, 0.1 * math.sin(ti), 0.05 * math.cos(2 * ti),
                          math.atan2(math.sin(3 + 0.8 * ti), math.cos(3 + 0.8 * ti)),
                          1.0 + 0.2 * ti, 0.4 + 0.1 * ti, -0.2 * math.sin(ti), 0.05)
            for ti in t]


def _first_messages(path):
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    first = {}
    while (msg := conn.recv_msg()) is not None:
        first.setdefault(msg.get_type(), msg)
    return first


def _angle_diff(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_round_trip_within_float32(tmp_path):
    s = flight()
    p = write_mavlink_log(tmp_path / "f.tlog", s)
    r = read_mavlink_navdata(p)
    assert len(r.samples) == len(s)
    assert {"ATTITUDE", "LOCAL_POSITION_NED", "ALTITUDE", "HEARTBEAT"} <= set(r.message_counts)
    a, b = navdata_array(s), navdata_array(r.samples)
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=2e-6)  # microsecond log stamps
    assert np.max(_angle_diff(a[:, 1:4], b[:, 1:4])) < 1e-6
    np.testing.assert_allclose(b[:, 4:], a[:, 4:], atol=1e-5)
    boot = read_mavlink_navdata(p, time_source="boot")
    np.testing.assert_allclose(navdata_array(boot.samples)[:, 0], a[:, 0], atol=5e-4)


def test_pymavlink_sees_standard_messages(tmp_path):
    p = write_mavlink_log(tmp_path / "f.tlog", flight(10))
    msgs = _first_messages(p)
    assert msgs["ATTITUDE"].time_boot_ms == 0
    assert abs(msgs["ATTITUDE"]._timestamp - 1767225600.0) < 1e-6
    assert msgs["LOCAL_POSITION_NED"].z == pytest.approx(-1.0)  # NED: down positive, alt 1 m


def test_ned_conventions(tmp_path):
    """Nose down (navdata pitch > 0) is NED pitch < 0; turning left (yaw > 0) is NED yaw < 0."""
    s = [NavdataSample(i * 0.1, 0.1, 0.2, 0.3, 2.0, 1.0, 0.0, 0.0) for i in range(3)]

    p = write_mavlink_log(tmp_path / "c.tlog", s)
    msgs = _first_messages(p)
    att = msgs["ATTITUDE"]
    assert att.roll == pytest.approx(0.1) and att.pitch == pytest.approx(-0.2)
    assert att.yaw == pytest.approx(-0.3)
    lp = msgs["LOCAL_POSITION_NED"]
    # 1 m/s forward with heading 0.3 rad left of north: north cos, west sin -> east -sin
    assert lp.vx == pytest.approx(math.cos(0.3), abs=1e-6)
    assert lp.vy == pytest.approx(-math.sin(0.3), abs=1e-6)


def test_missing_messages_and_garbage(tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as m

    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    data = b"".join(
        (1767225600 * 10**6 + i).to_bytes(8, "big")
        + m.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3).pack(mav) for i in range(3))
    p = tmp_path / "hb.tlog"
    p.write_bytes(data)
    with pytest.raises(RecordingFormatError, match=r"no ATTITUDE messages.*found: \['HEARTBEAT'\]"):
        read_mavlink_navdata(p)
    with pytest.raises(ValidationError, match=r"read_mavlink_navdata.time_source: expected a "
                       r"TimeSource or one of 'log', 'boot', got 'gps'"):
        read_mavlink_navdata(p, time_source="gps")
    g = tmp_path / "garbage.tlog"
    g.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(RecordingFormatError, match="garbage.tlog"):
        read_mavlink_navdata(g)
    with pytest.raises(RecordingFormatError, match="no such MAVLink log"):
        read_mavlink_navdata(tmp_path / "none.tlog")


def test_real_log_with_reboot(shared_data):
    """shared/data/flightlogs: real ArduCopter telemetry (UBC, 2018), one autopilot reboot."""
    p = shared_data / "flightlogs" / "real_arducopter_ubc_2018-09-17_mission1.tlog"
    if not p.exists():
        pytest.skip("log not present")
    r = read_mavlink_navdata(p)
    assert r.reboots == 1 and r.system_id == 1 and len(r.samples) > 300
    t = np.array([s.t_s for s in r.samples])
    assert np.all(np.diff(t) > 0) and t[-1] > 600
    alt = np.array([s.altitude_m for s in r.samples])
    assert alt.max() == pytest.approx(20.2, abs=1.0)  # MANIFEST: rel. altitude up to 20.2 m
    with pytest.raises(RecordingFormatError, match="rebooted 1 time"):
        read_mavlink_navdata(p, time_source="boot")


def test_sitl_log_sign_conventions(shared_data):
    """SITL flight forward at up to 10 m/s: forward speed goes with nose-down (positive) pitch."""
    p = shared_data / "flightlogs" / "sitl_arducopter_4.5.5_guided.tlog"
    if not p.exists():
        pytest.skip("log not present")
    a = navdata_array(read_mavlink_navdata(p).samples)
    fast = a[:, 5] > 5.0
    assert fast.sum() > 20 and np.median(a[fast, 2]) > 0.1
