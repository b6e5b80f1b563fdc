"""Simulated IMU recordings with exact truth.

Trajectories (:mod:`.trajectories`): the paper's rotation test and acceleration test, a
static warm-up, and smooth random motion. Platforms (:mod:`.platforms`): a ground vehicle,
a multirotor and a handheld sensor with their vibration and two sensor grades, at any rate. Sensors (:mod:`.sensor`): white noise, constant
and random-walk bias, bias and gain linear in temperature (the 24-parameter model of
docs/equations.md §7), misalignment, quantisation; device presets ``DEVICE_A`` (industrial) and
``DEVICE_B`` (hobby board). Timing: sample-time jitter and dropped samples. Everything
is seeded and deterministic.

>>> from dcmimu.simulate import rotation_test, measure, DEVICE_B
>>> sim = measure(rotation_test(rate=150.0), DEVICE_B, seed=1)     # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np

from dcmimu.errors import InputError
from dcmimu.simulate.sensor import CALIBRATED, DEVICE_A, DEVICE_B, DEVICES, Device, Simulation, measure
from dcmimu.simulate.trajectories import (SIX_POSES, Truth, acceleration_test, random_motion, rotation_test, shorten,
                                          static_poses, turntable, warmup)
from dcmimu.simulate import platforms  # noqa: E402  (vehicle, multirotor, handheld; sensor grades)
from dcmimu.simulate.platforms import GRADES, PLATFORMS, platform_recording  # noqa: E402

__all__ = ["GRADES", "PLATFORMS", "platform_recording", "platforms", "CALIBRATED", "DEVICES", "DEVICE_A", "DEVICE_B", "Device", "Simulation", "Truth", "acceleration_test", "drop_samples",
           "measure", "random_motion", "rotation_test", "simulate", "static_poses", "turntable", "warmup", "SIX_POSES"]


def drop_samples(truth: Truth, fraction: float, seed: int = 0) -> Truth:
    """The truth with a random ``fraction`` of the samples (never the first two) missing,
    as a logger that loses samples would record it: timestamps jump over the gaps."""
    if not 0 <= fraction < 1:
        raise InputError("the fraction of dropped samples must be in [0, 1)")
    if fraction == 0:
        return truth
    keep = np.random.default_rng(seed).random(truth.t.size) >= fraction
    keep[:2] = True
    return shorten(truth, keep)


def simulate(duration_s: float = 60.0, rate: float = 200.0, *, motion: str = "mixed", seed: int = 0,
             rest_s: float = 5.0, max_rate_deg_s: float = 90.0, max_acc: float = 2.0,
             gyr_noise: float = 0.002, acc_noise: float = 0.03, gyr_bias=(0.0, 0.0, 0.0),
             jitter: float = 0.0, g0: float = 9.8189, initial_tilt_deg: float = 0.0) -> Simulation:
    """Random smooth motion measured by a simple sensor: white noise (per-sample standard
    deviations ``gyr_noise`` rad/s and ``acc_noise`` m/s² at the nominal rate) and a constant
    gyroscope bias (rad/s). See :func:`random_motion` for the motion parameters."""
    truth = random_motion(duration_s, rate, motion=motion, seed=seed, rest_s=rest_s, max_rate_deg_s=max_rate_deg_s,
                          max_acc=max_acc, jitter=jitter, g0=g0, initial_tilt_deg=initial_tilt_deg)
    dev = Device(name="simple", gyr_noise=gyr_noise / np.sqrt(rate), acc_noise=acc_noise / np.sqrt(rate),
                 gyr_bias_offset=tuple(float(b) for b in np.broadcast_to(gyr_bias, (3,))))
    return measure(truth, dev, seed=seed + 1000, rate=rate)
