"""When does each BROAD sample happen? The IMU's time offset against the optical reference.

    python benchmarks/timing.py [DIR]

An attitude filter takes gyroscope sample k as the rate over the step from t[k-1] to t[k]
and accelerometer sample k as the specific force at t[k]. This script measures, per
trial, how far each sensor sits behind that convention, judged by the reference:

* gyroscope: over windows of 8 samples in the movement phase, the rotation of the
  reference across the window (its rotation vector divided by the window's length)
  against the mean gyroscope over a window moved by L samples (fractional L by linear
  interpolation of the integrated gyroscope), with a 3x3 gain and an offset fitted by
  least squares; the L that leaves the smallest residual is the gyroscope's lag;
* accelerometer: the accelerometer against the specific force the reference implies,
  R_ref^T (p'' + g) with p'' the second derivative (Savitzky-Golay, 31 samples) of the
  reference position, both smoothed alike, moved by L samples; the L with the smallest
  RMS difference is the accelerometer's lag. The reference tracks the marker body, not
  the sensor's centre, so rotation adds lever-arm terms: read the translation trials
  (10, 14, 15) for this one.

A positive lag means the sensor reports an event later than the reference saw it. A lag
common to both sensors is a time offset between the IMU and the reference that no
estimator can see in the IMU data; it shows as error on fast motion in every estimator
alike (``dcmimu benchmark broad DIR --shift-ms 2`` removes it for all of them). Printed:
lags in samples and ms, and the residuals at lag 0 and at the best lag.
"""

from __future__ import annotations

import pathlib
import sys

import h5py
import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

LAGS = np.round(np.arange(-2.0, 3.0001, 0.05), 2)
WINDOW = 8


def filled(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a`` with non-finite rows replaced by the previous finite one, and the finite mask."""
    ok = np.isfinite(a).all(1)
    first = int(np.argmax(ok))
    idx = np.where(ok, np.arange(len(a)), 0)
    np.maximum.accumulate(idx, out=idx)
    idx[:first] = first
    return a[idx], ok


def best(res: np.ndarray) -> float:
    """The lag at the smallest residual, refined by a parabola through it and its neighbours."""
    i = int(np.nanargmin(res))
    if 0 < i < len(res) - 1:
        a, b, c = res[i - 1], res[i], res[i + 1]
        den = a - 2 * b + c
        if den > 0:
            return float(LAGS[i] + 0.5 * (a - c) / den * (LAGS[1] - LAGS[0]))
    return float(LAGS[i])


def gyro_lag(gyr, rot, ok, move, h) -> tuple[float, float, float]:
    """(lag in samples, residual at lag 0, residual at the best lag), residuals in deg/s."""
    start = np.arange(4, len(gyr) - WINDOW - 8, WINDOW)
    end = start + WINDOW
    use = ok[start] & ok[end] & move[start] & move[end]
    start, end = start[use], end[use]
    ref_rate = (rot[start].inv() * rot[end]).as_rotvec() / (WINDOW * h)
    # integral of the gyroscope, sample j held over [j - 1, j] (the filter's convention)
    cum = np.vstack([np.zeros((1, 3)), np.cumsum(gyr, axis=0)])  # cum[j] = integral up to t[j - 1]
    grid = np.arange(len(cum), dtype=float) - 1.0
    X1 = np.ones((len(start), 1))
    res = np.empty(len(LAGS))
    for n, lag in enumerate(LAGS):
        a = np.column_stack([np.interp(start + lag, grid, cum[:, i]) for i in range(3)])
        b = np.column_stack([np.interp(end + lag, grid, cum[:, i]) for i in range(3)])
        X = np.hstack([(b - a) / WINDOW, X1])
        coef, *_ = np.linalg.lstsq(X, ref_rate, rcond=None)
        res[n] = np.sqrt(np.mean((ref_rate - X @ coef) ** 2))
    res = np.degrees(res)
    return best(res), float(res[LAGS == 0.0][0]), float(np.nanmin(res))


def acc_lag(acc, rot, pos, ok, move, h, g0=9.81) -> tuple[float, float, float]:
    """(lag in samples, RMS difference at lag 0, at the best lag), m/s^2."""
    pdd = savgol_filter(pos, 31, 3, deriv=2, delta=h, axis=0)
    implied = rot.inv().apply(pdd + np.array([0.0, 0.0, g0]))
    measured = savgol_filter(acc, 31, 3, axis=0)
    use = ok & move
    use[:40] = use[-40:] = False
    t = np.arange(len(acc), dtype=float)
    res = np.empty(len(LAGS))
    for n, lag in enumerate(LAGS):
        moved = np.column_stack([np.interp(t - lag, t, implied[:, i]) for i in range(3)])
        res[n] = np.sqrt(np.mean((measured[use] - moved[use]) ** 2))
    return best(res), float(res[LAGS == 0.0][0]), float(np.nanmin(res))


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    files = sorted(d.glob("*.hdf5"))
    if not files:
        sys.exit(f"{d}: no BROAD .hdf5 files (pass the directory as the first argument)")
    print(f"{'trial':<8}{'gyro lag':>18}{'residual 0 / best':>22}{'accel lag':>18}{'residual 0 / best':>22}")
    print(f"{'':<8}{'samples (ms)':>18}{'deg/s':>22}{'samples (ms)':>18}{'m/s^2':>22}")
    lags = []
    for f in files:
        with h5py.File(f, "r") as fh:
            gyr, acc = fh["imu_gyr"][:], fh["imu_acc"][:]
            quat, pos = fh["opt_quat"][:], fh["opt_pos"][:]
            move = fh["movement"][:].astype(bool)
            h = 1.0 / float(fh.attrs["sampling_rate"])
        quat, qok = filled(quat)
        pos, pok = filled(pos)
        rot = Rotation.from_quat(quat[:, [1, 2, 3, 0]])
        lg, g0r, g1r = gyro_lag(gyr, rot, qok, move, h)
        la, a0r, a1r = acc_lag(acc, rot, pos, qok & pok, move, h)
        lags.append((lg, la))
        ms = 1000 * h
        print(f"{f.stem[:6]:<8}{lg:>9.2f} ({lg * ms:4.1f})      {g0r:6.2f} / {g1r:5.2f}"
              f"{la:>11.2f} ({la * ms:4.1f})      {a0r:6.3f} / {a1r:5.3f}")
    lg = np.array(lags)
    print(f"{'median':<8}{np.median(lg[:, 0]):>9.2f} ({np.median(lg[:, 0]) * ms:4.1f})"
          f"{'':>22}{np.median(lg[:, 1]):>9.2f} ({np.median(lg[:, 1]) * ms:4.1f})")


if __name__ == "__main__":
    main()
