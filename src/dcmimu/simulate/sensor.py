"""Sensor error model and the two device presets of the paper's experiments.

Per axis i of each sensor, with the (smoothed) temperature T in °C (docs/equations.md §7):

    measured_i = gain_i(T) · (M · true)_i + bias_i(T) + random walk + white noise,
    bias_i(T) = bias_slope_i · T + bias_offset_i,   gain_i(T) = gain_slope_i · T + gain_offset_i

so that ``(measured − bias(T)) / gain(T)`` is the calibration of docs/equations.md §7 (24 parameters for
the two sensors). M is an optional small misalignment rotation; the result is optionally
quantised to the sensor's LSB. White noise is given as a density (per √Hz), so its
per-sample standard deviation is density/√h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Optional

import numpy as np

from dcmimu.errors import InputError
from dcmimu.simulate.trajectories import Truth

_D = math.pi / 180.0
Vec3 = tuple[float, float, float]


def _v(x) -> Vec3:
    return tuple(float(v) for v in x)


@dataclass(frozen=True)
class Device:
    """An IMU's error model (SI units; temperatures in °C).

    Attributes
    ----------
    name : str
    gyr_noise, acc_noise : float
        White-noise densities, rad/s/√Hz and m/s²/√Hz.
    gyr_bias_rw : float
        Gyroscope bias random walk, rad/s/√s.
    gyr_bias_slope, gyr_bias_offset, gyr_gain_slope, gyr_gain_offset : 3 floats
        Gyroscope bias(T) = slope·T + offset (rad/s/°C, rad/s) and gain(T) (1/°C, 1).
    acc_bias_slope, acc_bias_offset, acc_gain_slope, acc_gain_offset : 3 floats
        The same for the accelerometer (m/s²/°C, m/s²; 1/°C, 1).
    gyr_misalignment, acc_misalignment : 3 floats
        Small rotation (rad, about x, y, z) between the sensor axes and the body frame.
    gyr_lsb, acc_lsb : float
        Quantisation steps, rad/s and m/s² (0 = none).
    """

    name: str = "ideal"
    gyr_noise: float = 0.0
    acc_noise: float = 0.0
    gyr_bias_rw: float = 0.0
    gyr_bias_slope: Vec3 = (0.0, 0.0, 0.0)
    gyr_bias_offset: Vec3 = (0.0, 0.0, 0.0)
    gyr_gain_slope: Vec3 = (0.0, 0.0, 0.0)
    gyr_gain_offset: Vec3 = (1.0, 1.0, 1.0)
    acc_bias_slope: Vec3 = (0.0, 0.0, 0.0)
    acc_bias_offset: Vec3 = (0.0, 0.0, 0.0)
    acc_gain_slope: Vec3 = (0.0, 0.0, 0.0)
    acc_gain_offset: Vec3 = (1.0, 1.0, 1.0)
    gyr_misalignment: Vec3 = (0.0, 0.0, 0.0)
    acc_misalignment: Vec3 = (0.0, 0.0, 0.0)
    gyr_lsb: float = 0.0
    acc_lsb: float = 0.0

    def replace(self, **changes) -> "Device":
        return replace(self, **changes)

    def calibrated(self, at_c: float = 25.0, gyr_bias_residual: float = 0.0, gain_residual: float = 0.0,
                   acc_bias_residual: float = 0.0) -> "Device":
        """The device as seen through a calibration made at ``at_c`` °C that left the given
        residual errors (rad/s, relative gain, m/s²; applied with signs +, −, +½ on x, y, z).
        The temperature slopes, noise, random walk and quantisation stay."""
        pat = np.array([1.0, -1.0, 0.5])

        def offsets(slope, residual, base):
            # value at at_c becomes base + residual·pattern, with the same slope
            return _v(base + residual * pat - np.asarray(slope) * at_c)

        return replace(
            self, name=f"{self.name} (calibrated)",
            gyr_bias_offset=offsets(self.gyr_bias_slope, gyr_bias_residual, 0.0),
            acc_bias_offset=offsets(self.acc_bias_slope, acc_bias_residual, 0.0),
            gyr_gain_offset=offsets(self.gyr_gain_slope, gain_residual, 1.0),
            acc_gain_offset=offsets(self.acc_gain_slope, gain_residual, 1.0),
            gyr_misalignment=(0.0, 0.0, 0.0), acc_misalignment=(0.0, 0.0, 0.0))

    def gyr_bias(self, temperature: float = 25.0) -> np.ndarray:
        """Gyroscope bias at a temperature, rad/s."""
        return np.asarray(self.gyr_bias_slope) * temperature + np.asarray(self.gyr_bias_offset)

    def calibration_parameters(self) -> dict:
        """The 24 parameters, in the layout of a calibration file (docs/equations.md §7)."""
        return {s: {k: list(getattr(self, f"{s}_{k}")) for k in ("bias_slope", "bias_offset", "gain_slope",
                                                                  "gain_offset")} for s in ("gyr", "acc")}


def _at25(bias25, slope, gain25, gslope) -> dict:
    """Offsets for values given at 25 °C."""
    return dict(bias_slope=_v(slope), bias_offset=_v(np.asarray(bias25) - 25.0 * np.asarray(slope)),
                gain_slope=_v(gslope), gain_offset=_v(np.asarray(gain25) - 25.0 * np.asarray(gslope)))


def _device(name, gyr, acc, **kw) -> Device:
    return Device(name=name, **{f"gyr_{k}": v for k, v in gyr.items()}, **{f"acc_{k}": v for k, v in acc.items()},
                  **kw)


#: Device A, industrial grade, in the spirit of the paper's MicroStrain Inertia-Link
#: (3DM-GX2 family). Figures of the class from the manufacturer's specification: gyroscope
#: in-run bias stability ±0.2 °/s and accelerometer bias stability ±0.005 g, factory
#: calibrated over temperature (so the residual slopes are small). The white-noise
#: densities (0.05 °/s/√Hz, 80 µg/√Hz) are those of its class of MEMS parts. The
#: individual biases and gains below are one draw within these figures.
DEVICE_A = _device(
    "A",
    _at25(np.array([0.10, -0.15, 0.05]) * _D, np.array([0.002, -0.001, 0.002]) * _D,
          [1.001, 0.999, 1.0005], [1e-5, -1e-5, 1e-5]),
    _at25([0.02, -0.03, 0.04], [2e-4, -1e-4, 2e-4], [1.0005, 0.9995, 1.001], [5e-6, 5e-6, -5e-6]),
    gyr_noise=0.05 * _D, acc_noise=80e-6 * 9.80665, gyr_bias_rw=0.0005 * _D,
)

#: Device B, a hobby board in the spirit of the paper's SparkFun 6DOF combo (InvenSense
#: ITG-3200 gyroscope + Analog Devices ADXL345 accelerometer), uncalibrated. ITG-3200
#: product specification: 14.375 LSB per °/s, rate noise density 0.03 °/s/√Hz (total RMS
#: noise 0.38 °/s at 100 Hz), zero-rate output tolerance ±40 °/s. ADXL345 data sheet:
#: 3.9 mg/LSB at full resolution, about 1 LSB rms noise at 100 Hz output rate (≈0.4
#: mg/√Hz), 0 g offset up to ±40 mg (x, y) and ±80 mg (z). The temperature slope of the gyro
#: bias is set so that it moves by ≈0.5 °/s over 15 → 35 °C, as the paper measured.
DEVICE_B = _device(
    "B",
    _at25(np.array([1.2, -2.0, 0.8]) * _D, np.array([0.025, -0.02, 0.03]) * _D,
          [1.02, 0.985, 1.01], [2e-4, -1e-4, 2e-4]),
    _at25([0.25, -0.2, 0.4], [0.005, -0.004, 0.008], [1.01, 0.98, 1.015], [1e-4, -1e-4, 1e-4]),
    gyr_noise=0.03 * _D, acc_noise=0.4e-3 * 9.80665, gyr_bias_rw=0.002 * _D,
    gyr_lsb=_D / 14.375, acc_lsb=3.9e-3 * 9.80665,
)

DEVICES = {"A": DEVICE_A, "B": DEVICE_B}

#: The two devices after the paper's calibration at 25 °C (the state its Tables 2 and 3 were
#: measured in), with plausible residuals: A 0.01 °/s, 0.05 % gain, 0.005 m/s²;
#: B 0.05 °/s, 0.2 % gain, 0.02 m/s².
CALIBRATED = {"A": DEVICE_A.calibrated(gyr_bias_residual=0.01 * _D, gain_residual=5e-4, acc_bias_residual=0.005),
              "B": DEVICE_B.calibrated(gyr_bias_residual=0.05 * _D, gain_residual=2e-3, acc_bias_residual=0.02)}


@dataclass(frozen=True)
class Simulation:
    """A simulated recording (SI units) and the truth it was made from."""

    t: np.ndarray              #: (N,) timestamps, s
    gyr: np.ndarray            #: (N, 3) measured rate, rad/s
    acc: np.ndarray            #: (N, 3) measured specific force, m/s²
    temperature: np.ndarray    #: (N,) °C
    truth: Truth
    device: Device
    rate: float                #: nominal sampling rate, Hz
    gyr_bias_true: np.ndarray = field(repr=False, default=None)  #: (N, 3) bias actually added, rad/s

    # truth shortcuts
    @property
    def quat(self) -> np.ndarray:
        return self.truth.quat

    @property
    def movement(self) -> np.ndarray:
        return self.truth.movement

    @property
    def rate_true(self) -> np.ndarray:
        return self.truth.rate

    @property
    def acc_nav(self) -> np.ndarray:
        return self.truth.acc_nav

    @property
    def g0(self) -> float:
        return self.truth.g0

    @property
    def dt(self) -> np.ndarray:
        """Per-sample periods (first sample: nominal)."""
        return np.concatenate(([1.0 / self.rate], np.diff(self.t)))

    def write_hdf5(self, path) -> None:
        """Write in BROAD's layout (with the true orientation as the reference)."""
        from dcmimu.io.writers import write_hdf5

        write_hdf5(path, self.gyr, self.acc, self.rate, self.quat, self.movement, self.temperature,
                   source=f"dcmimu.simulate, device {self.device.name}")

    def after(self, start_s: float) -> "Simulation":
        """The recording from ``start_s`` seconds on, as if logging had begun there (a sensor
        already moving when the log starts): every array cut at the first sample at or after
        ``start_s``, times counted from it."""
        if not (math.isfinite(start_s) and 0.0 <= start_s):
            raise InputError(f"the start must be a non-negative number of seconds, got {start_s!r}")
        k = int(np.searchsorted(self.t, self.t[0] + start_s - 1e-9))
        if k >= len(self.t) - 1:
            raise InputError(f"a start {start_s:g} s in leaves no recording (it lasts "
                             f"{self.t[-1] - self.t[0]:.3g} s)")
        truth = _tail(self.truth, k)
        return replace(_tail(self, k), truth=replace(truth, t=truth.t - truth.t[0]), t=self.t[k:] - self.t[k])

    def with_gyr_bias(self, bias) -> "Simulation":
        """The same recording with a constant bias (rad/s, 3 values or a scalar) added to the gyroscope."""
        b = np.broadcast_to(np.asarray(bias, dtype=float), (3,))
        return replace(self, gyr=self.gyr + b, gyr_bias_true=self.gyr_bias_true + b)


