"""PX4 ULog files (``.ulg``) via pyulog (optional extra ``dcmimu[ulog]``).

The IMU comes from ``sensor_combined`` (gyro_rad, accelerometer_m_s2) or, when that is not
logged, ``vehicle_imu`` (delta_angle / delta_angle_dt, delta_velocity / delta_velocity_dt).
PX4's sensor frame is FRD (x forward, y right, z down; at rest the accelerometer reads
z = −g); dcmimu's is FLU (z up, +g at rest), so y and z are negated here, at the edge.
Timestamps are PX4's microseconds since boot, kept exactly (``Recording.t_ns``).

The magnetometer comes from ``vehicle_magnetometer`` (magnetometer_ga) or ``sensor_mag``
(x, y, z), gauss in FRD: it is converted to µT and FLU and aligned to the IMU samples
(``Recording.mag``).

When the log has ``vehicle_attitude`` (PX4's own estimate, FRD body → NED), it becomes the
recording's reference (``Recording.ref_quat``, FLU body → ENU), interpolated (slerp) to the IMU
samples; NaN outside its time span.
"""

from __future__ import annotations

import pathlib
from typing import Optional

import numpy as np

from dcmimu.errors import InputError

TOPICS = ("sensor_combined", "vehicle_imu")
FRD_TO_FLU = np.array([1.0, -1.0, -1.0])
REFERENCE = "vehicle_attitude"
#: magnetometer topics, in order of preference (gauss, FRD like the IMU)
MAG_TOPICS = ("vehicle_magnetometer", "sensor_mag")
MAG_FIELDS = {"vehicle_magnetometer": "magnetometer_ga", "sensor_mag": None}
# q_enu_flu = Q_ENU_NED ⊗ q_ned_frd ⊗ Q_FRD_FLU (w x y z): NED→ENU swaps x, y and flips z;
# FRD→FLU is half a turn about x.
Q_ENU_NED = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])
Q_FRD_FLU = np.array([0.0, 1.0, 0.0, 0.0])


def _fields(p, data: dict, topic: str, names: list[str]) -> list[np.ndarray]:
    missing = [n for n in names if n not in data]
    if missing:
        raise InputError(f"{p}: topic {topic} lacks field(s) {', '.join(missing)}")
    return [np.asarray(data[n]) for n in names]


def _truncated(p: pathlib.Path) -> bool:
    """Walk the message headers (uint16 size, uint8 type) after the 16-byte file header: does
    the last message run past the end of the file?"""
    import struct

    data = p.read_bytes()
    pos, n = 16, len(data)
    while pos + 3 <= n:
        size = struct.unpack_from("<H", data, pos)[0]
        pos += 3 + size
    return pos != n


