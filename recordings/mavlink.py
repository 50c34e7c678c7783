"""MAVLink telemetry logs (``.tlog``) through pymavlink.

A ``.tlog`` is what ground stations (Mission Planner, QGroundControl, MAVProxy) record: each record
is an 8-byte big-endian UNIX time stamp in microseconds followed by one raw MAVLink packet.

Writing: simulated odometry becomes ``HEARTBEAT`` (1 Hz), ``ATTITUDE``, ``LOCAL_POSITION_NED``
and ``ALTITUDE`` messages, each navdata sample stamped with the same log time and
``time_boot_ms``. Reading: ``ATTITUDE`` gives the sample times and angles; velocity comes from
``LOCAL_POSITION_NED`` (linearly interpolated to the attitude times), altitude from ``ALTITUDE``,
else ``GLOBAL_POSITION_INT.relative_alt``, else ``-LOCAL_POSITION_NED.z``.

Frames, converted here once: MAVLink uses NED for the world and FRD for the body; navdata uses a
z-up world whose x axis is north and y axis west, and the FLU body (x forward, y left, z up).
With ``F = diag(1, -1, -1)``, ``R_ned_frd = F R_world_body F``, so roll is unchanged and pitch and
yaw change sign; vectors ``(x, y, z)`` become ``(x, -y, -z)``.

Time (:class:`TimeSource`): ``time_source="log"`` (default) uses the log's receive time stamps,
which survive an autopilot reboot; ``"boot"`` uses ``time_boot_ms``, exact to the millisecond, and
raises if the autopilot rebooted inside the log (``time_boot_ms`` goes back).
"""

from __future__ import annotations

import enum
import math
import os
import struct
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import coerce_enum
from algorithms.types import NavdataSample, navdata_array
from recordings.atomic import atomic_path
from recordings.errors import RecordingFormatError

__all__ = ["MavlinkNavdata", "TimeSource", "read_mavlink_navdata", "write_mavlink_log"]

_MAV_TYPE_QUADROTOR = 2
_MAV_AUTOPILOT_GENERIC = 0
_MAV_AUTOPILOT_INVALID = 8
_MAV_STATE_ACTIVE = 4
#: Default log clock origin for simulated flights: 2026-01-01T00:00:00Z.
DEFAULT_START_UNIX_S = 1767225600.0


def _dialect() -> Any:
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + np.pi) % (2 * np.pi) - np.pi


