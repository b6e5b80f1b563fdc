"""The paper's comparison filters: Madgwick and Mahony (IMU versions), written from the equations.

Same call shape as :func:`dcmimu.estimate`; the result is a :class:`BaselineResult` with
only what these filters estimate: the orientation, its Euler angles and DCM vector, a bias
(zero for Madgwick; minus the integral term for Mahony, whose ω′ = ω + Kp·e + b_int), the
status and periods per sample, and the gains that were used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from dcmimu._kernels import baselines as _kb
from dcmimu._kernels.aot import native as _native
from dcmimu.errors import InputError
from dcmimu.filter import prepare_inputs
from dcmimu.orientation import dcm_from_quat, euler_from_quat, quat_from_euler


@dataclass(frozen=True)
class BaselineResult:
    """Output of :func:`madgwick` and :func:`mahony`: one row per input sample.

    Attributes
    ----------
    quat : (N, 4) ndarray
        Orientation (w, x, y, z), sensor → navigation, z up.
    roll, pitch, yaw : (N,) ndarray
        ZYX Euler angles, rad (yaw relative to the start).
    dcm : (N, 3) ndarray
        Gravity direction in the sensor frame.
    bias : (N, 3) ndarray
        rad/s: zeros (Madgwick) or minus Mahony's integral term.
    status : (N,) ndarray of int8
        0 full step, 1 predict only, 2 skipped, as for :func:`dcmimu.estimate`.
    dt : (N,) ndarray
        Sample period of each row, s.
    gains : dict
        The filter's gains (beta, or kp and ki).
    """

    quat: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    dcm: np.ndarray
    bias: np.ndarray
    status: np.ndarray
    dt: np.ndarray
    gains: dict

    def __len__(self) -> int:
        return self.quat.shape[0]


def _prepare(gyr, acc, rate, dt, t, init):
    g, a, h = prepare_inputs(gyr, acc, rate=rate, dt=dt, t=t)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    if init == "accel":
        ok = np.flatnonzero(np.isfinite(a).all(1) & (np.linalg.norm(a, axis=1) > 0))
        if ok.size:
            ax, ay, az = a[ok[0]]
            q = quat_from_euler(np.arctan2(ay, az), np.arctan2(-ax, np.hypot(ay, az)), 0.0)
    elif init != "identity":
        raise InputError(f"init must be 'accel' or 'identity', got {init!r}")
    return g, a, h, np.ascontiguousarray(q, dtype=np.float64)


_madgwick_run = _native(_kb.madgwick_run)
_mahony_run = _native(_kb.mahony_run)


def _result(q_out, bias, status, h, gains: dict) -> BaselineResult:
    e = euler_from_quat(q_out)
    return BaselineResult(quat=q_out, roll=e[:, 0], pitch=e[:, 1], yaw=e[:, 2], dcm=dcm_from_quat(q_out), bias=bias,
                          status=status, dt=h, gains=gains)


def madgwick(gyr: ArrayLike, acc: ArrayLike, *, rate: Optional[float] = None,
             dt: Union[float, ArrayLike, None] = None, t: Optional[ArrayLike] = None,
             beta: float = 0.1, init: Literal["accel", "identity"] = "accel") -> BaselineResult:
    """Madgwick's gradient-descent IMU filter (paper setting β = 0.1, rad/s).

    Units and timing as :func:`dcmimu.estimate`. ``init="identity"`` starts level.
    """
    if not (np.isfinite(beta) and beta >= 0):
        raise InputError(f"beta must be a finite number >= 0, got {beta!r}")
    g, a, h, q = _prepare(gyr, acc, rate, dt, t, init)
    out = np.empty((g.shape[0], 4))
    status = np.empty(g.shape[0], dtype=np.int8)
    _madgwick_run(q, g, a, h, float(beta), out, status)
    return _result(out, np.zeros((g.shape[0], 3)), status, h, dict(beta=float(beta)))


def mahony(gyr: ArrayLike, acc: ArrayLike, *, rate: Optional[float] = None,
           dt: Union[float, ArrayLike, None] = None, t: Optional[ArrayLike] = None,
           kp: float = 0.5, ki: float = 0.0, init: Literal["accel", "identity"] = "accel") -> BaselineResult:
    """Mahony's explicit complementary filter, IMU version (paper: Kp = 0.5, Ki = 0; 1/s).

    ``kp`` is in the paper's convention (Madgwick's code stores twoKp = 2·kp and
    multiplies by e/2: the same filter).
    """
    for name, v in (("kp", kp), ("ki", ki)):
        if not (np.isfinite(v) and v >= 0):
            raise InputError(f"{name} must be a finite number >= 0, got {v!r}")
    g, a, h, q = _prepare(gyr, acc, rate, dt, t, init)
    n = g.shape[0]
    out = np.empty((n, 4))
    b_out = np.empty((n, 3))
    status = np.empty(n, dtype=np.int8)
    _mahony_run(q, np.zeros(3), g, a, h, float(kp), float(ki), out, b_out, status)
    return _result(out, -b_out, status, h, dict(kp=float(kp), ki=float(ki)))
