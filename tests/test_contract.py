"""The numbers contract (fuzzed with hypothesis, fixed seeds): for every row the output is
finite, or the sample is rejected with its status set, or the call raises InputError.
Absurd finite values, odd dtypes and timing included. More cases: DCMIMU_FUZZ=5000."""

import math
import os

import numpy as np
import pytest

hyp = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from dcmimu import DCMIMU, Params, estimate  # noqa: E402
from dcmimu.errors import InputError  # noqa: E402

N_CASES = int(os.environ.get("DCMIMU_FUZZ", "150"))
FUZZ = settings(max_examples=N_CASES, derandomize=True, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# values a sensor never gives, mixed into ordinary ones
WILD = [0.0, -0.0, 1e-300, 5e-324, 1e3, -1e4, 1e58, -1e300, 1e308, math.inf, -math.inf, math.nan]


def _column(draw, n, scale, offset):
    base = np.random.default_rng(draw(st.integers(0, 2**31))).normal(offset, scale, (n, 3))
    k = draw(st.integers(0, 4))
    for _ in range(k):
        i = draw(st.integers(0, n - 1))
        j = draw(st.integers(0, 2))
        base[i, j] = draw(st.sampled_from(WILD))
    return base


@st.composite
def recordings(draw):
    n = draw(st.integers(1, 300))
    gyr = _column(draw, n, 0.5, 0.0)
    acc = _column(draw, n, 1.0, 0.0) + np.array([0.0, 0.0, 9.81])
    how = draw(st.sampled_from(["rate", "dt", "t"]))
    if how == "rate":
        timing = {"rate": draw(st.sampled_from([1e-6, 1e-5, 0.5, 30.0, 200.0, 1e6, 1e7, 1e300, 5e-324]))}
    elif how == "dt":
        timing = {"dt": draw(st.sampled_from([1e-17, 1e-6, 0.004, 2.0, 1e5, 1e6]))}
    else:
        step = draw(st.sampled_from([1e-12, 1e-6, 0.01, 3600.0]))
        timing = {"t": np.cumsum(np.full(n, step))}
    params = draw(st.sampled_from([Params(), Params.paper(), Params.cpp(), Params(gyr_scale=None)]))
    return gyr, acc, timing, params


@FUZZ
@given(recordings())
def test_estimate_rows_are_finite_or_flagged(rec):
    gyr, acc, timing, params = rec
    try:
        res = estimate(gyr, acc, params=params, **timing)
    except InputError:
        return
    for name in ("quat", "roll", "pitch", "yaw", "bias", "bias_std", "dcm"):
        assert np.isfinite(getattr(res, name)).all(), name
    assert len(res.status) == len(gyr) and set(np.unique(res.status)) <= {0, 1, 2, 3}
    bad_g = ~(np.abs(gyr) < 1000.0).all(axis=1)
    assert (res.status[bad_g] == 2).all()  # a reading beyond any gyroscope's range is skipped
    bad_a = ~(np.abs(acc) < 1e4).all(axis=1) & ~bad_g
    assert (res.status[bad_a] == 1).all()  # ... an accelerometer's means predict only
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-9)


@FUZZ
@given(recordings(), st.sampled_from([1e-17, 1e-6, 0.01, 1e5, 1e9, math.nan, -1.0]))
def test_streaming_rows_are_finite_or_refused(rec, dt):
    gyr, acc, _timing, params = rec
    f = DCMIMU(params)
    for k in range(len(gyr)):
        try:
            rc = f.update(gyr[k], acc[k], dt)
        except InputError:
            assert not (1e-6 <= dt <= 1e5)
            return
        assert rc in (0, 1, 2, 3)
        assert np.isfinite(f.quat).all() and np.isfinite(f.bias).all() and np.isfinite(f.cov).all()


