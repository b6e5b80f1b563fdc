"""When does each BROAD sample happen? The IMU's time offset against the optical reference.

    python benchmarks/timing.py [DIR]

An attitude filter takes gyroscope sample k as the rate over the step from t[k-1] to t[k]
and accelerometer sample k as the specific force at t[k]. This script measures, per
trial, how far each sensor sits behind that convention, judged by the reference:

The method is :mod:`dcmimu.experiments.timing`:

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

from dcmimu.experiments.timing import acc_lag, gyro_lag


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
        g = gyro_lag(gyr, quat, 1.0 / h, move)
        # the reference position differentiated twice (NaN near gaps, left out); both smoothed alike
        pdd = savgol_filter(pos, 31, 3, deriv=2, delta=h, axis=0)
        a = acc_lag(savgol_filter(acc, 31, 3, axis=0), quat, pdd, move)
        lg, g0r, g1r = g.lag, np.degrees(g.residual_at_zero), np.degrees(g.residual)
        la, a0r, a1r = a.lag, a.residual_at_zero, a.residual
        lags.append((lg, la))
        ms = 1000 * h
        print(f"{f.stem[:6]:<8}{lg:>9.2f} ({lg * ms:4.1f})      {g0r:6.2f} / {g1r:5.2f}"
              f"{la:>11.2f} ({la * ms:4.1f})      {a0r:6.3f} / {a1r:5.3f}")
    lg = np.array(lags)
    print(f"{'median':<8}{np.median(lg[:, 0]):>9.2f} ({np.median(lg[:, 0]) * ms:4.1f})"
          f"{'':>22}{np.median(lg[:, 1]):>9.2f} ({np.median(lg[:, 1]) * ms:4.1f})")


if __name__ == "__main__":
    main()