def _tail(obj, k: int):
    """The dataclass ``obj`` with every per-sample array field cut to rows k and after."""
    n = len(obj.t)
    return replace(obj, **{f.name: getattr(obj, f.name)[k:] for f in fields(obj)
                           if isinstance(getattr(obj, f.name), np.ndarray) and getattr(obj, f.name).shape[:1] == (n,)})


def _rotation(angles) -> np.ndarray:
    ax, ay, az = angles
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def measure(truth: Truth, device: Device = Device(), *, seed: int = 0, rate: Optional[float] = None) -> Simulation:
    """What ``device`` reads along ``truth`` (seeded, deterministic)."""
    rng = np.random.default_rng(seed)
    n = truth.t.size
    h = np.concatenate(([truth.t[1] - truth.t[0] if n > 1 else 1.0], np.diff(truth.t)))
    rate = float(rate) if rate is not None else float(1.0 / np.median(h))
    T = truth.temperature[:, None]

    def sensor(true, kind):
        d = device
        m = true @ _rotation(getattr(d, f"{kind}_misalignment")).T
        gain = np.asarray(getattr(d, f"{kind}_gain_slope")) * T + np.asarray(getattr(d, f"{kind}_gain_offset"))
        bias = np.asarray(getattr(d, f"{kind}_bias_slope")) * T + np.asarray(getattr(d, f"{kind}_bias_offset"))
        return gain * m, bias

    g, gb = sensor(truth.rate, "gyr")
    a, ab = sensor(truth.f_body, "acc")
    if device.gyr_bias_rw:
        gb = gb + np.cumsum(device.gyr_bias_rw * np.sqrt(h)[:, None] * rng.standard_normal((n, 3)), axis=0)
    sg = device.gyr_noise / np.sqrt(h)[:, None]
    sa = device.acc_noise / np.sqrt(h)[:, None]
    gyr = g + gb + sg * rng.standard_normal((n, 3))
    acc = a + ab + sa * rng.standard_normal((n, 3))
    if device.gyr_lsb:
        gyr = np.round(gyr / device.gyr_lsb) * device.gyr_lsb
    if device.acc_lsb:
        acc = np.round(acc / device.acc_lsb) * device.acc_lsb
    return Simulation(t=truth.t, gyr=gyr, acc=acc, temperature=truth.temperature.copy(), truth=truth, device=device,
                      rate=rate, gyr_bias_true=gb)
