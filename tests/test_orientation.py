import numpy as np

from dcmimu import estimate
from dcmimu.orientation import dcm_from_quat, euler_from_quat, quat_about_z, quat_conj, quat_from_euler, quat_mul
from tests.conftest import synthetic_motion


def test_euler_quat_round_trip():
    rng = np.random.default_rng(0)
    e = np.column_stack([rng.uniform(-3, 3, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3, 3, 500)])
    assert np.allclose(euler_from_quat(quat_from_euler(*e.T)), e, atol=1e-12)


def test_quat_product_inverse_and_about_z():
    q = quat_from_euler(0.3, -0.2, 1.0)
    assert np.allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0])
    assert np.allclose(quat_mul(quat_about_z(0.4), quat_about_z(0.6)), quat_about_z(1.0))


def test_kernel_quaternion_agrees_with_euler_path():
    """Two independent paths: the kernel's quaternion vs Euler outputs converted here."""
    gyr, acc, dt, _ = synthetic_motion(n=3000, seed=12)
    res = estimate(gyr, acc, dt=dt)
    q2 = quat_from_euler(res.roll, res.pitch, res.yaw)
    q2 *= np.sign(q2[:, :1])
    assert np.allclose(res.quat, q2, atol=1e-12)
    assert np.allclose(dcm_from_quat(res.quat), res.dcm, atol=1e-12)
