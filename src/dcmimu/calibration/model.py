"""The 24-parameter temperature model (docs/equations.md §7) and the fits that estimate it.

Per axis i of each sensor, with the smoothed temperature T (°C)::

    calibrated_i = (measured_i − bias_i(T)) / gain_i(T)
    bias_i(T) = bias_slope_i·T + bias_offset_i,   gain_i(T) = gain_slope_i·T + gain_offset_i

Numbers in, numbers out: nothing here reads files (see :mod:`dcmimu.calibration.files`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from dcmimu.errors import InputError

#: Leave out reference rates below this (rad/s) in the gyroscope fit (docs/equations.md §7).
MIN_REFERENCE_RATE = 0.0055


@dataclass(frozen=True)
class SensorCalibration:
    """Linear-in-temperature bias and gain of one 3-axis sensor (SI units, °C)."""

    bias_slope: tuple = (0.0, 0.0, 0.0)
    bias_offset: tuple = (0.0, 0.0, 0.0)
    gain_slope: tuple = (0.0, 0.0, 0.0)
    gain_offset: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("bias_slope", "bias_offset", "gain_slope", "gain_offset"):
            v = tuple(float(x) for x in np.asarray(getattr(self, name), dtype=float).ravel())
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise InputError(f"{name} must be 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def at(cls, bias, gain) -> "SensorCalibration":
        """Constant (temperature-independent) bias and gain."""
        return cls(bias_offset=tuple(bias), gain_offset=tuple(gain))

    def bias(self, temperature) -> np.ndarray:
        T = np.asarray(temperature, dtype=float)[..., None]
        return np.asarray(self.bias_slope) * T + np.asarray(self.bias_offset)

    def gain(self, temperature) -> np.ndarray:
        T = np.asarray(temperature, dtype=float)[..., None]
        return np.asarray(self.gain_slope) * T + np.asarray(self.gain_offset)

    @property
    def temperature_dependent(self) -> bool:
        return any(self.bias_slope) or any(self.gain_slope)

    def apply(self, measured: np.ndarray, temperature=25.0) -> np.ndarray:
        """(measured − bias(T)) / gain(T); ``temperature`` a scalar or one value per sample."""
        g = self.gain(temperature)
        if np.any(g <= 0):
            raise InputError("the calibration gives a gain <= 0 at these temperatures; is it for this device?")
        return (np.asarray(measured, dtype=float) - self.bias(temperature)) / g


@dataclass(frozen=True)
class Calibration:
    """Both sensors, and what the fits were made from (free-form, kept in the file)."""

    gyr: SensorCalibration = field(default_factory=SensorCalibration)
    acc: SensorCalibration = field(default_factory=SensorCalibration)
    fitted_from: dict = field(default_factory=dict)
    mag: Optional["MagCalibration"] = None

    def apply_mag(self, mag: np.ndarray) -> np.ndarray:
        """Calibrated magnetometer samples (µT), or the samples unchanged without a magnetometer part."""
        return np.asarray(mag, dtype=float) if self.mag is None else self.mag.apply(mag)

    @property
    def temperature_dependent(self) -> bool:
        return self.gyr.temperature_dependent or self.acc.temperature_dependent

    def apply(self, gyr: np.ndarray, acc: np.ndarray, temperature=None) -> tuple[np.ndarray, np.ndarray]:
        """Calibrated gyroscope (rad/s) and accelerometer (m/s²) samples.

        ``temperature`` (°C; scalar or per sample, smooth it first with
        :func:`smooth_temperature`) is required when the model depends on temperature.
        """
        self.check_units(gyr, acc)
        if temperature is None:
            if self.temperature_dependent:
                raise InputError("this calibration depends on temperature, but the data has no temperature; "
                                 "record the IMU's temperature with the data (a temp column), or give one")
            temperature = 25.0
        return self.gyr.apply(gyr, temperature), self.acc.apply(acc, temperature)


def _median_norm(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise InputError(f"samples must have shape (N, 3), got {x.shape}")
    n = np.linalg.norm(x[:: max(1, x.shape[0] // 2048)], axis=1)
    n = n[np.isfinite(n)]
    return float(np.median(n)) if n.size else float("nan")


def _check_units(cal: "Calibration", gyr, acc) -> None:
    g0 = float((cal.fitted_from.get("accel") or {}).get("g0") or 9.81)
    med = _median_norm(acc)
    if not (0.5 * g0 < med < 1.5 * g0):
        raise InputError(f"the accelerometer reads {med:.3g} (median norm), but this calibration was made for "
                         f"m/s² (about {g0:.2f} at rest); convert the data to m/s² first (CLI: --acc-unit g)")
    g = np.asarray(gyr, dtype=float)
    gn = np.linalg.norm(g[:: max(1, g.shape[0] // 2048)], axis=1)
    gn = gn[np.isfinite(gn)]
    if gn.size and np.percentile(gn, 99) > 35.0:
        raise InputError("the gyroscope reads up to "
                         f"{np.percentile(gn, 99):.0f} (99th percentile), which only makes sense in deg/s, but this "
                         "calibration was made for rad/s; convert first (CLI: --gyr-unit deg/s)")


Calibration.check_units = _check_units  # (defined after the class for readability)


def smooth_temperature(temperature: np.ndarray, window: int = 501) -> np.ndarray:
    """Centred moving average (``window`` samples, 501 as the published scripts), shrinking at the ends."""
    T = np.asarray(temperature, dtype=float)
    if window < 1:
        raise InputError("the temperature window must be at least 1 sample")
    if not np.isfinite(T).all():
        raise InputError("the temperature has missing (non-finite) values")
    w = min(int(window), T.size)
    c = np.concatenate(([0.0], np.cumsum(T)))
    half = w // 2
    lo = np.clip(np.arange(T.size) - half, 0, T.size)
    hi = np.clip(np.arange(T.size) + (w - half), 0, T.size)
    return (c[hi] - c[lo]) / (hi - lo)


def static_segments(gyr: np.ndarray, acc: np.ndarray, rate: float, *, min_s: float = 2.0,
                    gyr_thresh: float = math.radians(1.0), acc_thresh: float = 0.1,
                    window_s: float = 0.5) -> list[tuple[int, int]]:
    """Index ranges [start, stop) where the sensor is static for at least ``min_s`` seconds.

    Static: over a sliding ``window_s`` window the standard deviation of every gyroscope
    axis stays below ``gyr_thresh`` (rad/s) and of every accelerometer axis below
    ``acc_thresh`` (m/s²); deviations, not magnitudes, so a constant gyro bias does not
    hide rest. Static stretches split by a short blip (under one window) with the same
    accelerometer mean (within 5·``acc_thresh``) are one pose.
    """
    g = np.asarray(gyr, dtype=float)
    a = np.asarray(acc, dtype=float)
    n = g.shape[0]
    w = max(3, int(round(window_s * rate)))
    if n < w:
        return []

    def spread(x):
        v = np.lib.stride_tricks.sliding_window_view(x, w, axis=0)  # windows of samples k .. k+w-1
        return v.std(-1).max(-1)

    finite = np.isfinite(g).all(1) & np.isfinite(a).all(1)
    g = np.where(finite[:, None], g, 0.0)
    a = np.where(finite[:, None], a, 0.0)
    quiet = (spread(g) < gyr_thresh) & (spread(a) < acc_thresh)
    ok = np.zeros(n + 1, dtype=np.int64)
    idx = np.flatnonzero(quiet)
    np.add.at(ok, idx, 1)
    np.add.at(ok, idx + w, -1)
    ok = (np.cumsum(ok)[:n] > 0) & finite
    d = np.diff(np.concatenate(([0], ok.astype(np.int8), [0])))
    runs = list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))
    merged: list[list[int]] = []
    for i, j in runs:
        if (merged and i - merged[-1][1] <= w
                and np.linalg.norm(a[i:j].mean(0) - a[merged[-1][0]:merged[-1][1]].mean(0)) < 5 * acc_thresh):
            merged[-1][1] = j
        else:
            merged.append([i, j])
    out = []
    for i, j in merged:
        if (j - i) / rate >= min_s:
            m = min(w, (j - i) // 4)  # a margin where the motion may be starting or ending
            out.append((int(i + m), int(j - m)))
    return out


@dataclass(frozen=True)
class AccelFit:
    """Six-position result: bias and gain, residuals |A| − g0 per pose (m/s²), iterations."""

    bias: np.ndarray
    gain: np.ndarray
    residuals: np.ndarray
    iterations: int


def check_poses(means: np.ndarray, g0: float) -> None:
    """Raise a clear error unless the poses are enough and cover both directions of each axis."""
    m = np.asarray(means, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise InputError("static pose means must be an (N, 3) array")
    if m.shape[0] < 6:
        raise InputError(f"six-position calibration needs at least 6 static poses, found {m.shape[0]}; "
                         "record each axis pointing up and down for ~10 s, keeping still")
    missing = []
    for i, ax in enumerate("xyz"):
        if not (m[:, i] > 0.5 * g0).any():
            missing.append(f"+{ax} up")
        if not (m[:, i] < -0.5 * g0).any():
            missing.append(f"-{ax} up")
    if missing:
        raise InputError("the static poses do not cover both directions of each axis: no pose with "
                         + ", ".join(missing) + "; add those poses (each about 10 s, still)")


def six_position(means: np.ndarray, g0: float, tol: float = 1e-6, max_iter: int = 200) -> AccelFit:
    """Accelerometer bias and gain from static pose means (Won & Golnaraghi 2010, docs/equations.md §7).

    With the current B, G: A = (S − B)/G per pose, E = |A|² − g0²; least squares
    [A_x² A_y² A_z² A_x A_y A_z]·k = E; G ← G·√|1/(1 − k₁…₃)|,
    B ← B + k₄…₆·G·(1/(1 − k₁…₃))/2; until the change is below ``tol``.
    """
    S = np.asarray(means, dtype=float)
    check_poses(S, g0)
    B = np.zeros(3)
    G = np.ones(3)
    for it in range(1, max_iter + 1):
        A = (S - B) / G
        E = (A * A).sum(1) - g0 * g0
        M = np.column_stack((A * A, A))
        k, *_ = np.linalg.lstsq(M, E, rcond=None)
        inv = 1.0 / (1.0 - k[:3])
        dG = G * (np.sqrt(np.abs(inv)) - 1.0)
        dB = k[3:] * G * inv / 2.0
        G = G + dG
        B = B + dB
        if max(np.abs(dG).max(), np.abs(dB).max()) < tol:
            break
    A = (S - B) / G
    return AccelFit(B, G, np.linalg.norm(A, axis=1) - g0, it)


@dataclass(frozen=True)
class GyroFit:
    """Gyroscope bias (rad/s) and gain per axis, RMS residual (rad/s), samples used per axis."""

    bias: np.ndarray
    gain: np.ndarray
    rms: np.ndarray
    used: np.ndarray


def gyro_fit(measured: np.ndarray, reference: np.ndarray, min_rate: float = MIN_REFERENCE_RATE) -> GyroFit:
    """measured = gain·reference + bias per axis, leaving out |reference| < ``min_rate``;
    refitted once without residuals beyond five robust standard deviations."""
    m = np.asarray(measured, dtype=float)
    r = np.asarray(reference, dtype=float)
    bias, gain, rms, used = np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3, dtype=int)
    for i, ax in enumerate("xyz"):
        sel = (np.abs(r[:, i]) >= min_rate) & np.isfinite(m[:, i]) & np.isfinite(r[:, i])
        if sel.sum() < 10 or np.ptp(r[sel, i]) < 10 * min_rate:
            raise InputError(f"gyroscope {ax}: too few samples with a reference rate above {min_rate} rad/s "
                             "(turn the sensor about each axis, both ways, on a rate table or a robot)")
        gain[i], bias[i] = np.polyfit(r[sel, i], m[sel, i], 1)
        # once more without gross outliers (reference glitches, lost samples): 5 robust sigmas
        res = m[sel, i] - gain[i] * r[sel, i] - bias[i]
        mad = 1.4826 * np.median(np.abs(res - np.median(res)))
        if mad > 0:
            keep = np.abs(res) < 5 * mad + 1e-12
            sel[np.flatnonzero(sel)[~keep]] = False
            gain[i], bias[i] = np.polyfit(r[sel, i], m[sel, i], 1)
        rms[i] = np.sqrt(np.mean((m[sel, i] - gain[i] * r[sel, i] - bias[i]) ** 2))
        used[i] = int(sel.sum())
    return GyroFit(bias, gain, rms, used)


def gyro_bias_static(measured: np.ndarray) -> np.ndarray:
    """Gyroscope bias (rad/s) from static samples: their mean (gain 1)."""
    m = np.asarray(measured, dtype=float)
    m = m[np.isfinite(m).all(1)]
    if m.shape[0] < 10:
        raise InputError("static gyroscope bias needs at least 10 static samples")
    return m.mean(0)


def two_temperatures(lo: SensorCalibration, t_lo: float, hi: SensorCalibration, t_hi: float,
                     min_span: float = 2.0) -> SensorCalibration:
    """The line through two constant calibrations made at ``t_lo`` and ``t_hi`` °C."""
    if not abs(t_hi - t_lo) >= min_span:
        raise InputError(f"the two temperatures ({t_lo:.1f} and {t_hi:.1f} °C) differ by less than {min_span} °C: "
                         "too small a span for a slope; calibrate cold and warm (e.g. 15 and 35 °C)")
    d = t_hi - t_lo
    b0, b1 = np.asarray(lo.bias_offset), np.asarray(hi.bias_offset)
    g0_, g1 = np.asarray(lo.gain_offset), np.asarray(hi.gain_offset)
    bs = (b1 - b0) / d
    gs = (g1 - g0_) / d
    return SensorCalibration(bias_slope=bs, bias_offset=b0 - bs * t_lo, gain_slope=gs, gain_offset=g0_ - gs * t_lo)


def warmup_lines(temperature: np.ndarray, readings: np.ndarray, min_span: float = 2.0) -> np.ndarray:
    """(3, 2) slope and intercept of each reading against the (smoothed) temperature."""
    T = np.asarray(temperature, dtype=float)
    R = np.asarray(readings, dtype=float)
    span = float(np.ptp(T)) if T.size else 0.0
    if span < min_span:
        raise InputError(f"the temperature spans only {span:.2f} °C (< {min_span} °C): too small for a slope; "
                         "cool the device first and record while it warms up (paper: 15 -> 35 °C)")
    return np.array([np.polyfit(T, R[:, i], 1) for i in range(3)])


def accel_from_warmups(poses: Sequence[tuple[np.ndarray, np.ndarray]], g0: float, t_lo: Optional[float] = None,
                       t_hi: Optional[float] = None) -> tuple[SensorCalibration, dict]:
    """Strategy (b) for the accelerometer: a warm-up per static pose (temperature, readings);
    each reading's line evaluated at two temperatures gives six-position data at both, and
    the two calibrations give the temperature line."""
    lines = [warmup_lines(T, R) for T, R in poses]
    lo = t_lo if t_lo is not None else max(float(np.min(T)) for T, _ in poses)
    hi = t_hi if t_hi is not None else min(float(np.max(T)) for T, _ in poses)
    fits = {}
    for name, tt in (("lo", lo), ("hi", hi)):
        means = np.array([L[:, 0] * tt + L[:, 1] for L in lines])
        fits[name] = six_position(means, g0)
    cal = two_temperatures(SensorCalibration.at(fits["lo"].bias, fits["lo"].gain), lo,
                           SensorCalibration.at(fits["hi"].bias, fits["hi"].gain), hi)
    return cal, dict(t_lo=lo, t_hi=hi, residuals_lo=fits["lo"].residuals, residuals_hi=fits["hi"].residuals)


def gyro_from_warmup(temperature: np.ndarray, readings: np.ndarray,
                     gain: Optional[SensorCalibration] = None) -> SensorCalibration:
    """Strategy (b) for the gyroscope: a static warm-up gives the bias line directly (the
    true rate is zero); gains are taken from ``gain`` (a reference calibration) or 1."""
    L = warmup_lines(temperature, readings)
    g = gain if gain is not None else SensorCalibration()
    return SensorCalibration(bias_slope=L[:, 0], bias_offset=L[:, 1], gain_slope=g.gain_slope,
                             gain_offset=g.gain_offset)


# ---------------------------------------------------------------------------- magnetometer

@dataclass(frozen=True)
class MagCalibration:
    """Hard and soft iron of a magnetometer: calibrated = soft_iron · (measured − hard_iron), µT.

    ``soft_iron`` is symmetric and keeps the field's size: the calibrated samples of a
    rotation lie on a sphere of radius ``field_uT`` (the local field as the fit saw it)."""

    hard_iron: tuple = (0.0, 0.0, 0.0)
    soft_iron: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    field_uT: float = 50.0

    def __post_init__(self) -> None:
        h = np.asarray(self.hard_iron, dtype=float)
        W = np.asarray(self.soft_iron, dtype=float)
        if h.shape != (3,) or W.shape != (3, 3) or not (np.isfinite(h).all() and np.isfinite(W).all()):
            raise InputError("magnetometer calibration: hard_iron must be 3 numbers and soft_iron 3×3, all finite")
        if np.linalg.det(W) <= 0:
            raise InputError("magnetometer calibration: soft_iron must have a positive determinant")
        object.__setattr__(self, "hard_iron", tuple(float(v) for v in h))
        object.__setattr__(self, "soft_iron", tuple(tuple(float(v) for v in row) for row in W))
        object.__setattr__(self, "field_uT", float(self.field_uT))

    def apply(self, mag: np.ndarray) -> np.ndarray:
        m = np.asarray(mag, dtype=float)
        return (m - np.asarray(self.hard_iron)) @ np.asarray(self.soft_iron).T


@dataclass(frozen=True)
class MagFit:
    """An ellipsoid fit: the calibration, the relative spread of |calibrated| about its
    radius (std) before and after, how well the rotation covered the directions (the
    smallest eigenvalue of the directions' second moment: 1/3 for all directions alike,
    0 for turns in one plane only), and whether only the hard iron could be fitted."""

    calibration: MagCalibration
    spread_before: float
    spread_after: float
    coverage: float
    hard_iron_only: bool
    samples: int


def _directions_coverage(v: np.ndarray) -> float:
    n = np.linalg.norm(v, axis=1)
    keep = n > 1e-9 * max(float(n.max(initial=0.0)), 1e-300)
    if keep.sum() < 3:
        return 0.0  # (all samples alike: no direction at all)
    u = v[keep] / n[keep, None]
    return float(np.linalg.eigvalsh(u.T @ u / len(u))[0])


def ellipsoid_fit(mag: np.ndarray, *, min_coverage: float = 0.02, full_coverage: float = 0.08) -> MagFit:
    """Hard and soft iron from a recording turned through many orientations (µT, N×3).

    Least squares on the quadric m^T M m + 2 g^T m = 1 (nine parameters): its centre is the
    hard iron; the soft iron is the symmetric square root of M scaled so that the sphere's
    radius is the geometric mean of the ellipsoid's axes. With too little coverage
    (``full_coverage``) only the hard iron is fitted (a sphere); with less than
    ``min_coverage`` (turned in one plane only) nothing can be, and the fit refuses.
    """
    m = np.asarray(mag, dtype=float)
    m = m[np.isfinite(m).all(axis=1)] if m.ndim == 2 and m.shape[1] == 3 else m
    if m.ndim != 2 or m.shape[1] != 3 or len(m) < 50:
        raise InputError(f"magnetometer calibration needs at least 50 finite samples (N×3), got {np.shape(mag)}")
    # sphere fit first: |m|^2 = 2 m·c + (R^2 - |c|^2), linear in c and k
    A = np.column_stack([2 * m, np.ones(len(m))])
    sol, *_ = np.linalg.lstsq(A, (m * m).sum(axis=1), rcond=None)
    c = sol[:3]
    R = math.sqrt(max(sol[3] + c @ c, 0.0))
    cov = _directions_coverage(m - m.mean(axis=0))  # (about the mean: a flat circle gives 0)
    if cov < min_coverage:
        raise InputError(f"the recording turns the magnetometer through too few directions (coverage {cov:.3f}, "
                         f"needs {min_coverage}): turn it slowly about every axis, all the way round")
    raw = np.linalg.norm(m, axis=1)
    before = float(np.std(raw) / np.mean(raw))
    W = np.eye(3)
    hard_only = cov < full_coverage
    if not hard_only:
        x, y, z = m.T
        D = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z])
        p, *_ = np.linalg.lstsq(D, np.ones(len(m)), rcond=None)
        M = np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])
        g = p[6:9]
        ev = np.linalg.eigvalsh(M)
        if ev[0] > 0:
            c = -np.linalg.solve(M, g)
            k = 1.0 + c @ M @ c
            Mn = M / k
            w, V = np.linalg.eigh(Mn)
            R = float(np.prod(w) ** (-1.0 / 6.0))
            W = R * (V * np.sqrt(w)) @ V.T
        else:
            hard_only = True
    cal = MagCalibration(tuple(c), tuple(map(tuple, W)), R)
    r = np.linalg.norm(cal.apply(m), axis=1)
    return MagFit(cal, before, float(np.std(r) / np.mean(r)), cov, hard_only, len(m))
