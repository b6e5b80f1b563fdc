"""The time offset of an IMU's samples against a reference orientation.

An attitude filter takes gyroscope sample k as the rate over the step from t[k-1] to t[k]
and accelerometer sample k as the specific force at t[k]. :func:`gyro_lag` and
:func:`acc_lag` measure, from a recording with a reference, how many samples each sensor
sits behind that convention (positive: it reports an event later than the reference saw
it). Nothing here runs a filter: a lag common to both sensors is invisible in the IMU data
and adds an error of about |ω| × lag to every estimator alike (``benchmarks/timing.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

from dcmimu.errors import InputError

#: lags tried, samples
LAGS = np.round(np.arange(-2.0, 3.0001, 0.05), 2)


@dataclass(frozen=True)
class LagFit:
    """The lag that fits best, in samples, and the residual at lag 0 and at that lag.

    Residuals are RMS: rad/s for the gyroscope, m/s² for the accelerometer.
    """

    lag: float
    residual_at_zero: float
    residual: float


def _filled(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a`` with non-finite rows replaced by the last finite one before (or the first after), and the finite mask."""
    ok = np.isfinite(a).all(1)
    if not ok.any():
        raise InputError("the reference has no finite sample")
    idx = np.where(ok, np.arange(len(a)), 0)
    np.maximum.accumulate(idx, out=idx)
    idx[:int(np.argmax(ok))] = int(np.argmax(ok))
    return a[idx], ok


def _check(x: np.ndarray, quat, what: str) -> None:
    q = np.asarray(quat)
    if x.ndim != 2 or x.shape[1] != 3 or q.ndim != 2 or q.shape[1] != 4 or len(x) != len(q):
        raise InputError(f"{what} must be (N, 3) and the reference quaternions (N, 4) for the same N, "
                         f"got {x.shape} and {q.shape}")


def _rotation(quat: np.ndarray) -> tuple[Rotation, np.ndarray]:
    q, ok = _filled(np.asarray(quat, dtype=float))
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]), ok


def _best(res: np.ndarray) -> float:
    """The lag at the smallest residual, refined by a parabola through it and its neighbours."""
    i = int(np.nanargmin(res))
    if 0 < i < len(res) - 1:
        a, b, c = res[i - 1], res[i], res[i + 1]
        den = a - 2 * b + c
        if den > 0:
            return float(LAGS[i] + 0.5 * (a - c) / den * (LAGS[1] - LAGS[0]))
    return float(LAGS[i])


def _fit(res: np.ndarray) -> LagFit:
    return LagFit(_best(res), float(res[LAGS == 0.0][0]), float(np.nanmin(res)))


class _Windows:
    """Reference rates over windows of the movement, and the integrated gyroscope to compare them with."""

    def __init__(self, gyr, quat, rate, mask, window):
        gyr = np.asarray(gyr, dtype=float)
        _check(gyr, quat, "the gyroscope samples")
        rot, ok = _rotation(quat)
        if mask is not None:
            ok = ok & np.asarray(mask, dtype=bool)
        start = np.arange(4, len(gyr) - window - 8, window)
        use = ok[start] & ok[start + window]
        self.start = start[use]
        self.end = self.start + window
        self.window = window
        if self.start.size < 20:
            raise InputError("too few reference windows to compare the gyroscope with")
        self.ref_rate = (rot[self.start].inv() * rot[self.end]).as_rotvec() * (rate / window)
        self.cum = np.vstack([np.zeros((1, 3)), np.cumsum(gyr, axis=0)])  # cum[j]: integral up to t[j - 1]
        self.grid = np.arange(len(self.cum), dtype=float) - 1.0

    def gyro(self, lag):
        """Mean gyroscope over each window moved by ``lag`` samples."""
        a = np.column_stack([np.interp(self.start + lag, self.grid, self.cum[:, i]) for i in range(3)])
        b = np.column_stack([np.interp(self.end + lag, self.grid, self.cum[:, i]) for i in range(3)])
        return (b - a) / self.window

    def fit(self, lag):
        """Least-squares ref_rate = M g + o: (M, o, RMS residual in rad/s)."""
        X = np.hstack([self.gyro(lag), np.ones((self.start.size, 1))])
        coef, *_ = np.linalg.lstsq(X, self.ref_rate, rcond=None)
        return coef[:3].T, coef[3], float(np.sqrt(np.mean((self.ref_rate - X @ coef) ** 2)))


