"""dcmimu.experiments.timing: the lag of simulated sensors delayed by a known amount."""

import numpy as np
import pytest

from dcmimu.errors import InputError
from dcmimu.experiments.timing import acc_lag, gyro_lag, gyro_matrix
from dcmimu.simulate import random_motion


@pytest.fixture(scope="module")
def truth():
    return random_motion(40.0, 200.0, motion="mixed", seed=3, max_rate_deg_s=200.0, max_acc=4.0)


def delayed(x: np.ndarray, lag: float) -> np.ndarray:
    """Samples of ``x`` as a sensor ``lag`` samples late would report them."""
    k = np.arange(len(x), dtype=float)
    return np.column_stack([np.interp(k - lag, k, x[:, i]) for i in range(3)])


@pytest.mark.parametrize("lag", [0.0, 0.7, 1.3, -0.4])
def test_gyro_lag_recovers_a_known_delay(truth, lag):
    fit = gyro_lag(delayed(truth.rate, lag), truth.quat, 200.0, truth.movement)
    assert fit.lag == pytest.approx(lag, abs=0.06)
    assert fit.residual <= fit.residual_at_zero + 1e-12
    if lag != 0.0:
        assert fit.residual < 0.5 * fit.residual_at_zero


@pytest.mark.parametrize("lag", [0.0, 0.8, -1.1])
def test_acc_lag_recovers_a_known_delay(truth, lag):
    fit = acc_lag(delayed(truth.f_body, lag), truth.quat, truth.acc_nav, truth.movement, g0=9.8189)
    assert fit.lag == pytest.approx(lag, abs=0.06)


def test_gyro_lag_is_not_fooled_by_gain_and_offset(truth):
    # a 2 % gain error and a bias are fitted away; only the timing moves the minimum
    g = 1.02 * delayed(truth.rate, 0.5) + np.radians([1.0, -2.0, 0.5])
    assert gyro_lag(g, truth.quat, 200.0, truth.movement).lag == pytest.approx(0.5, abs=0.06)


def test_lag_needs_a_reference(truth):
    with pytest.raises(InputError):
        gyro_lag(truth.rate, np.full_like(truth.quat, np.nan), 200.0)
    with pytest.raises(InputError):
        gyro_lag(truth.rate, truth.quat, 200.0, np.zeros(len(truth.t), dtype=bool))
    with pytest.raises(InputError, match="same N"):
        gyro_lag(truth.rate[:-5], truth.quat, 200.0)
    with pytest.raises(InputError, match="same N"):
        acc_lag(truth.f_body, truth.quat, truth.acc_nav[:, :2])


def test_gyro_matrix_recovers_cross_axis_terms(truth):
    # the gyroscope reads G = A^-1 (rate) + bias: the reference rate is A G - A bias
    A = np.array([[1.003, 0.004, -0.002], [-0.003, 0.998, 0.005], [0.001, -0.004, 1.001]])
    bias = np.radians([0.5, -0.3, 0.2])
    g = delayed(truth.rate, 0.6) @ np.linalg.inv(A).T + bias
    M, o = gyro_matrix(g, truth.quat, 200.0, truth.movement)
    np.testing.assert_allclose(M, A, atol=3e-4)
    np.testing.assert_allclose(o, -A @ bias, atol=np.radians(0.01))
