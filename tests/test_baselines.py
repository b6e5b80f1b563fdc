import math

import numpy as np
import pytest

from dcmimu import estimate
from dcmimu.baselines import madgwick, mahony
from tests.conftest import synthetic_motion

G0 = 9.8189


@pytest.mark.parametrize("fn", [madgwick, mahony])
def test_static_tilt_converges_from_level(fn):
    roll, pitch = 0.4, -0.3
    c = np.array([-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)])
    n = 6000
    res = fn(np.zeros((n, 3)), np.tile(G0 * c, (n, 1)), rate=100.0, init="identity")
    # Madgwick's normalised gradient step (size h·β) chatters about the solution: ~1e-3 rad
    assert res.roll[-1] == pytest.approx(roll, abs=2e-3)
    assert res.pitch[-1] == pytest.approx(pitch, abs=2e-3)
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0)


@pytest.mark.parametrize("fn", [madgwick, mahony])
def test_rotation_about_z_integrates_yaw(fn):
    n, wz = 1000, 0.5
    res = fn(np.tile([0.0, 0.0, wz], (n, 1)), np.tile([0.0, 0.0, G0], (n, 1)), rate=100.0)
    # q <- normalise(q + h/2 q (x) (0, w)) turns by 2 atan(h w / 2) per step
    assert np.unwrap(res.yaw)[-1] == pytest.approx(n * 2 * math.atan(0.005 / 2), rel=1e-9)
    assert np.max(np.abs(res.roll)) < 1e-12


def test_all_three_track_calibrated_motion():
    gyr, acc, dt, cs = synthetic_motion(n=8000, seed=21)
    for res in (estimate(gyr, acc, dt=dt), madgwick(gyr, acc, dt=dt), mahony(gyr, acc, dt=dt)):
        ang = np.degrees(np.arccos(np.clip(np.sum(res.dcm * cs, 1), -1, 1)))
        assert np.sqrt(np.mean(ang[1000:] ** 2)) < 2.0


def test_gyro_bias_hurts_baselines_not_dcm():
    """docs/equations.md §1–5: with a constant gyro bias under rotation DCM-IMU's tilt stays small."""
    gyr, acc, dt, cs = synthetic_motion(n=30000, seed=22, bias=np.radians([3.0, 3.0, 3.0]))
    errs = {}
    for name, res in (("dcm", estimate(gyr, acc, dt=dt)), ("madgwick", madgwick(gyr, acc, dt=dt)),
                      ("mahony", mahony(gyr, acc, dt=dt))):
        ang = np.degrees(np.arccos(np.clip(np.sum(res.dcm * cs, 1), -1, 1)))
        errs[name] = np.sqrt(np.mean(ang[10000:] ** 2))
    assert errs["dcm"] < errs["madgwick"] and errs["dcm"] < errs["mahony"]


def test_mahony_integral_learns_bias_and_nan_rows():
    gyr, acc, dt, _ = synthetic_motion(n=20000, seed=23, bias=np.radians([1.0, -1.0, 0.5]))
    res = mahony(gyr, acc, dt=dt, ki=0.05)
    assert np.max(np.abs(res.bias[-1, :2] - np.radians([1.0, -1.0]))) < np.radians(0.3)
    gyr[5] = np.nan
    acc[7] = np.nan
    r = madgwick(gyr, acc, dt=dt)
    assert r.status[5] == 2 and r.status[7] == 1 and np.isfinite(r.quat).all()