def gyro_lag(gyr: np.ndarray, quat: np.ndarray, rate: float, mask: Optional[np.ndarray] = None,
             window: int = 8) -> LagFit:
    """The gyroscope's lag, samples, against the reference orientation ``quat``.

    Over windows of ``window`` samples (where ``mask`` holds at both ends), the reference's
    rotation across the window (rotation vector / duration) is compared with the mean
    gyroscope over the window moved by L samples (fractional L: the integrated gyroscope,
    each sample held over the step it ends, interpolated linearly), after a least-squares
    3x3 gain and offset. The L with the smallest RMS residual is returned.

    Parameters
    ----------
    gyr : (N, 3) rad/s.  quat : (N, 4) reference (w, x, y, z), sensor to navigation; NaN
        rows are skipped.  rate : Hz.  mask : (N,) bool, the samples to use (default all).
    """
    w = _Windows(gyr, quat, rate, mask, window)
    return _fit(np.array([w.fit(lag)[2] for lag in LAGS]))


def gyro_matrix(gyr: np.ndarray, quat: np.ndarray, rate: float, mask: Optional[np.ndarray] = None,
                lag: Optional[float] = None, window: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The 3x3 matrix M and offset o (rad/s) with reference rate ≈ M·gyro + o, least squares.

    Windows as in :func:`gyro_lag`, the gyroscope moved by ``lag`` samples (default: the
    lag :func:`gyro_lag` finds). M − I holds the gyroscope's scale errors (diagonal) and
    its cross-axis sensitivity and misalignment against the reference (off-diagonal); only
    axes the recording turns about are determined.
    """
    w = _Windows(gyr, quat, rate, mask, window)
    if lag is None:
        lag = _best(np.array([w.fit(x)[2] for x in LAGS]))
    M, o, _ = w.fit(lag)
    return M, o


def acc_lag(acc: np.ndarray, quat: np.ndarray, acc_nav: np.ndarray, mask: Optional[np.ndarray] = None,
            g0: float = 9.81) -> LagFit:
    """The accelerometer's lag, samples, against the specific force the reference implies.

    The implied specific force is R_refᵀ (acc_nav + g0 ẑ), ``acc_nav`` being the reference's
    non-gravitational acceleration in the navigation frame (z up), m/s²; it is moved by L
    samples and compared with ``acc`` (N, 3, m/s²) over ``mask``. Smooth both alike first
    when they are noisy. If the reference tracks a point away from the sensor, rotation
    adds lever-arm terms: prefer recordings that translate more than they rotate.
    """
    acc = np.asarray(acc, dtype=float)
    _check(acc, quat, "the accelerometer samples")
    _check(np.asarray(acc_nav, dtype=float), quat, "acc_nav")
    rot, ok = _rotation(quat)
    nav, nok = _filled(np.asarray(acc_nav, dtype=float))
    ok = ok & nok
    if mask is not None:
        ok = ok & np.asarray(mask, dtype=bool)
    ok[:8] = ok[-8:] = False
    if ok.sum() < 100:
        raise InputError("too few reference samples to measure the accelerometer's lag")
    implied = rot.inv().apply(nav + np.array([0.0, 0.0, g0]))
    t = np.arange(len(acc), dtype=float)
    res = np.empty(LAGS.size)
    for n, lag in enumerate(LAGS):
        moved = np.column_stack([np.interp(t - lag, t, implied[:, i]) for i in range(3)])
        res[n] = np.sqrt(np.mean((acc[ok] - moved[ok]) ** 2))
    return _fit(res)