def write_mavlink_log(path: str | os.PathLike[str], samples: Sequence[NavdataSample], *,
                      positions_world_m: NDArray[np.float64] | None = None,
                      start_unix_s: float = DEFAULT_START_UNIX_S, system_id: int = 1,
                      component_id: int = 1) -> Path:
    """Write navdata samples as a MAVLink 2 telemetry log (atomically).

    Parameters
    ----------
    path : path
        Output ``.tlog``.
    samples : sequence of NavdataSample
        Strictly increasing ``t_s >= 0``; ``t_s`` becomes ``time_boot_ms`` and
        ``start_unix_s + t_s`` the log time stamp.
    positions_world_m : (N, 3) float ndarray, optional
        Positions in the z-up world (x north, y west) for ``LOCAL_POSITION_NED``; by default
        the heading-frame velocities are integrated (trapezoid) from the origin, with
        ``z = altitude``.
    start_unix_s : float
        Log time of ``t_s = 0``.
    """
    if len(samples) == 0:
        raise RecordingFormatError(f"{path}: no navdata samples to write")
    a = navdata_array(samples)
    t = a[:, 0]
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise RecordingFormatError(f"{path}: sample times must be >= 0 and strictly increasing")
    roll, pitch, yaw, alt = a[:, 1], a[:, 2], a[:, 3], a[:, 4]
    c, s = np.cos(yaw), np.sin(yaw)
    v_world = np.stack([c * a[:, 5] - s * a[:, 6], s * a[:, 5] + c * a[:, 6], a[:, 7]], axis=1)
    if positions_world_m is None:
        pos = np.zeros((len(t), 3))
        if len(t) > 1:
            dt = np.diff(t)[:, None]
            pos[1:, :2] = np.cumsum(0.5 * (v_world[1:, :2] + v_world[:-1, :2]) * dt, axis=0)
        pos[:, 2] = alt
    else:
        pos = np.asarray(positions_world_m, dtype=np.float64)
        if pos.shape != (len(t), 3) or not np.all(np.isfinite(pos)):
            raise RecordingFormatError(f"{path}: positions_world_m must be finite with shape "
                                       f"({len(t)}, 3), got {pos.shape}")
    rates = np.zeros((len(t), 3))
    if len(t) > 1:
        rates = np.stack([np.gradient(np.unwrap(x), t) for x in (roll, pitch, yaw)], axis=1)
    mav_mod = _dialect()
    mav = mav_mod.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    out = bytearray()

    def put(t_s: float, msg: Any) -> None:
        out.extend(struct.pack(">Q", round((start_unix_s + t_s) * 1e6)))
        out.extend(msg.pack(mav))

    next_heartbeat = 0.0
    for i in range(len(t)):
        ti = float(t[i])
        boot_ms = round(ti * 1000.0)
        if ti >= next_heartbeat:
            put(ti, mav_mod.MAVLink_heartbeat_message(
                _MAV_TYPE_QUADROTOR, _MAV_AUTOPILOT_GENERIC, 0, 0, _MAV_STATE_ACTIVE, 3))
            next_heartbeat += 1.0
        put(ti, mav_mod.MAVLink_attitude_message(
            boot_ms, float(roll[i]), float(-pitch[i]), float(_wrap(-yaw[i : i + 1])[0]),
            float(rates[i, 0]), float(-rates[i, 1]), float(-rates[i, 2])))
        put(ti, mav_mod.MAVLink_local_position_ned_message(
            boot_ms, float(pos[i, 0]), float(-pos[i, 1]), float(-pos[i, 2]),
            float(v_world[i, 0]), float(-v_world[i, 1]), float(-v_world[i, 2])))
        put(ti, mav_mod.MAVLink_altitude_message(
            round(ti * 1e6), float(alt[i]), float(alt[i]), float(alt[i]), float(alt[i]),
            float(alt[i]), float(alt[i])))
    with atomic_path(path) as tmp:
        tmp.write_bytes(bytes(out))
    return Path(path)


@dataclass(frozen=True)
class MavlinkNavdata:
    """Navdata read from a MAVLink log.

    Attributes
    ----------
    samples : list of NavdataSample
        One per ``ATTITUDE`` message with a velocity estimate around it; ``t_s`` relative to
        ``t0_unix_s`` (log time) or to boot (``TimeSource.BOOT``).
    t0_unix_s : float
        Log time of ``t_s = 0``.
    system_id : int
        The vehicle whose messages were read.
    message_counts : dict
        Messages of that vehicle by type.
    reboots : int
        Times ``time_boot_ms`` went back (autopilot reboots).
    dropped_attitudes : int
        ``ATTITUDE`` messages without a ``LOCAL_POSITION_NED`` within ``max_gap_s``.
    bad_data : int
        Bytes or packets pymavlink could not parse.
    altitude_source : str
    """

    samples: list[NavdataSample]
    t0_unix_s: float
    system_id: int
    message_counts: dict[str, int] = field(default_factory=dict)
    reboots: int = 0
    dropped_attitudes: int = 0
    bad_data: int = 0
    altitude_source: str = ""


def _interp(t_query: NDArray, t: NDArray, v: NDArray, max_gap_s: float) -> tuple[NDArray,
                                                                                  NDArray]:
    """Linear interpolation of v (N, k) at t_query with validity (neighbours within max_gap)."""
    j = np.searchsorted(t, t_query, side="right")
    lo = np.clip(j - 1, 0, len(t) - 1)
    hi = np.clip(j, 0, len(t) - 1)
    exact = np.isclose(t[lo], t_query, rtol=0, atol=1e-9)
    valid = exact | ((j > 0) & (j < len(t)) & (t[hi] - t[lo] <= max_gap_s))
    span = np.where(t[hi] > t[lo], t[hi] - t[lo], 1.0)
    w = np.clip((t_query - t[lo]) / span, 0.0, 1.0)[:, None]
    w = np.where(exact[:, None], 0.0, w)
    return (1 - w) * v[lo] + w * v[hi], valid


