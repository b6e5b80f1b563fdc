"""Calibration workflows: from recordings to a :class:`~dcmimu.calibration.model.Calibration`.

Each function takes recordings already read (``(name, Recording)`` pairs, e.g. from
:func:`dcmimu.io.read`), the calibration to start from (parts not fitted are kept from it),
and returns a small report: the new calibration and what the fit saw. ``dcmimu calibrate``
is a thin shell that reads the files, calls these and prints the reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from dcmimu.calibration.model import (MIN_REFERENCE_RATE, AccelFit, Calibration, GyroFit, MagFit, SensorCalibration,
                                      accel_from_warmups, ellipsoid_fit, gyro_bias_static, gyro_fit, gyro_from_warmup,
                                      six_position, smooth_temperature, static_segments, two_temperatures)
from dcmimu.errors import InputError

Named = Sequence[tuple]  # (name, Recording) pairs


def _rate_of(rec) -> float:
    return rec.rate if rec.rate is not None else 1.0 / float(np.median(np.diff(rec.t)))


@dataclass(frozen=True)
class AccelReport:
    """The six-position fit: the calibration, each static pose (file, first and end sample,
    mean reading in m/s²), the fit (bias, gain, residuals) and the poses' temperatures (°C)."""

    calibration: Calibration
    poses: list
    fit: AccelFit
    temperatures: list = field(default_factory=list)


def accel_six_position(recordings: Named, g0: float, *, min_static_s: float = 3.0,
                       base: Optional[Calibration] = None) -> AccelReport:
    """Accelerometer bias and gain from static poses (each axis up and down) in the recordings."""
    base = base or Calibration()
    poses, temps = [], []
    for name, rec in recordings:
        segs = static_segments(rec.gyr, rec.acc, _rate_of(rec), min_s=min_static_s)
        if not segs:
            raise InputError(f"{name}: no static stretch of at least {min_static_s} s found; hold the IMU still")
        for a, b in segs:
            poses.append((name, a, b, rec.acc[a:b].mean(0)))
            if rec.temperature is not None:
                temps.append(float(np.mean(rec.temperature[a:b])))
    fit = six_position(np.array([p[3] for p in poses]), g0)
    fitted = dict(base.fitted_from, accel=dict(
        method="six-position (Won & Golnaraghi)", files=[str(n) for n, _ in recordings], poses=len(poses), g0=g0,
        temperature=float(np.mean(temps)) if temps else None,
        residual_rms=float(np.sqrt(np.mean(fit.residuals ** 2)))))
    cal = Calibration(base.gyr, SensorCalibration.at(fit.bias, fit.gain), fitted)
    return AccelReport(cal, poses, fit, temps)


@dataclass(frozen=True)
class GyroReport:
    """The gyroscope fit: the calibration, and either the regression (``fit``) or the static
    bias (``static_bias``, rad/s, with the number of samples it used)."""

    calibration: Calibration
    fit: Optional[GyroFit] = None
    static_bias: Optional[np.ndarray] = None
    samples: int = 0


def gyro(recordings: Named, *, static: bool = False, base: Optional[Calibration] = None) -> GyroReport:
    """Gyroscope gain and bias against the recordings' reference rate, or (``static``) the
    bias alone from their still parts (the gain kept from ``base``)."""
    from dcmimu.orientation import body_rates

    base = base or Calibration()
    files = [str(n) for n, _ in recordings]
    if static:
        parts = []
        for name, rec in recordings:
            segs = static_segments(rec.gyr, rec.acc, _rate_of(rec))
            if not segs:
                raise InputError(f"{name}: no static stretch found; keep the IMU still for a few seconds")
            parts += [rec.gyr[a:b] for a, b in segs]
        bias = gyro_bias_static(np.vstack(parts))
        sc = SensorCalibration.at(bias, base.gyr.gain_offset)
        n = int(sum(len(p) for p in parts))
        info = dict(method="static bias", files=files, samples=n)
        fit = None
    else:
        meas, ref = [], []
        for name, rec in recordings:
            if rec.ref_quat is None:
                raise InputError(f"{name}: no reference orientation (ref_qw..ref_qz columns or opt_quat) to "
                                 "take the reference rate from; use --static for a bias-only calibration")
            t = rec.t if rec.t is not None else np.arange(len(rec)) / rec.rate
            meas.append(rec.gyr[1:])
            ref.append(body_rates(rec.ref_quat, t)[1:])
        fit = gyro_fit(np.vstack(meas), np.vstack(ref))
        sc = SensorCalibration.at(fit.bias, fit.gain)
        info = dict(method="regression against the reference rate", files=files,
                    min_reference_rate=MIN_REFERENCE_RATE, rms_rad_s=fit.rms.tolist())
        bias, n = None, 0
    temps = [float(np.mean(r.temperature)) for _, r in recordings if r.temperature is not None]
    info["temperature"] = float(np.mean(temps)) if temps else None
    return GyroReport(Calibration(sc, base.acc, dict(base.fitted_from, gyro=info)), fit, bias, n)


