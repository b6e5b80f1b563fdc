"""ROS 1 (``.bag``) and ROS 2 (folder with ``metadata.yaml``, or ``.db3``/``.mcap``) bags with
``sensor_msgs/Imu`` via rosbags (optional extra ``dcmimu[ros]``).

The messages' own orientation estimate (when the driver fills it in) becomes the
recording's reference, ``Recording.ref_quat``, for ``dcmimu benchmark``. A
``sensor_msgs/MagneticField`` topic (tesla), when the bag has exactly one, becomes
``Recording.mag`` in µT, aligned to the IMU samples.

ROS (REP 103) uses the same body convention as dcmimu (FLU; the accelerometer includes
gravity, +g up at rest), so values pass unchanged. Time: ``header.stamp`` in integer
nanoseconds, kept exactly (``Recording.t_ns``); a zero stamp falls back to the bag's
receive time.
"""

from __future__ import annotations

import pathlib
from typing import Optional

import numpy as np

from dcmimu.errors import InputError

IMU_TYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
MAG_TYPES = ("sensor_msgs/msg/MagneticField", "sensor_msgs/MagneticField")


def is_rosbag(p: pathlib.Path) -> bool:
    if p.is_dir():
        return (p / "metadata.yaml").exists()
    return p.suffix.lower() in (".bag", ".db3", ".mcap")


def read_rosbag(p: pathlib.Path, topic: Optional[str] = None):
    from dcmimu.io.readers import Recording

    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError("reading ROS bags needs rosbags: pip install 'dcmimu[ros]'") from None
    path = p.parent if p.suffix.lower() in (".db3", ".mcap") and (p.parent / "metadata.yaml").exists() else p
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:  # rosbags raises its own error types for damaged bags
        raise InputError(f"{p}: not a readable ROS bag ({exc})") from None
    try:
        imu = [c for c in reader.connections if c.msgtype in IMU_TYPES]
        if topic is not None:
            imu = [c for c in imu if c.topic == topic]
            if not imu:
                topics = sorted({c.topic + " (" + c.msgtype + ")" for c in reader.connections})
                raise InputError(f"{p}: no sensor_msgs/Imu topic {topic!r}; topics: {', '.join(topics) or 'none'}")
        else:
            names = sorted({c.topic for c in imu})
            if not names:
                topics = sorted({c.topic + " (" + c.msgtype + ")" for c in reader.connections})
                raise InputError(f"{p}: no sensor_msgs/Imu topic in this bag; topics: {', '.join(topics) or 'none'}")
            if len(names) > 1:
                raise InputError(f"{p}: several IMU topics ({', '.join(names)}); choose one with topic= (CLI: --topic)")
        mags = [c for c in reader.connections if c.msgtype in MAG_TYPES]
        mag_topics = sorted({c.topic for c in mags})
        mags = mags if len(mag_topics) == 1 else []
        stamps, gyr, acc, ori = [], [], [], []
        m_stamps, m_vals = [], []
        try:
            # (an empty connection list would mean every message to rosbags)
            for conn, bag_ns, raw in (reader.messages(connections=mags) if mags else ()):
                m = reader.deserialize(raw, conn.msgtype)
                s = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
                m_stamps.append(s if s > 0 else int(bag_ns))
                f = m.magnetic_field
                m_vals.append((f.x * 1e6, f.y * 1e6, f.z * 1e6))
            for conn, bag_ns, raw in reader.messages(connections=imu):
                m = reader.deserialize(raw, conn.msgtype)
                s = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
                stamps.append(s if s > 0 else int(bag_ns))
                gyr.append((m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z))
                acc.append((m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z))
                o = m.orientation
                # REP 145: orientation_covariance[0] == -1 means "no orientation estimate"
                known = float(m.orientation_covariance[0]) != -1.0
                ori.append((o.w, o.x, o.y, o.z) if known else (np.nan,) * 4)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(f"{p}: damaged message in the bag ({exc})") from None
    finally:
        reader.close()
    if len(stamps) < 2:
        raise InputError(f"{p}: {len(stamps)} IMU messages on {imu[0].topic}")
    t_ns = np.asarray(stamps, dtype=np.int64)
    bad = np.flatnonzero(np.diff(t_ns) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"{p}: IMU header stamps do not increase at message {k + 1} ({int(t_ns[k - 1])} then {int(t_ns[k])} ns)")
    mag = None
    src = f"{p} ({imu[0].topic})"
    if m_stamps:
        from dcmimu.io.readers import align_to_imu

        order = np.argsort(np.asarray(m_stamps, dtype=np.int64), kind="stable")
        mag = align_to_imu(t_ns, np.asarray(m_stamps, dtype=np.int64)[order], np.asarray(m_vals, dtype=float)[order])
        src = f"{p} ({imu[0].topic}, magnetometer {mags[0].topic})"
    return Recording(np.asarray(gyr, dtype=float), np.asarray(acc, dtype=float), t_ns * 1e-9, None, None,
                     _reference(np.asarray(ori, dtype=float)), None, src, t_ns, mag)


def _reference(q: np.ndarray) -> Optional[np.ndarray]:
    """The Imu messages' own orientation (body → ENU, w x y z), normalised; NaN rows where a
    message has none (covariance[0] = −1, or a zero quaternion); None when no message has one."""
    n = np.linalg.norm(q, axis=1)
    ok = np.isfinite(n) & (n > 0.5)
    if not ok.any():
        return None
    out = np.full_like(q, np.nan)
    out[ok] = q[ok] / n[ok, None]
    return out