class TimeSource(enum.StrEnum):
    """Which clock :func:`read_mavlink_navdata` stamps the samples with."""

    #: The log's receive time stamps (8 bytes before each packet); they survive an autopilot
    #: reboot. ``t_s`` counts from ``t0_unix_s``.
    LOG = "log"
    #: The autopilot's ``time_boot_ms``, exact to the millisecond; an autopilot reboot inside the
    #: log (the clock going back) is an error. ``t_s`` counts from boot.
    BOOT = "boot"


def read_mavlink_navdata(path: str | os.PathLike[str], *,
                         time_source: TimeSource | str = TimeSource.LOG,
                         t0_unix_s: float | None = None, system_id: int | None = None,
                         max_gap_s: float = 2.0) -> MavlinkNavdata:
    """Read navdata samples from a ``.tlog`` written by the testbed or by a real ground station.

    Parameters
    ----------
    path : path
    time_source : TimeSource
        See the module docstring (``"log"`` and ``"boot"`` are accepted).
    t0_unix_s : float, optional
        Log time of ``t_s = 0``; by default the first message of the vehicle.
    system_id : int, optional
        MAVLink system id of the vehicle; by default the one sending the most ``ATTITUDE``.
    max_gap_s : float
        Largest gap between ``LOCAL_POSITION_NED`` messages to interpolate across.

    Raises
    ------
    RecordingFormatError
        If the file is missing, holds no MAVLink, or lacks ``ATTITUDE`` or
        ``LOCAL_POSITION_NED`` messages (the message says which types it does hold).
    """
    from pymavlink import mavutil

    path = Path(path)
    if not path.is_file():
        raise RecordingFormatError(f"{path}: no such MAVLink log")
    time_source = coerce_enum("read_mavlink_navdata.time_source", time_source, TimeSource)
    os.environ.setdefault("MAVLINK20", "1")
    rows: dict[str, list[tuple]] = {"ATTITUDE": [], "LOCAL_POSITION_NED": [], "ALTITUDE": [],
                                    "GLOBAL_POSITION_INT": []}
    counts: dict[int, Counter] = {}
    bad = 0
    conn = None
    try:
        # pymavlink indexes a .tlog as it opens it: a truncated last message fails here
        conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega",
                                          robust_parsing=True)
        while True:
            msg = conn.recv_msg()
            if msg is None:
                break
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                bad += 1
                continue
            src = msg.get_srcSystem()
            counts.setdefault(src, Counter())[mtype] += 1
            if mtype in rows:
                rows[mtype].append((src, float(msg._timestamp), msg))
    except Exception as exc:  # noqa: BLE001 - pymavlink raises assorted types on garbage
        raise RecordingFormatError(f"{path}: not a readable MAVLink telemetry log (damaged or "
                                   f"truncated; pymavlink: {type(exc).__name__}: {exc})") from None
    finally:
        if conn is not None:
            conn.close()
    if not counts:
        raise RecordingFormatError(f"{path}: no MAVLink message could be parsed ({bad} bad "
                                   "packets); expected a .tlog (8-byte time stamp + packet)")
    if system_id is None:
        att_by_sys = Counter(src for src, _, _ in rows["ATTITUDE"])
        if not att_by_sys:
            found = sorted(set().union(*[set(c) for c in counts.values()]))
            raise RecordingFormatError(f"{path}: no ATTITUDE messages; navdata needs ATTITUDE "
                                       f"and LOCAL_POSITION_NED. Message types found: {found}")
        system_id = att_by_sys.most_common(1)[0][0]
    mine = counts.get(system_id, Counter())
    for needed in ("ATTITUDE", "LOCAL_POSITION_NED"):
        if mine.get(needed, 0) == 0:
            raise RecordingFormatError(
                f"{path}: system {system_id} sent no {needed} messages; navdata needs ATTITUDE "
                f"and LOCAL_POSITION_NED. Message types found: {sorted(mine)}")
    sel = {k: [(ts, m) for src, ts, m in v if src == system_id] for k, v in rows.items()}

    att = sel["ATTITUDE"]
    boot_ms = np.array([m.time_boot_ms for _, m in att], dtype=np.float64)
    reboots = int(np.sum(np.diff(boot_ms) < -1000)) if len(att) > 1 else 0

    def clock(entries: list[tuple[float, Any]]) -> NDArray[np.float64]:
        if time_source is TimeSource.LOG:
            return np.array([ts for ts, _ in entries], dtype=np.float64)
        return np.array([m.time_boot_ms / 1000.0 if hasattr(m, "time_boot_ms")
                         else m.time_usec / 1e6 for _, m in entries], dtype=np.float64)

    if time_source is TimeSource.BOOT and reboots:
        raise RecordingFormatError(f"{path}: the autopilot rebooted {reboots} time(s) inside the "
                                   "log (ATTITUDE.time_boot_ms goes back); use time_source='log'")
    t_att = clock(att)
    order = np.argsort(t_att, kind="stable")
    t_att = t_att[order]
    att = [att[i] for i in order]
    ang = np.array([[m.roll, -m.pitch, -m.yaw] for _, m in att], dtype=np.float64)

    lp = sel["LOCAL_POSITION_NED"]
    t_lp = clock(lp)
    o = np.argsort(t_lp, kind="stable")
    t_lp = t_lp[o]
    lp_vals = np.array([[lp[i][1].vx, -lp[i][1].vy, -lp[i][1].vz, -lp[i][1].z] for i in o])
    vel_alt, ok = _interp(t_att, t_lp, lp_vals, max_gap_s)

    alt = vel_alt[:, 3]
    alt_source = "LOCAL_POSITION_NED.z"
    for name, get in (("ALTITUDE", lambda m: m.altitude_relative),
                      ("GLOBAL_POSITION_INT", lambda m: m.relative_alt / 1000.0)):
        entries = sel[name]
        if entries:
            te = clock(entries)
            oe = np.argsort(te, kind="stable")
            vals = np.array([[get(entries[i][1])] for i in oe], dtype=np.float64)
            a_i, a_ok = _interp(t_att, te[oe], vals, max_gap_s)
            if np.any(a_ok & ok):
                alt = np.where(a_ok, a_i[:, 0], alt)
                alt_source = f"{name} (else LOCAL_POSITION_NED.z)"
                break

    if t0_unix_s is None:
        t0 = float(t_att[0]) if time_source is TimeSource.LOG else 0.0
    else:
        t0 = float(t0_unix_s) if time_source is TimeSource.LOG else 0.0
    yaw = ang[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    vw = vel_alt[:, :3]
    vx_h = c * vw[:, 0] + s * vw[:, 1]
    vy_h = -s * vw[:, 0] + c * vw[:, 1]
    samples: list[NavdataSample] = []
    last = -math.inf
    for i in np.nonzero(ok)[0]:
        ti = float(t_att[i] - t0)
        if ti <= last:  # duplicate stamps (two links relaying the same message)
            continue
        vals = (ti, ang[i, 0], ang[i, 1], ang[i, 2], alt[i], vx_h[i], vy_h[i], vw[i, 2])
        if not all(math.isfinite(v) for v in vals):
            continue
        samples.append(NavdataSample(*vals))
        last = ti
    if not samples:
        raise RecordingFormatError(f"{path}: no ATTITUDE message has a LOCAL_POSITION_NED within "
                                   f"{max_gap_s} s; cannot build navdata")
    return MavlinkNavdata(samples, t0 if time_source is TimeSource.LOG else 0.0, int(system_id),
                          dict(mine), reboots, int(np.sum(~ok)), bad, alt_source)
