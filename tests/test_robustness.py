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


def _with_gap(platform, grade, gap_s, params, at=4000, rate=100.0):
    """The simulated platform (seed 3) with ``gap_s`` seconds missing at sample ``at``: the
    inclination RMSE over the 10 s after the gap and beyond, the largest bias error beyond, and
    the status of the step after the gap."""
    from dcmimu.experiments.metrics import error_angles
    from dcmimu.simulate.platforms import platform_recording

    s = platform_recording(platform, rate, grade, seed=3)
    t = np.arange(len(s.gyr)) / rate
    b = at + int(round(gap_s * rate))
    keep = np.r_[0:at, b:len(t)]
    with pytest.warns(Warning, match="gap"):
        r = estimate(s.gyr[keep], s.acc[keep], t=t[keep], params=params)
    inc = np.degrees(error_angles(r.quat, s.quat[keep], None)["inclination"])
    tk = t[keep]
    soon, late = (tk >= t[b]) & (tk < t[b] + 10.0), tk >= t[b] + 10.0
    berr = np.degrees(np.abs(r.bias[late] - s.gyr_bias_true[keep][late])).max()
    return np.sqrt(np.mean(inc[soon] ** 2)), np.sqrt(np.mean(inc[late] ** 2)), berr, r.status[at]


@pytest.mark.parametrize("gap_s", [0.5, 2.0])
def test_a_gap_in_the_log_is_not_integrated_as_one_long_step(gap_s):
    """Integrated over the gap, one sample's rate turned a hand's c by tens of degrees, the follow
    and slow-innovation statistics took the jump for the accelerometer not following gravity,
    and the filter stayed 10-100 deg off for tens of seconds, its bias learning the error; with
    the gap handled the tilt is found again within seconds and the bias is kept."""
    from dcmimu._kernels import dcm as k

    soon, late, berr, status = _with_gap("handheld", "industrial", gap_s, Params())
    assert status == k.STATUS_RESTARTED
    assert soon < 2.0 and late < 0.15 and berr < 0.1  # 0.63-1.37, 0.07-0.08, 0.02; no gap 0.06, 0.01
    off = _with_gap("handheld", "industrial", gap_s, Params(gap_s=0.0))
    assert off[0] > 10.0 and off[1] > 1.5 and off[2] > 0.5  # measured 12-98 deg, 1.8-45, 0.8-2.2
    assert off[3] != k.STATUS_RESTARTED


def test_a_gap_keeps_a_level_vehicles_tilt():
    """A vehicle turning about the vertical keeps its tilt across a gap: c is kept and its
    variance grows by no more than the tilt's recent spread, so the young low-pass, off by the
    centripetal acceleration, does not take it over (grown by the tilt rate alone: 6.8 deg
    over the next 10 s; c taken from the accelerometer instead: 16-23)."""
    soon, late, berr, _ = _with_gap("vehicle", "industrial", 5.0, Params())
    assert soon < 4.0 and late < 4.0 and berr < 0.35  # measured 2.5, 3.1, 0.23; no gap 4.5, 3.3


def test_gap_s_is_validated_and_paper_has_none():
    assert Params.paper().gap_s == 0.0
    for bad in (-1.0, float("nan"), 1e6):
        with pytest.raises(Exception, match="gap_s"):
            Params(gap_s=bad)


def test_the_smoother_crosses_a_gap():
    """The smoother's passes with the bias given start from a tiny variance of c; across a gap
    the tilt's growth is not capped by it (the RTS pass, the two passes and their fusion stay
    within a fraction of a degree of the recording without the gap)."""
    from dcmimu.experiments.metrics import error_angles
    from dcmimu.simulate.platforms import platform_recording

    s = platform_recording("handheld", 100.0, "industrial", seed=3)
    t = np.arange(len(s.gyr)) / 100.0
    keep = np.r_[0:4000, 4200:len(t)]

    def incl(params):
        with pytest.warns(Warning, match="gap"):
            r = estimate(s.gyr[keep], s.acc[keep], t=t[keep], params=params, smooth=True)
        return np.degrees(np.sqrt(np.mean(error_angles(r.quat, s.quat[keep], None)["inclination"] ** 2)))

    assert incl(Params()) < 0.3  # measured 0.07 (no gap 0.04)
    assert incl(Params(gap_s=0.0)) > 5.0  # 25


def test_a_gyroscope_glitch_is_skipped():
    """One wild gyroscope reading (35 rad/s on x for one sample: a full-scale spike of a
    +-2000 deg/s part) turned c by 20 deg; on a vehicle, whose accelerometer the hold rightly
    distrusts, that error lasted: 15 deg 40 s later. Skipped as a glitch, it changes nothing."""
    from dcmimu._kernels import dcm as k
    from dcmimu.experiments.metrics import error_angles
    from dcmimu.simulate.platforms import platform_recording

    s = platform_recording("vehicle", 100.0, "industrial", seed=3)
    g = s.gyr.copy()
    g[4000, 0] += 35.0

    def incl(gyr, params):
        r = estimate(gyr, s.acc, rate=100.0, params=params)
        return np.degrees(error_angles(r.quat, s.quat, None)["inclination"]), r.status

    clean, _ = incl(s.gyr, Params())
    spiked, status = incl(g, Params())
    assert status[4000] == k.STATUS_SKIPPED and status[4001] == k.STATUS_OK
    assert np.abs(spiked - clean)[4000:].max() < 0.05
    off, _ = incl(g, Params(gyr_jump=0.0))
    assert off[5000] > 10.0 and off[8000] > 5.0  # measured 20 and 15 deg


def test_a_real_jump_of_the_rate_costs_one_sample():
    """A spin about the vertical that starts and stops at once (0 -> 12 rad/s -> 0 between two
    samples): each jump's first sample is skipped, its time goes to the next, which reads the
    same rate, so the heading turns as it would without the glitch test."""
    rate, n = 100.0, 1000
    gyr = np.zeros((n, 3))
    gyr[500:550, 2] = 12.0  # 0.5 s at 12 rad/s: 6 rad
    acc = np.tile([0.0, 0.0, 9.8189], (n, 1))
    with pytest.warns(Warning, match="saturates"):
        on = estimate(gyr, acc, rate=rate)
    with pytest.warns(Warning, match="saturates"):  # 5 % of the samples at one value
        off = estimate(gyr, acc, rate=rate, params=Params(gyr_jump=0.0))
    assert set(np.flatnonzero(on.status == 2)) == {500, 550}
    d = np.degrees(np.abs(np.angle(np.exp(1j * (on.yaw - off.yaw)))))
    taken = on.status != 2  # a skipped row holds the state before it: one sample behind
    assert d[taken].max() < 0.01 and d[~taken].max() > 5.0  # 12 rad/s for 10 ms: 6.9 deg
    assert abs(np.unwrap(on.yaw)[-1] - np.unwrap(on.yaw)[0] - 6.0) < 0.02


def test_gyr_jump_is_validated_and_paper_has_none():
    assert Params.paper().gyr_jump == 0.0
    for bad in (-1.0, float("nan"), 1e5):
        with pytest.raises(Exception, match="gyr_jump"):
            Params(gyr_jump=bad)