@dataclass(frozen=True)
class TemperatureReport:
    """The temperature fit: the calibration and what it was fitted from (``info``)."""

    calibration: Calibration
    info: dict
    note: str = ""


def _temperature_of(cal: Calibration, name: str) -> float:
    for part in ("accel", "gyro"):
        t = (cal.fitted_from.get(part) or {}).get("temperature")
        if t is not None:
            return float(t)
    raise InputError(f"{name}: does not record the temperature it was made at (was the temp column missing?)")


def temperature_from_two(calibrations: Sequence[tuple], base: Optional[Calibration] = None) -> TemperatureReport:
    """Bias and gain slopes from two calibrations (``(name, Calibration)``) made at two
    temperatures: the line through them."""
    if len(calibrations) != 2:
        raise InputError("strategy (a) needs exactly two calibration files, made at two temperatures")
    base = base or Calibration()
    (ta, ca), (tb, cb) = sorted(((_temperature_of(c, n), c) for n, c in calibrations), key=lambda x: x[0])
    gyr = two_temperatures(ca.gyr, ta, cb.gyr, tb)
    acc = two_temperatures(ca.acc, ta, cb.acc, tb)
    info = dict(method="two temperatures", files=[str(n) for n, _ in calibrations], temperatures=[ta, tb])
    return TemperatureReport(Calibration(gyr, acc, dict(base.fitted_from, temperature=info)), info)


def temperature_from_warmups(recordings: Named, g0: float, *, window: int = 501,
                             base: Optional[Calibration] = None) -> TemperatureReport:
    """Gyroscope bias slopes from static warm-up recordings (the temperature logged with every
    sample); with six warm-ups, one per pose, the accelerometer's too."""
    base = base or Calibration()
    temps, gyrs, poses = [], [], []
    for name, rec in recordings:
        if rec.temperature is None:
            raise InputError(f"{name}: no temperature column (temp); the warm-up strategy needs the IMU "
                             "temperature logged with every sample")
        T = smooth_temperature(rec.temperature, window)
        temps.append(T)
        gyrs.append(rec.gyr)
        poses.append((T, rec.acc))
    gyr = gyro_from_warmup(np.concatenate(temps), np.vstack(gyrs), gain=base.gyr)
    acc = base.acc
    note = "accelerometer kept from --base (give six warm-ups, one per pose, to fit it)"
    if len(poses) >= 6:
        acc, extra = accel_from_warmups(poses, g0)
        note = f"accelerometer from {len(poses)} warm-ups at {extra['t_lo']:.1f} and {extra['t_hi']:.1f} C"
    info = dict(method="warm-up regression", files=[str(n) for n, _ in recordings], window=window,
                temperature_range=[float(min(t.min() for t in temps)), float(max(t.max() for t in temps))])
    return TemperatureReport(Calibration(gyr, acc, dict(base.fitted_from, temperature=info)), info, note)


@dataclass(frozen=True)
class MagReport:
    """The magnetometer fit: the calibration (the base's other parts kept), the fit, and the
    samples it used (µT, raw), for a plot."""

    calibration: Calibration
    fit: MagFit
    samples: np.ndarray


def magnetometer(recordings: Named, *, base: Optional[Calibration] = None) -> MagReport:
    """Hard and soft iron (ellipsoid fit) from recordings that turn the sensor through many
    orientations, away from iron and magnets (a slow figure-of-eight in every direction)."""
    base = base or Calibration()
    parts = []
    for name, rec in recordings:
        if rec.mag is None:
            raise InputError(f"{name}: no magnetometer in this file (CSV: mx, my, mz columns; BROAD: imu_mag; "
                             "ULog: vehicle_magnetometer or sensor_mag; ROS: sensor_msgs/MagneticField)")
        m = rec.mag[np.isfinite(rec.mag).all(axis=1)]
        parts.append(m)
    samples = np.concatenate(parts) if parts else np.empty((0, 3))
    fit = ellipsoid_fit(samples)
    fitted = dict(base.fitted_from, mag=dict(
        method="ellipsoid fit" if not fit.hard_iron_only else "sphere fit (hard iron only: too little coverage)",
        files=[str(n) for n, _ in recordings], samples=fit.samples, coverage=fit.coverage,
        spread_before=fit.spread_before, spread_after=fit.spread_after))
    cal = Calibration(base.gyr, base.acc, fitted, fit.calibration)
    return MagReport(cal, fit, samples)
