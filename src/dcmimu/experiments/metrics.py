"""Orientation errors against a reference, with BROAD's definitions.

With q_err = q_est ⊗ q_ref⁻¹ (navigation frame): inclination error 2·acos(√(w²+z²)),
heading error 2·atan(|z/w|), total error 2·acos(|w|). A 6-D filter has an arbitrary
heading origin, so a constant heading offset is removed first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from dcmimu.orientation import quat_about_z, quat_conj, quat_mul


@dataclass(frozen=True)
class Errors:
    """RMSE in degrees over the evaluated samples."""

    inclination: float
    heading: float
    total: float
    n: int


def error_angles(q_est: np.ndarray, q_ref: np.ndarray, mask: Optional[np.ndarray] = None,
                 remove_heading: str = "first") -> dict:
    """Per-sample inclination, heading and total error (rad) over ``mask``, and the heading
    error signed and unwrapped (``heading_signed``: it grows past ±π as a drift goes on).

    ``remove_heading`` is "first" (offset at the first evaluated sample, as BROAD's 6-D
    comparisons in the issues), "mean" (circular mean offset) or "none".
    """
    q_est = np.asarray(q_est, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    ok = np.isfinite(q_ref).all(1) & np.isfinite(q_est).all(1)
    if mask is not None:
        ok &= np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise ValueError("no samples with both an estimate and a reference to evaluate")
    qe = quat_mul(q_est[idx], quat_conj(q_ref[idx]))
    head = 2 * np.arctan2(qe[:, 3], qe[:, 0])
    if remove_heading == "first":
        off = head[0]
    elif remove_heading == "mean":
        off = np.angle(np.mean(np.exp(1j * head)))
    elif remove_heading == "none":
        off = 0.0
    else:
        raise ValueError(f"remove_heading must be 'first', 'mean' or 'none', got {remove_heading!r}")
    qe = quat_mul(quat_about_z(-off), qe)
    signed = np.unwrap(2 * np.arctan2(qe[:, 3], qe[:, 0]))  # continuous through full turns
    w, z = np.abs(qe[:, 0]), qe[:, 3]
    incl = 2 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0, 1))
    heading = 2 * np.arctan(np.abs(z / np.where(w == 0, np.finfo(float).tiny, w)))
    total = 2 * np.arccos(np.clip(w, 0, 1))
    return dict(index=idx, inclination=incl, heading=heading, total=total, heading_signed=signed)


def rmse(q_est: np.ndarray, q_ref: np.ndarray, mask: Optional[np.ndarray] = None,
         remove_heading: str = "first") -> Errors:
    """RMSE (degrees) of inclination, heading and total error over ``mask``."""
    e = error_angles(q_est, q_ref, mask, remove_heading)
    r = {k: float(np.degrees(np.sqrt(np.mean(e[k] ** 2)))) for k in ("inclination", "heading", "total")}
    return Errors(n=int(e["index"].size), **r)
