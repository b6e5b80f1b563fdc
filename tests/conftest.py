"""Shared fixtures: BROAD trials (skipped when ../shared is absent) and synthetic motion."""

import pathlib

import numpy as np
import pytest

BROAD = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"


def broad_trial(name: str):
    """gyr, acc, rate, quat, movement of a shared BROAD trial, or skip the test."""
    h5py = pytest.importorskip("h5py")
    path = BROAD / f"{name}.hdf5"
    if not path.exists():
        pytest.skip(f"BROAD trial {name} not found at {path} (../shared is only on the developers' machines)")
    with h5py.File(path, "r") as f:
        return (f["imu_gyr"][:], f["imu_acc"][:], float(f.attrs["sampling_rate"]),
                f["opt_quat"][:], f["movement"][:].astype(bool))


@pytest.fixture
def broad02():
    return broad_trial("02_undisturbed_slow_rotation_B")


def synthetic_motion(n=6000, rate=200.0, seed=0, jitter=0.0, bias=(0.0, 0.0, 0.0), g0=9.8189,
                     noise_gyr=0.002, noise_acc=0.05):
    """Smooth random rotation with exact truth: returns gyr, acc, dt, true DCM vectors.

    The body rate is a sum of sines; the true orientation is integrated exactly per step
    (rotation by the constant rate over the step), so the gravity direction c is known.
    """
    rng = np.random.default_rng(seed)
    dt = np.full(n, 1.0 / rate)
    if jitter:
        dt *= 1.0 + jitter * rng.uniform(-1, 1, n)
    t = np.cumsum(dt)
    freqs = rng.uniform(0.1, 0.6, (3, 3))
    amps = rng.uniform(0.3, 1.2, (3, 3))
    phases = rng.uniform(0, 2 * np.pi, (3, 3))
    w = np.stack([(amps[i] * np.sin(2 * np.pi * freqs[i] * t[:, None] + phases[i])).sum(1) for i in range(3)], 1)
    c = np.array([0.0, 0.0, 1.0])
    cs = np.empty((n, 3))
    for k in range(n):
        # c' = c x w  ->  rotate c about w by -|w| h
        ang = np.linalg.norm(w[k]) * dt[k]
        if ang > 0:
            axis = w[k] / np.linalg.norm(w[k])
            c = (c * np.cos(-ang) + np.cross(axis, c) * np.sin(-ang)
                 + axis * np.dot(axis, c) * (1 - np.cos(-ang)))
        cs[k] = c
    gyr = w + np.asarray(bias) + noise_gyr * rng.standard_normal((n, 3))
    acc = g0 * cs + noise_acc * rng.standard_normal((n, 3))
    return gyr, acc, dt, cs
