"""Quaternion and Euler-angle conversions (numpy, vectorised).

Quaternions are (w, x, y, z), Hamilton product, sensor → navigation (z up). Euler
angles are ZYX: R = Rz(yaw)·Ry(pitch)·Rx(roll).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def quat_mul(p: ArrayLike, q: ArrayLike) -> np.ndarray:
    """Hamilton product p ⊗ q of (..., 4) arrays."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quat_conj(q: ArrayLike) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1
    return q


def quat_from_euler(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> np.ndarray:
    """Quaternion of ZYX Euler angles (rad)."""
    hr, hp, hy = (np.asarray(v, dtype=float) / 2 for v in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    return np.stack([cy * cp * cr + sy * sp * sr,
                     cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr,
                     sy * cp * cr - cy * sp * sr], axis=-1)


def euler_from_quat(q: ArrayLike) -> np.ndarray:
    """(..., 3) roll, pitch, yaw (rad, ZYX) of quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - x * z), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_about_z(angle: ArrayLike) -> np.ndarray:
    """Rotation by ``angle`` (rad) about the navigation z axis."""
    a = np.asarray(angle, dtype=float) / 2
    zero = np.zeros_like(a)
    return np.stack([np.cos(a), zero, zero, np.sin(a)], axis=-1)


def dcm_from_quat(q: ArrayLike) -> np.ndarray:
    """The DCM vector (bottom row of R: gravity direction in the sensor frame) of quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([2 * (x * z - w * y), 2 * (w * x + y * z), w * w - x * x - y * y + z * z], axis=-1)


def body_rates(q: ArrayLike, t: ArrayLike) -> np.ndarray:
    """(N, 3) body rates (rad/s): row k is the constant rate that turns q[k-1] into q[k]
    over t[k] − t[k-1] (row 0: zero). Rows touching a non-finite quaternion are NaN."""
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    dq = quat_mul(quat_conj(q[:-1]), q[1:])
    dq = dq * np.where(dq[:, :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(dq[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(s, dq[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(s[:, None] > 0, dq[:, 1:] / s[:, None], 0.0)
        w = axis * (ang / np.diff(t))[:, None]
    return np.vstack((np.zeros((1, 3)), w))


_H = 0.5 ** 0.5
#: Output frames: (navigation-frame change, body-frame change) as unit quaternions (w, x, y, z).
#: dcmimu works in ENU-like axes (x, y level, z up; x along the initial heading, yaw being
#: relative) with FLU sensor axes. q_out = N ⊗ q ⊗ B*, i.e. R_out = R(N) · R · R(B)ᵀ.
FRAMES = {
    "enu": ((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
    # NWU: x north = ENU y, y west = −ENU x (a −90° turn about z); body unchanged (FLU)
    "nwu": ((_H, 0.0, 0.0, -_H), (1.0, 0.0, 0.0, 0.0)),
    # NED: x = ENU y, y = ENU x, z = −ENU z (180° about (1, 1, 0)/√2); body FRD (180° about x)
    "ned": ((0.0, _H, _H, 0.0), (0.0, 1.0, 0.0, 0.0)),
}


def to_frame(q: ArrayLike, frame: str = "enu") -> np.ndarray:
    """Quaternions (w, x, y, z) re-expressed in an output frame of :data:`FRAMES`, w ≥ 0."""
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    n, b = (np.asarray(v) for v in FRAMES[frame])
    out = quat_mul(quat_mul(n, q), quat_conj(b))
    return out * np.where(out[..., :1] < 0, -1.0, 1.0)


def body_matrix(frame: str = "enu") -> np.ndarray:
    """The 3×3 matrix that takes a vector from dcmimu's body axes (FLU) to ``frame``'s body
    axes (FRD for "ned": x, −y, −z). Every frame's body axes are FLU's up to signs and order,
    so standard deviations transform with its absolute values."""
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    w, x, y, z = FRAMES[frame][1]  # q_out = N q B*: a body vector v becomes R(B) v
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_from_rotvec(v: ArrayLike) -> np.ndarray:
    """(N, 4) quaternions (w, x, y, z) of rotation vectors (N, 3): angle |v| about v/|v|."""
    v = np.asarray(v, dtype=float)
    ang = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(ang[..., None] > 0, v / ang[..., None], 0.0)
    return np.concatenate((np.cos(ang / 2)[..., None], axis * np.sin(ang / 2)[..., None]), axis=-1)


def quat_rotate(q: ArrayLike, v: ArrayLike) -> np.ndarray:
    """The vectors v (..., 3) rotated by the unit quaternions q (..., 4): R(q) v."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