@FUZZ
@given(st.dictionaries(st.sampled_from(["g0", "q_dcm2", "q_bias2", "r_acc2", "r_a2", "p_dcm2_init", "p_bias2_init",
                                        "lowpass.tau_s", "rest.gyr_thresh", "bias_hold.fraction",
                                        "gyr_scale.std", "bias_hold.follow_s", "joseph", "rate_independent"]),
                       st.sampled_from([0.0, 1e-12, 0.3, 1.0, 7.0, 1e5, 1e6, 1e7, 1e30, 1e300, -1.0, math.nan,
                                        "no", True, None]), max_size=4))
def test_params_are_valid_or_refused(kw):
    try:
        p = Params().with_values(kw)
    except InputError:
        return
    rng = np.random.default_rng(1)
    gyr = rng.normal(0, 0.3, (200, 3))
    acc = rng.normal(0, 0.5, (200, 3)) + [0, 0, 9.81]
    res = estimate(gyr, acc, rate=100.0, params=p, cov=True)
    assert np.isfinite(res.quat).all() and np.isfinite(res.bias).all()
    ev = np.linalg.eigvalsh(res.cov[-1])
    assert ev.min() > -1e-9 * max(1.0, ev.max())


def test_odd_dtypes_convert_once_or_refuse():
    """float16/float32/int input works like float64; complex is refused; the streaming fast
    path takes only float64 (no recompilation per dtype)."""
    rng = np.random.default_rng(0)
    g = rng.normal(0, 0.2, (100, 3))
    a = rng.normal(0, 0.2, (100, 3)) + [0, 0, 9.81]
    ref = estimate(g, a, rate=100.0)
    for dt_ in (np.float32, np.float16):
        r = estimate(g.astype(dt_), a.astype(dt_), rate=100.0)
        assert np.isfinite(r.quat).all()
    assert np.array_equal(estimate(g.astype(np.float64), a, rate=100.0).quat, ref.quat)
    with pytest.raises(InputError, match="complex"):
        estimate(g + 1j, a, rate=100.0)
    f = DCMIMU()
    assert f.update(np.zeros(3, np.float16), np.array([0, 0, 9.81], np.float32), 0.01) == 0
    with pytest.raises(InputError, match="complex"):
        f.update(np.zeros(3) + 0j, [0, 0, 9.81], 0.01)
    with pytest.raises(InputError, match="dt"):
        f.update([0, 0, 0], [0, 0, 9.81], "soon")


def test_the_issues_reproducers():
    z = np.zeros((400, 3))
    a = np.tile([0, 0, 9.8189], (400, 1))
    a[100, 0] = 1e58
    r = estimate(z, a, rate=200)
    assert np.isfinite(r.quat).all() and r.status[100] == 1
    f = DCMIMU()
    for _ in range(1000):
        f.update([0, 0, 0], [0, 0, 9.81], 0.01)
    assert f.update([0, 0, 1e300], [0, 0, 9.81], 0.01) == 2 and np.isfinite(f.quat).all()
    for kw in (dict(rate=5e-324), dict(rate=1e300), dict(dt=1e-17)):
        with pytest.raises(InputError):
            estimate(z, a, **kw)
    for kw in (dict(g0=1e300), dict(q_bias2=1e30), dict(joseph="no")):
        with pytest.raises(InputError):
            Params(**kw)


