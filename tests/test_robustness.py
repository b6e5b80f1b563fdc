"""The default filter on synthetic extremes: fast spins, 100 Hz to 1 kHz, jittered time, long rest."""

import numpy as np
import pytest

from dcmimu import DCMIMU, Params, estimate
from dcmimu.experiments.metrics import rmse
from dcmimu.simulate import simulate


def _incl(params, s):
    return rmse(estimate(s.gyr, s.acc, t=s.t, params=params).quat, s.quat, s.movement).inclination


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_same_parameters_from_100_hz_to_1_khz(rate):
    # the same trajectory; white noise of the same density (per-sample std grows with sqrt(rate))
    kw = dict(duration_s=40, motion="mixed", seed=5, max_acc=2.0, rest_s=10.0)
    ref = simulate(rate=300.0, gyr_noise=0.002 * np.sqrt(3.0), acc_noise=0.03 * np.sqrt(3.0), **kw)
    s = simulate(rate=rate, gyr_noise=0.002 * np.sqrt(rate / 100), acc_noise=0.03 * np.sqrt(rate / 100), **kw)
    e, e_ref = _incl(Params(), s), _incl(Params(), ref)
    assert e < 0.3 and 0.5 < e / e_ref < 2.0


def _bias_std_bound(params: Params) -> float:
    """The prior bias std, plus what its random walk may add before the data inform the bias:
    the accelerometer does not teach it while it does not follow gravity (bias_hold), and at
    rest the zero-rate update starts after rest.min_s."""
    return float(np.sqrt(params.p_bias2_init + params.q_bias2 * 10.0) * (1 + 1e-6))


def test_spins_up_to_2000_deg_s():
    s = simulate(30, 1000.0, motion="rotation", seed=6, max_rate_deg_s=2000.0, rest_s=10.0)
    res = estimate(s.gyr, s.acc, t=s.t)
    assert np.percentile(np.degrees(np.linalg.norm(s.rate_true, axis=1)), 99) > 1000
    assert np.isfinite(res.quat).all() and np.all(res.bias_std <= _bias_std_bound(Params()))
    assert rmse(res.quat, s.quat, s.movement).inclination < 0.5
    assert _incl(Params.paper(), s) > 5 * rmse(res.quat, s.quat, s.movement).inclination
    # the simulated gyroscope has no scale error: fast spins must not invent one
    assert np.abs(res.gyr_scale).max() < 1e-3


def test_jittered_sample_times():
    kw = dict(duration_s=40, rate=200.0, motion="mixed", seed=8, rest_s=10.0)
    e0 = _incl(Params(), simulate(**kw))
    e1 = _incl(Params(), simulate(jitter=0.5, **kw))
    assert e1 < 0.3 and e1 < 2 * e0 + 0.05


def test_two_hours_at_rest_keep_P_bounded():
    n = 2 * 3600 * 100
    rng = np.random.default_rng(9)
    c = np.array([0.2, -0.3, 0.93])
    c /= np.linalg.norm(c)
    bias = np.radians([0.3, -0.2, 0.4])
    gyr = bias + 0.002 * rng.standard_normal((n, 3))
    acc = 9.8189 * c + 0.03 * rng.standard_normal((n, 3))
    for params in (Params(), Params.paper()):
        res = estimate(gyr, acc, rate=100.0, params=params)
        assert np.isfinite(res.quat).all()
        assert np.degrees(np.arccos(min(1.0, res.dcm[-1] @ c))) < 0.05
        # the variance never grows past its start, and stays positive
        assert np.all(res.bias_std <= _bias_std_bound(params)) and np.all(res.bias_std[-1] > 0)
        f = DCMIMU(params)  # the streaming filter over the same two hours: the final P is valid
        for k in range(n):
            f.update(gyr[k], acc[k], 0.01)
        P = f.cov
        assert np.array_equal(P, P.T) and np.linalg.eigvalsh(P).min() > -1e-15
        assert np.allclose(f.bias, res.bias[-1], rtol=0, atol=1e-15)
        if params.gyr_scale is not None:  # at rest the scale errors are unobservable: they stay put
            P9 = f.cov
            assert P9.shape == (9, 9)
            assert np.linalg.eigvalsh(P9).min() > -1e-15
            assert np.all(np.sqrt(np.diag(P9)[6:]) <= params.gyr_scale.std * (1 + 1e-9))
            assert np.abs(f.gyr_scale).max() < 1e-3
    # with rest detection the default learns the bias on all three axes
    res = estimate(gyr, acc, rate=100.0)
    assert np.all(np.abs(np.degrees(res.bias[-1] - bias)) < 0.01)


def test_a_slow_steady_turn_is_not_taken_for_a_gyro_bias():
    """After rest, a level turntable at 3 deg/s about gravity: only the gyro sees it.

    Rest detection alone (steady gyro, steady accelerometer) would call this rest and let
    the zero-rate update absorb the turn as a z bias; the gate on the bias uncertainty
    keeps the yaw."""
    rate, n_rest, n_turn = 100.0, 1000, 6000
    w = np.zeros((n_rest + n_turn, 3))
    w[n_rest:, 2] = np.radians(3.0)
    acc = np.tile([0.0, 0.0, 9.8189], (len(w), 1))
    yaw_true = np.radians(3.0) * n_turn / rate
    with_gate = estimate(w, acc, rate=rate)
    no_gate = estimate(w, acc, rate=rate, params=Params().with_values({"rest.gate": 0.0}))
    assert abs(np.unwrap(with_gate.yaw)[-1] - yaw_true) < np.radians(1.0)
    assert abs(np.unwrap(no_gate.yaw)[-1] - yaw_true) > np.radians(20.0)