def read_ulog(p: pathlib.Path, topic: Optional[str] = None):
    from dcmimu.io.readers import Recording

    try:
        from pyulog import ULog
    except ImportError:
        raise InputError("reading PX4 ULog files needs pyulog: pip install 'dcmimu[ulog]'") from None
    instance = None
    if topic is not None and ":" in topic:  # "vehicle_imu:1": the second instance of a topic
        topic, _, inst = topic.partition(":")
        try:
            instance = int(inst)
        except ValueError:
            raise InputError(f"topic {topic}:{inst}: the instance after ':' must be a number (0, 1, ...)") from None
    try:
        ul = ULog(str(p), message_name_filter_list=([topic] if topic else list(TOPICS)) + [REFERENCE]
                  + list(MAG_TOPICS))
    except Exception as exc:  # pyulog raises its own exception types for bad headers, flags, formats
        raise InputError(f"{p}: not a readable ULog file ({exc})") from None
    if getattr(ul, "file_corruption", False) or _truncated(p):
        # crash logs are what people analyse: keep what pyulog could read, and say so
        import warnings

        from dcmimu.errors import DcmimuWarning

        warnings.warn(f"{p}: the ULog file is truncated or has damaged data; using the {'part' if ul.data_list else 'nothing'} "
                      "pyulog could read (messages after the damage are lost)", DcmimuWarning, stacklevel=3)
    instances: dict = {}
    for d in ul.data_list:
        instances.setdefault(d.name, {})[d.multi_id] = d
    if topic is None:
        topic = next((t for t in TOPICS if t in instances), None)
        if topic is None:
            raise InputError(f"{p}: no sensor_combined or vehicle_imu data in this ULog (enable them in the "
                             "logger profile), or name the topic with --topic")
    elif topic not in instances:
        raise InputError(f"{p}: no topic {topic!r} in this ULog")
    have = sorted(instances[topic])
    if instance is None:
        instance = have[0]  # the first instance of the topic
    elif instance not in instances[topic]:
        raise InputError(f"{p}: topic {topic} has instance(s) {', '.join(map(str, have))}, not {instance}")
    by_name = {name: inst[min(inst)] for name, inst in instances.items()}
    by_name[topic] = instances[topic][instance]
    data = by_name[topic].data
    n = len(next(iter(data.values()))) if data else 0
    if n < 2:
        raise InputError(f"{p}: topic {topic} has {n} samples")
    (ts,) = _fields(p, data, topic, ["timestamp"])
    if topic == "vehicle_imu":
        cols = _fields(p, data, topic, [f"delta_angle[{i}]" for i in range(3)] + [f"delta_velocity[{i}]" for i in range(3)]
                       + ["delta_angle_dt", "delta_velocity_dt"])
        dta = np.asarray(cols[6], dtype=float) * 1e-6
        dtv = np.asarray(cols[7], dtype=float) * 1e-6
        if (dta <= 0).any() or (dtv <= 0).any():
            raise InputError(f"{p}: vehicle_imu has non-positive delta_angle_dt or delta_velocity_dt")
        gyr = np.column_stack(cols[0:3]).astype(float) / dta[:, None]
        acc = np.column_stack(cols[3:6]).astype(float) / dtv[:, None]
    else:
        cols = _fields(p, data, topic, [f"gyro_rad[{i}]" for i in range(3)] + [f"accelerometer_m_s2[{i}]" for i in range(3)])
        gyr = np.column_stack(cols[0:3]).astype(float)
        acc = np.column_stack(cols[3:6]).astype(float)
    ts = np.asarray(ts, dtype=np.int64)
    bad = np.flatnonzero(np.diff(ts) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"{p}: {topic} timestamps do not increase at sample {k + 1} ({int(ts[k - 1])} then {int(ts[k])} us)")
    t_ns = ts * 1000
    ref = _reference(by_name.get(REFERENCE), ts) if topic != REFERENCE else None
    mag, mag_topic = _magnetometer(by_name, ts)
    src = f"{p} ({topic}:{instance}" + (f", magnetometer {mag_topic}" if mag_topic else "") + \
        "; PX4 FRD axes converted to FLU: y and z negated)"
    return Recording(gyr * FRD_TO_FLU, acc * FRD_TO_FLU, ts * 1e-6, None, None, ref, None, src, t_ns, mag)


def _magnetometer(by_name: dict, ts_us: np.ndarray):
    """The first magnetometer topic logged, in µT and FLU on the IMU samples (or None, None)."""
    from dcmimu.io.readers import align_to_imu

    for name in MAG_TOPICS:
        d = by_name.get(name)
        if d is None:
            continue
        base = MAG_FIELDS[name]
        keys = [f"{base}[{i}]" for i in range(3)] if base else ["x", "y", "z"]
        if "timestamp" not in d.data or any(k not in d.data for k in keys):
            continue
        t = np.asarray(d.data["timestamp"], dtype=np.int64)
        m = np.column_stack([np.asarray(d.data[k], dtype=float) for k in keys]) * 100.0 * FRD_TO_FLU
        order = np.argsort(t, kind="stable")
        return align_to_imu(ts_us, t[order], m[order]), name
    return None, None


def _reference(att, ts_us: np.ndarray) -> Optional[np.ndarray]:
    """PX4's vehicle_attitude as FLU → ENU quaternions (w x y z) at the IMU times ``ts_us``."""
    if att is None or any(f"q[{i}]" not in att.data for i in range(4)):
        return None
    from scipy.spatial.transform import Rotation, Slerp

    from dcmimu.orientation import quat_mul

    t_att = np.asarray(att.data["timestamp"], dtype=np.int64)
    q = np.column_stack([np.asarray(att.data[f"q[{i}]"], dtype=float) for i in range(4)])
    keep = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
    keep[1:] &= np.diff(t_att) > 0
    t_att, q = t_att[keep], q[keep]
    if len(t_att) < 2:
        return None
    q = quat_mul(quat_mul(Q_ENU_NED, q / np.linalg.norm(q, axis=1)[:, None]), Q_FRD_FLU)
    out = np.full((len(ts_us), 4), np.nan)
    inside = (ts_us >= t_att[0]) & (ts_us <= t_att[-1])
    if inside.any():
        rot = Slerp(t_att.astype(float), Rotation.from_quat(q[:, [1, 2, 3, 0]]))(ts_us[inside].astype(float))
        out[inside] = rot.as_quat()[:, [3, 0, 1, 2]]
    return out