def test_timing_problems_are_said_in_words():
    """A one-hour gap, a 150 kHz apparent rate, heavy jitter and a saturated gyroscope warn; an
    all-NaN gyroscope is refused; a clean recording says nothing."""
    import warnings

    from dcmimu.errors import TimingWarning
    from dcmimu.simulate import simulate

    s = simulate(30, 100.0, seed=4)

    def said(t=None, gyr=None, **kw):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            estimate(s.gyr if gyr is None else gyr, s.acc, t=s.t if t is None else t, **kw)
        return " ".join(str(x.message) for x in w if issubclass(x.category, TimingWarning))

    assert said() == ""
    gap = s.t.copy()
    gap[1500:] += 3600.0
    assert "gap" in said(t=gap) and "3.6e+03 s" in said(t=gap)
    assert "jitter" not in said(t=gap)  # a pause in a regular log is said once, as a gap
    pause = s.t.copy()
    pause[1500:] += 5.0
    assert "gap" in said(t=pause) and "jitter" not in said(t=pause)
    slow = said(t=s.t * 50.0)  # 2 Hz: every step longer than gap_s
    assert "longer than Params.gap_s" in slow
    assert said(t=s.t * 50.0, params=Params(gap_s=1.0)) == ""
    assert "kHz" in said(t=s.t / 1500.0)
    rng = np.random.default_rng(0)
    assert "jitter" in said(t=np.cumsum(rng.uniform(0.001, 0.03, len(s.t))))
    sat = s.gyr.copy()
    sat[:, 2] = np.clip(sat[:, 2] * 40.0, -np.radians(250.0), np.radians(250.0))
    assert "saturates" in said(gyr=sat)
    # a long recording is checked on an evenly spread subsample: the same verdicts
    long_t = np.arange(8 * len(s.t)) / 100.0
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        estimate(np.tile(sat, (8, 1)), np.tile(s.acc, (8, 1)), t=long_t)
        estimate(np.tile(s.gyr, (8, 1)), np.tile(s.acc, (8, 1)), t=long_t)
    said_long = [str(x.message) for x in w if issubclass(x.category, TimingWarning)]
    assert len(said_long) == 1 and "saturates" in said_long[0]
    with pytest.raises(InputError, match="no gyroscope sample is finite"):
        estimate(np.full_like(s.gyr, np.nan), s.acc, t=s.t)


@settings(max_examples=max(20, N_CASES // 5), derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(recordings())
def test_smoother_rows_are_finite_or_refused(rec):
    """The smoother under the same inputs: finite rows or InputError, never a numerical error."""
    gyr, acc, timing, params = rec
    try:
        res = estimate(gyr, acc, params=params, smooth=True, **timing)
    except InputError:
        return
    assert np.isfinite(res.quat).all() and np.isfinite(res.bias).all()


def test_smoother_survives_a_singular_prediction_covariance():
    from dcmimu._kernels.smoother import _solve

    A = np.zeros((3, 3))
    A[0, 0] = 2.0
    B = np.ones((3, 2))
    assert np.allclose(_solve(A, B), [[0.5, 0.5], [0, 0], [0, 0]])
    assert np.allclose(_solve(2.0 * np.eye(3), B), 0.5)


@FUZZ
@given(recordings(), st.integers(0, 2**31), st.sampled_from([1, 3]), st.booleans())
def test_with_a_magnetometer_rows_are_finite_or_flagged(rec, seed, every, smooth):
    """Wild magnetometer values too (zero, NaN, inf, 1e300, a field that jumps): the heading
    stays finite, the inclination is that of the run without it, every row has a flag."""
    gyr, acc, timing, params = rec
    n = len(gyr)
    rng = np.random.default_rng(seed)
    mag = rng.normal([20.0, 0.0, -40.0], 2.0, (n, 3)) + rng.normal(0, 30.0, 3) * (np.arange(n) > n // 2)[:, None]
    for _ in range(int(rng.integers(0, 4))):
        mag[int(rng.integers(0, n)), int(rng.integers(0, 3))] = WILD[int(rng.integers(0, len(WILD)))]
    if every > 1:
        mag[np.arange(n) % every != 0] = np.nan
    try:
        res = estimate(gyr, acc, params=params, mag=mag, smooth=smooth, **timing)
    except InputError:
        return
    for name in ("quat", "roll", "pitch", "yaw", "heading_std"):
        assert np.isfinite(getattr(res, name)).all(), name
    assert set(np.unique(res.mag_status)) <= {0, 1, 2, 3, 4}
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-9)
    plain = estimate(gyr, acc, params=params, smooth=smooth, **timing)
    np.testing.assert_array_equal(res.roll, plain.roll)
