"""Sensor calibration (docs/equations.md §7): the 24-parameter temperature model, the six-position
accelerometer fit (Won & Golnaraghi), the magnetometer's hard and soft iron (ellipsoid fit), gyroscope fits against a reference rate or from
static data, both temperature strategies, static-segment detection, and calibration files.

>>> from dcmimu import calibration
>>> cal = calibration.load("cal.json")                                 # doctest: +SKIP
>>> gyr_c, acc_c = cal.apply(gyr, acc, calibration.smooth_temperature(temp))  # doctest: +SKIP
"""

from dcmimu.calibration.files import load, save
from dcmimu.calibration.model import (MIN_REFERENCE_RATE, AccelFit, Calibration, GyroFit, MagCalibration, MagFit,
                                      SensorCalibration, accel_from_warmups, ellipsoid_fit, check_poses, gyro_bias_static, gyro_fit, gyro_from_warmup,
                                      six_position, smooth_temperature, static_segments, two_temperatures,
                                      warmup_lines)

__all__ = ["MIN_REFERENCE_RATE", "AccelFit", "Calibration", "GyroFit", "MagCalibration", "MagFit", "SensorCalibration",
           "accel_from_warmups", "ellipsoid_fit",
           "check_poses", "gyro_bias_static", "gyro_fit", "gyro_from_warmup", "load", "save", "six_position",
           "smooth_temperature", "static_segments", "two_temperatures", "warmup_lines"]
