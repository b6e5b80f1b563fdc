"""The DCM-IMU filter: reference agreement, analytic cases, invariants, streaming = batch."""

import math
import pathlib
import warnings

import numpy as np
import pytest

import dcmimu
from dcmimu import DCMIMU, BiasHold, GyrScale, InputError, Params, estimate
from tests.conftest import synthetic_motion
from tests.reference import reference_filter


def _compare_with_reference(gyr, acc, dt):
    ref = reference_filter(gyr, acc, dt)
    res = estimate(gyr, acc, dt=dt, params=Params.paper(), cov=True)
    for name in ("roll", "pitch"):
        assert np.max(np.abs(getattr(res, name) - ref[name])) <= 1e-9, name
    dyaw = np.angle(np.exp(1j * (res.yaw - ref["yaw"])))
    assert np.max(np.abs(dyaw)) <= 1e-9
    assert np.max(np.abs(np.hstack([res.dcm, res.bias]) - ref["x"])) <= 1e-12
    assert np.max(np.abs(res.cov - ref["P"])) <= 1e-12


def test_paper_matches_reference_on_broad(broad02):
    gyr, acc, rate, _, _ = broad02
    s = slice(7000, 13000)  # 6000 samples that include the start of the motion
    g, a = gyr[s], acc[s]
    _compare_with_reference(g, a, np.full(len(g), 1.0 / rate))


def test_paper_matches_reference_with_jitter():
    gyr, acc, dt, _ = synthetic_motion(n=5000, jitter=0.4, seed=3)
    _compare_with_reference(gyr, acc, dt)


def test_standard_update_equals_joseph():
    gyr, acc, dt, _ = synthetic_motion(n=5000, seed=4)
    a = estimate(gyr, acc, dt=dt, params=Params.paper(), cov=True)
    b = estimate(gyr, acc, dt=dt, params=Params.paper().replace(joseph=False), cov=True)
    assert np.max(np.abs(a.cov - b.cov)) < 1e-12
    assert np.max(np.abs(a.quat - b.quat)) < 1e-10


@pytest.mark.parametrize("preset,n", [("paper", 2000), ("default", 6000)])
@pytest.mark.parametrize("roll,pitch", [(0.0, 0.0), (0.3, -0.2), (-1.0, 0.7)])
def test_static_sensor_gives_its_tilt(roll, pitch, preset, n):
    params = Params.paper() if preset == "paper" else Params()
    g0 = params.g0
    c = np.array([-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)])
    # cold start from level: 20 s (paper) or 60 s (the default's low-pass converges more slowly)
    res = estimate(np.zeros((n, 3)), np.tile(g0 * c, (n, 1)), rate=100.0, init="params", params=params)
    assert res.roll[-1] == pytest.approx(roll, abs=1e-4)
    assert res.pitch[-1] == pytest.approx(pitch, abs=1e-4)
    assert np.max(np.abs(res.acc_ng[-1])) < 1e-3
    warm = estimate(np.zeros((n, 3)), np.tile(g0 * c, (n, 1)), rate=100.0, init="accel", params=params)
    assert np.max(np.abs(warm.roll - roll)) < 1e-12 and np.max(np.abs(warm.yaw)) < 1e-12
    assert np.max(np.abs(warm.acc_ng)) < 1e-12


@pytest.mark.parametrize("preset", ["paper", "default"])
def test_pure_rotation_about_z_integrates_yaw(preset):
    n, rate, wz = 1000, 100.0, 0.5  # 10 s at 0.5 rad/s -> 5 rad
    params = Params.paper() if preset == "paper" else Params()
    g0 = params.g0
    res = estimate(np.tile([0.0, 0.0, wz], (n, 1)), np.tile([0.0, 0.0, g0], (n, 1)), rate=rate, params=params)
    yaw = np.unwrap(res.yaw)
    if preset == "paper":  # the published first-order step turns R by atan(h w) per sample
        assert yaw[-1] == pytest.approx(n * math.atan(wz / rate), rel=1e-12)
        assert yaw[-1] == pytest.approx(wz * n / rate, rel=1e-4)
    else:  # exact rotation
        assert yaw[-1] == pytest.approx(wz * n / rate, rel=1e-12)
    assert np.max(np.abs(res.roll)) < 1e-12 and np.max(np.abs(res.pitch)) < 1e-12
    # the quaternion is a rotation about z by the yaw
    expect = np.array([np.cos(yaw[-1] / 2), 0, 0, np.sin(yaw[-1] / 2)])
    assert np.allclose(res.quat[-1], expect * np.sign(expect[0]), atol=1e-12)


def test_exact_prediction_preserves_tilt_under_fast_spin():
    """A level sensor spinning at 2000 deg/s about a tilted axis: c turns exactly, |c| = 1."""
    rate, n = 200.0, 400
    axis = np.array([0.3, -0.2, 0.9])
    axis /= np.linalg.norm(axis)
    w = np.radians(2000.0) * axis
    p = Params(lowpass=None, start=None, rest=None, motion_bias=None, q_dcm2=1e-30)
    f = DCMIMU(p, init="params")
    for _ in range(n):
        f.update(w, [np.nan] * 3, 1.0 / rate)
    # gravity seen from the sensor turns by -w t about the axis: Rodrigues by hand
    th = -np.linalg.norm(w) * n / rate
    e = np.array([0.0, 0.0, 1.0])
    c = e * np.cos(th) + np.cross(axis, e) * np.sin(th) + axis * (axis @ e) * (1 - np.cos(th))
    assert np.allclose(f.dcm, c, atol=1e-9)


def test_constant_bias_converges_under_rotation():
    bias = np.radians([1.5, -2.0, 1.0])
    gyr, acc, dt, _ = synthetic_motion(n=40000, rate=200.0, bias=bias, seed=1)
    res = estimate(gyr, acc, dt=dt, params=Params.paper())
    assert np.max(np.abs(res.bias[-1] - bias)) < np.radians(0.1)
    # the reported uncertainty covers the error
    assert np.all(np.abs(res.bias[-1] - bias) < 4 * res.bias_std[-1] + np.radians(0.02))


def test_tracks_tilt_of_synthetic_motion():
    gyr, acc, dt, cs = synthetic_motion(n=8000, seed=2)
    res = estimate(gyr, acc, dt=dt)
    ang = np.degrees(np.arccos(np.clip(np.sum(res.dcm * cs, 1), -1, 1)))
    assert np.sqrt(np.mean(ang[1000:] ** 2)) < 1.0


def test_jacobian_matches_finite_differences():
    """F of the kernel's prediction, rebuilt from the reference equations, vs finite differences."""
    from tests.reference import skew
    rng = np.random.default_rng(0)
    c = rng.normal(size=3)
    c /= np.linalg.norm(c)
    b = rng.normal(scale=0.1, size=3)
    w = rng.normal(size=3)
    h = 0.01

    def f(x):
        return np.concatenate([x[:3] + h * np.cross(x[:3], w - x[3:]), x[3:]])

    x = np.concatenate([c, b])
    F = np.eye(6)
    F[:3, :3] -= h * skew(w - b)
    F[:3, 3:] -= h * skew(c)
    eps = 1e-6
    Fd = np.column_stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(6)])
    assert np.allclose(F, Fd, atol=1e-9)
    # and the kernel uses this F: one step of P from a random SPD matrix, no update
    A = rng.normal(size=(6, 6))
    P0 = A @ A.T
    f1 = DCMIMU(Params.paper().replace(q_dcm2=1e-30, q_bias2=1e-30), init="params")
    f1.set_state(dcmimu.FilterState(x=x, P=P0, yaw=0.0, raw=f1.get_state().raw))
    f1.update(w, np.full(3, np.nan), h)
    L = np.linalg.norm(f(x)[:3])
    J = np.eye(6)
    cc = f(x)[:3]
    J[:3, :3] = (L**2 * np.eye(3) - np.outer(cc, cc)) / L**3
    expect = J @ (F @ P0 @ F.T) @ J.T
    assert np.allclose(f1.cov, expect, rtol=1e-10, atol=1e-12)


def test_exact_prediction_jacobian_matches_finite_differences():
    """The default's P- = F P F^T: F from finite differences of the exact step."""
    rng = np.random.default_rng(3)
    c = rng.normal(size=3)
    c /= np.linalg.norm(c)
    b = rng.normal(scale=0.1, size=3)
    w = rng.normal(size=3) * 3.0
    h = 0.005

    def f(x):  # exact rotation of c by -(w - b) h
        v = w - x[3:]
        th = np.linalg.norm(v) * h
        k = v / np.linalg.norm(v)
        cc = x[:3]
        return np.concatenate([cc * np.cos(th) - np.cross(k, cc) * np.sin(th) + k * (k @ cc) * (1 - np.cos(th)), x[3:]])

    x = np.concatenate([c, b])
    eps = 1e-6
    Fd = np.column_stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(6)])
    A = rng.normal(size=(6, 6))
    P0 = A @ A.T
    f1 = DCMIMU(Params(q_dcm2=1e-30, q_bias2=1e-30, q_scale2=0.0, lowpass=None, start=None, rest=None, motion_bias=None), init="params")
    f1.set_state(dcmimu.FilterState(x=x, P=P0, yaw=0.0, raw=f1.get_state().raw))
    f1.update(w, np.full(3, np.nan), h)
    cc = f(x)[:3]
    J = np.eye(6)
    J[:3, :3] -= np.outer(cc, cc)  # |c-| = 1 exactly, so the projection is I - c c^T
    expect = J @ (Fd @ P0 @ Fd.T) @ J.T
    # the bias block of F is -h [c_mid]x, first order in h: agreement to O(h^2 |w|)
    assert np.allclose(f1.cov[:6, :6], expect, rtol=1e-3, atol=1e-3 * np.abs(expect).max())
    assert np.allclose(f1.dcm, cc, atol=1e-12)


def test_invariants_unit_norm_and_psd():
    gyr, acc, dt, _ = synthetic_motion(n=3000, jitter=0.3, seed=5)
    acc[::7] += 5.0  # disturbances
    res = estimate(gyr, acc, dt=dt, cov=True)
    assert np.allclose(np.linalg.norm(res.dcm, axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-12)
    assert np.array_equal(res.cov, np.transpose(res.cov, (0, 2, 1)))
    assert np.linalg.eigvalsh(res.cov).min() > -1e-12


def test_streaming_equals_batch_bit_for_bit():
    gyr, acc, dt, _ = synthetic_motion(n=3000, jitter=0.3, seed=6)
    gyr[100] = np.nan
    acc[200:210] = np.nan
    for params in (Params(), Params.paper(), Params.cpp(), Params(yaw_method="row")):
        res = estimate(gyr, acc, dt=dt, params=params, cov=True)
        f = DCMIMU(params)
        for k in range(len(gyr)):
            st = f.update(gyr[k], acc[k], dt[k])
            assert st == res.status[k]
            if k % 97 == 0 or k == len(gyr) - 1:
                assert np.array_equal(f.quat, res.quat[k])
                assert np.array_equal(f.cov, res.cov[k])
                assert np.array_equal(f.bias, res.bias[k])
                assert f.yaw == res.yaw[k] and f.roll == res.roll[k] and f.pitch == res.pitch[k]


def test_derived_outputs_agree_with_the_recorded_state():
    """quat, roll and pitch are made from dcm and yaw after the loop (when first read): the
    quaternion's third row of R is c, its yaw is res.yaw, and a second read is the same array."""
    gyr, acc, dt, _ = synthetic_motion(n=2000, seed=12)
    for smooth in (False, True):
        res = estimate(gyr, acc, dt=dt, smooth=smooth)
        w, x, y, z = res.quat.T
        third = np.column_stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
        np.testing.assert_allclose(third, res.dcm, atol=1e-12)
        yaw_q = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        np.testing.assert_allclose(np.angle(np.exp(1j * (yaw_q - res.yaw))), 0.0, atol=1e-9)
        np.testing.assert_allclose(res.roll, np.arctan2(res.dcm[:, 1], res.dcm[:, 2]), atol=0)
        assert res.quat is res.quat and res.roll.base is res.pitch.base
        assert len(res) == len(gyr)


def test_batch_chunks_do_not_change_results(monkeypatch):
    gyr, acc, dt, _ = synthetic_motion(n=2500, seed=7)
    full = estimate(gyr, acc, dt=dt)
    import dcmimu.filter as fm
    monkeypatch.setattr(fm, "CHUNK", 333)
    calls = []
    chunked = estimate(gyr, acc, dt=dt, progress=lambda d, n: calls.append((d, n)))
    assert np.array_equal(full.quat, chunked.quat)
    assert calls[-1] == (2500, 2500) and len(calls) == 8


def test_row_yaw_method_agrees_with_published():
    gyr, acc, dt, _ = synthetic_motion(n=5000, seed=8)
    a = estimate(gyr, acc, dt=dt)
    b = estimate(gyr, acc, dt=dt, params=Params(yaw_method="row"))
    d = np.angle(np.exp(1j * (a.yaw - b.yaw)))
    assert np.max(np.abs(d)) < np.radians(0.5)
    assert np.array_equal(a.roll, b.roll)


def test_cpp_safeguards_differ_from_paper():
    gyr, acc, dt, _ = synthetic_motion(n=3000, seed=9)
    a = estimate(gyr, acc, dt=dt, params=Params.paper())
    b = estimate(gyr, acc, dt=dt, params=Params.cpp())
    assert not np.array_equal(a.bias_std, b.bias_std)
    assert np.all(b.bias_std[-1] > a.bias_std[-1])


def test_nan_handling_keeps_every_row():
    gyr, acc, dt, _ = synthetic_motion(n=1000, seed=10)
    gyr[[10, 11, 500]] = np.nan
    acc[[20, 21, 22]] = np.inf
    res = estimate(gyr, acc, dt=dt)
    assert len(res) == 1000 and np.isfinite(res.quat).all()
    assert list(res.skipped) == [10, 11, 500]
    assert list(res.predict_only) == [20, 21, 22]
    assert np.array_equal(res.quat[10], res.quat[9]) and np.array_equal(res.quat[11], res.quat[9])
    assert np.isnan(res.acc_ng[20]).all()
    # the time of skipped samples is carried: a sample skipped at constant rate still integrates
    n = 200
    g = np.tile([0.0, 0.0, 1.0], (n, 1))
    g[50:60] = np.nan
    r = estimate(g, np.tile([0.0, 0.0, 9.8189], (n, 1)), rate=100.0, params=Params.paper())
    assert np.unwrap(r.yaw)[-1] == pytest.approx(189 * math.atan(0.01) + math.atan(0.11), rel=1e-12)
    r = estimate(g, np.tile([0.0, 0.0, 9.8189], (n, 1)), rate=100.0)  # exact: 190 steps, 2.0 s
    assert np.unwrap(r.yaw)[-1] == pytest.approx(2.0, rel=1e-12)


def test_first_usable_accelerometer_sample_initialises():
    n = 50
    acc = np.tile([0.0, 9.8189 * np.sin(0.4), 9.8189 * np.cos(0.4)], (n, 1))
    acc[:3] = np.nan
    res = estimate(np.zeros((n, 3)), acc, rate=100.0)
    assert res.roll[3] == pytest.approx(0.4, abs=1e-9)
    assert res.roll[0] == pytest.approx(0.0, abs=1e-12)  # before that: x0


@pytest.mark.parametrize("kwargs,msg", [
    (dict(rate=0), "rate"), (dict(rate=float("nan")), "rate"), (dict(), "exactly one"),
    (dict(rate=100, dt=0.01), "exactly one"), (dict(dt=-0.01), "dt"),
    (dict(dt=np.full(9, 0.01)), "dt"), (dict(t=np.zeros(10)), "increase"),
    (dict(t=np.r_[np.arange(9.0), np.nan]), "not finite"),
])
def test_bad_timing_raises_clear_error(kwargs, msg):
    with pytest.raises(InputError, match=msg):
        estimate(np.zeros((10, 3)), np.tile([0, 0, 9.81], (10, 1)), **kwargs)


def test_bad_shapes_raise_clear_error():
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        estimate(np.zeros((10, 2)), np.zeros((10, 3)), rate=100)
    with pytest.raises(InputError, match="same number"):
        estimate(np.zeros((10, 3)), np.zeros((9, 3)), rate=100)
    with pytest.raises(InputError, match="empty"):
        estimate(np.zeros((0, 3)), np.zeros((0, 3)), rate=100)
    with pytest.raises(InputError, match="numeric"):
        estimate([["a", "b", "c"]], [[0, 0, 9.8]], rate=100)
    f = DCMIMU()
    with pytest.raises(InputError, match="3 numbers"):
        f.update([0, 0], [0, 0, 9.8], 0.01)
    with pytest.raises(InputError, match="dt"):
        f.update([0, 0, 0], [0, 0, 9.8], 0.0)
    with pytest.raises(InputError, match="dt"):
        f.update([0, 0, 0], [0, 0, 9.8], float("nan"))


def test_unit_warnings():
    n = 500
    gyr, acc, dt, _ = synthetic_motion(n=n, seed=11)
    with pytest.warns(dcmimu.UnitsWarning, match="deg/s"):
        estimate(np.degrees(gyr) * 30, acc, dt=dt)
    with pytest.warns(dcmimu.UnitsWarning, match="in g"):
        estimate(gyr, acc / 9.81, dt=dt)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate(gyr, acc, dt=dt)


def test_streaming_accepts_lists_and_other_dtypes_and_reset():
    f = DCMIMU()
    assert f.update([0, 0, 0.1], np.array([0, 0, 9.81], dtype=np.float32), 0.01) == 0
    f.update((0.0, 0.0, 0.1), [0, 0, 9.81], 0.01)
    assert f.yaw == pytest.approx(0.002, rel=1e-6)
    s = f.get_state()
    f.update([0, 0, 0.1], [0, 0, 9.81], 0.01)
    f.set_state(s)
    assert f.yaw == pytest.approx(0.002, rel=1e-6)
    f.reset()
    assert f.yaw == 0.0


def test_params_validation_and_paper():
    p = Params.paper()  # Table 1 and the MATLAB original, every option off
    assert (p.g0, p.q_dcm2, p.q_bias2, p.r_acc2, p.r_a2, p.p_dcm2_init, p.p_bias2_init) == (
        9.8189, 0.1**2, 0.0001**2, 0.5**2, 10.0**2, 1.0, 0.1**2)
    assert (p.prediction, p.yaw_method, p.joseph, p.rate_independent) == ("first_order", "published", True, False)
    assert p.q_scale2 == p.s_clamp == p.p_increment == p.p_dcm2_accel_init == 0.0
    assert p.lowpass is p.rest is p.motion_bias is p.slow_turn is p.gyr_scale is p.bias_hold is None
    assert Params() != p and Params.cpp() == p.replace(s_clamp=1e-8, p_increment=1e-10)
    for path in ("slow_turn.r_acc2", "slow_turn.bias_std", "motion_bias.memory_s"):
        with pytest.raises(ValueError, match=path.split(".")[1]):
            Params().with_values({path: -1.0})
    with pytest.raises(ValueError, match="rate"):
        Params().with_values({"slow_turn.rate": 0.0})
    with pytest.raises(ValueError, match="prediction"):
        Params(prediction="magic")
    with pytest.raises(ValueError, match="g0"):
        Params(g0=-1)
    with pytest.raises(ValueError, match="x0"):
        Params(x0=(0, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="yaw_method"):
        Params(yaw_method="magic")
    with pytest.raises(Exception):
        Params().g0 = 3  # frozen


def test_accelerometer_initialisation_sets_the_dcm_variance():
    acc = np.tile([0.0, 0.0, 9.8189], (3, 1))
    d = estimate(np.zeros((3, 3)), acc, rate=100.0, cov=True)
    p = estimate(np.zeros((3, 3)), acc, rate=100.0, cov=True, params=Params(p_dcm2_accel_init=0.0))
    # the default starts from the accuracy of one accelerometer sample (plus what one step of
    # the bias prior adds, h^2 sigma_b^2); with 0, from P0 = 1
    h2sb2 = 0.01**2 * Params().p_bias2_init
    p0 = Params().p_dcm2_accel_init
    assert np.all(np.diag(d.cov[0])[:3] <= p0 + h2sb2 + 1e-9) and np.all(np.diag(d.cov[0])[:2] >= p0 * (1 - 1e-3))
    assert np.all(np.diag(p.cov[0])[:2] > 0.5)
    assert np.abs(d.cov[0][:3, 3:]).max() <= 0.01 * Params().p_bias2_init * (1 + 1e-6)  # one prediction step: h P_bb
    lvl = estimate(np.zeros((3, 3)), acc, rate=100.0, cov=True, init="params")  # level start keeps P0
    assert np.all(np.diag(lvl.cov[0])[:2] > 0.5)


def test_coupled_update_matches_matrix_form():
    """The generated update for H = [I G] (low-pass coupled to the bias) against numpy."""
    from dcmimu._kernels import _ekf
    rng = np.random.default_rng(4)
    A = rng.normal(size=(6, 6))
    P = A @ A.T + 0.1 * np.eye(6)
    G = rng.normal(size=(3, 3))
    r = 0.3
    H = np.hstack([np.eye(3), G])
    tri = tuple(P[i, j] for i in range(6) for j in range(i, 6))
    M = _into(_ekf.cross_lp, 18, np.array(tri), *G.ravel())
    assert np.allclose(np.reshape(M, (6, 3)), P @ H.T, atol=1e-12)
    S = H @ P @ H.T + r * np.eye(3)
    E = _ekf.innov_lp(M, *G.ravel())
    assert np.allclose([E[0] + r, E[1], E[2], E[3] + r, E[4], E[5] + r], S[np.triu_indices(3)], atol=1e-12)
    Si = np.linalg.inv(S)
    K = _into(_ekf.gain_lp, 18, M, *Si[np.triu_indices(3)])
    Km = P @ H.T @ Si
    assert np.allclose(np.reshape(K, (6, 3)), Km, atol=1e-12)
    Pn = _inplace(_ekf.update_cov_lp, tri, K, M)
    Pm = (np.eye(6) - Km @ H) @ P
    assert np.allclose(Pn, Pm[np.triu_indices(6)], atol=1e-12)


def test_lowpass_sensitivity_matches_finite_differences():
    """S = dm/db of the carried low-pass m_k = (1 - k) A(w - b) m_(k-1) + k a_k, propagated as the
    kernel does (S- = A S - [n]x, then S (1 - k)), against finite differences in b."""
    from dcmimu._kernels import dcm as K
    rng = np.random.default_rng(5)
    n, h, k = 400, 0.005, 0.01
    gyr = np.cumsum(rng.normal(scale=0.2, size=(n, 3)), axis=0)  # a smooth random rate, rad/s
    acc = 9.81 * np.array([0.1, -0.2, 0.97]) + rng.normal(scale=0.5, size=(n, 3))
    b = np.array([0.05, -0.02, 0.08])

    def lowpass(bias, with_s=False):
        m = acc[0].copy()
        st = np.zeros(K.ST_LEN)
        for i in range(1, n):
            A = K.rotation(*(gyr[i] - bias), h)
            mp = np.reshape(A, (3, 3)) @ m
            if with_s:  # the derivative of the turn is -h [m_mid]x
                K._turn_sensitivity(st, A, *(0.5 * h * (m + mp)))
                st[K.I_SLP:K.I_SLP + 9] *= 1.0 - k
            m = (1 - k) * mp + k * acc[i]
        return m, st[K.I_SLP:K.I_SLP + 9].reshape(3, 3)

    _, S = lowpass(b, with_s=True)
    eps = 1e-6
    Sd = np.column_stack([(lowpass(b + eps * e)[0] - lowpass(b - eps * e)[0]) / (2 * eps) for e in np.eye(3)])
    assert np.abs(S).max() > 1.0  # not trivially small
    # first order in the rotation per step (as the Jacobian of c): |w| h reaches 0.03 rad here
    assert np.abs(S - Sd).max() < 0.01 * np.abs(Sd).max()


@pytest.mark.parametrize("seed", [3, 4])
def test_coupled_lowpass_learns_a_large_bias_in_motion(seed):
    """Started in motion with +5/-4/+6 deg/s of bias and a prior wide enough for it (20 deg/s,
    no hold): the coupled low-pass reaches a much smaller tilt error than the same filter
    without the coupling, and learns the bias. The default (3 deg/s prior, hold) learns it too,
    to 0.4 deg/s (the hold opens while the accelerometer follows gravity, which took the
    inclination here from 2.6-2.7 to 2.0-2.1 deg and the z bias's last error on seed 4 from
    0.21 to 0.34 deg/s)."""
    from dcmimu.experiments.metrics import rmse
    from dcmimu.simulate import simulate
    bias = np.radians([5.0, -4.0, 6.0])
    s = simulate(60, 200.0, motion="mixed", seed=seed, rest_s=0.0, gyr_bias=bias)
    wide = Params(p_bias2_init=np.radians(20.0) ** 2, bias_hold=None, slow_innovation=None)
    on = estimate(s.gyr, s.acc, t=s.t, params=wide)
    off = estimate(s.gyr, s.acc, t=s.t, params=wide.with_values({"lowpass.bias_coupling": False}))
    e_on = rmse(on.quat, s.quat, s.movement).inclination
    e_off = rmse(off.quat, s.quat, s.movement).inclination
    assert e_on < 0.8 and e_on < 0.6 * e_off
    assert np.max(np.abs(on.bias[-1] - bias)) < np.radians(0.1)
    default = estimate(s.gyr, s.acc, t=s.t)
    assert np.max(np.abs(default.bias[-1] - bias)) < np.radians(0.4)
    assert rmse(default.quat, s.quat, s.movement).inclination < 2.3


def test_bias_variance_rises_when_motion_resumes():
    """After a detected rest, the first step in motion adds motion_bias.std^2 to each bias variance."""
    p = Params()
    f = DCMIMU(p)
    acc = np.array([0.0, 0.0, p.g0])
    still = np.radians([0.3, -0.2, 0.1])
    for _ in range(500):  # 5 s at 100 Hz: rest is detected after 1.5 s
        f.update(still, acc, 0.01)
    assert f.get_state().raw[dcmimu._kernels.dcm.I_REST] == 1.0
    before = np.diag(f.cov)[3:6].copy()
    f.update(still + np.radians([40.0, 0.0, 0.0]), acc + [0.0, 2.0, 0.0], 0.01)  # a jolt: rest ends
    assert f.get_state().raw[dcmimu._kernels.dcm.I_REST] == 0.0
    grow = np.diag(f.cov)[3:6] - before
    q = 0.01 * p.q_bias2  # the step's own process noise
    assert np.allclose(grow, p.motion_bias.std**2 + q, rtol=0.05)
    g = DCMIMU(p.replace(motion_bias=None))
    for _ in range(500):
        g.update(still, acc, 0.01)
    b0 = np.diag(g.cov)[3:6].copy()
    g.update(still + np.radians([40.0, 0.0, 0.0]), acc + [0.0, 2.0, 0.0], 0.01)
    assert np.all(np.diag(g.cov)[3:6] - b0 < 0.1 * p.motion_bias.std**2)


def _rest_motion_rest_motion(rate=100.0, offset=(0.08, -0.06, 0.05), seed=0):
    """Rest 8 s, motion 40 s, rest 8 s, motion 40 s: rotations about every axis (no translation).
    The gyroscope reads the rate plus a rest bias, plus ``offset`` (deg/s) while it moves."""
    from dcmimu.orientation import dcm_from_quat, quat_from_rotvec, quat_mul

    rng = np.random.default_rng(seed)
    h = 1.0 / rate
    seg = [(8.0, False), (40.0, True), (8.0, False), (40.0, True)]
    w, moving = [], []
    for dur, mov in seg:
        n = int(dur * rate)
        t = np.arange(n) * h
        if mov:
            env = np.sin(np.pi * t / dur) ** 2  # starts and ends at rest
            f = rng.uniform(0.1, 0.5, (3, 3))
            ph = rng.uniform(0, 2 * np.pi, (3, 3))
            r = np.radians(60.0) * env[:, None] * np.sum(np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]), axis=2) / 3
        else:
            r = np.zeros((n, 3))
        w.append(r)
        moving.append(np.full(n, mov))
    w = np.vstack(w)
    moving = np.concatenate(moving)
    q = np.empty((len(w), 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, len(w)):
        q[k] = quat_mul(q[k - 1], quat_from_rotvec(w[k] * h))
    up = dcm_from_quat(q)  # the vertical in the sensor frame
    g0 = Params().g0
    rest_bias = np.radians([0.3, -0.2, 0.25])
    gyr = w + rest_bias + np.radians(offset) * moving[:, None] + rng.normal(0, np.radians(0.05), w.shape)
    acc = g0 * up + rng.normal(0, 0.02, w.shape)
    return gyr, acc, rate, up, moving, rest_bias


def test_motion_bias_memory_starts_the_next_motion_from_the_learnt_offset():
    """After a break, the bias in motion starts from the rest bias plus the offset learnt before."""
    gyr, acc, rate, up, moving, rest_bias = _rest_motion_rest_motion()
    offset = np.radians([0.08, -0.06, 0.05])
    second = np.flatnonzero(moving)[int(40 * rate)]  # first sample of the second motion
    on = estimate(gyr, acc, rate=rate)
    off = estimate(gyr, acc, rate=rate, params=Params().with_values({"motion_bias.memory_s": 0.0}))
    # the motion is detected a little late (it starts slowly): there the bias std jumps up
    # (motion_bias.std^2 added to the variance; detected as that jump, since the variance along
    # the vertical is not back down after the break: rest.vertical_s of its 8 s measure it)
    jump = np.diff(on.bias_std[second - 1:, 0] ** 2) > 0.5 * Params().motion_bias.std ** 2
    resumed = second + int(np.argmax(jump))
    assert 0 < resumed - second < 2 * rate
    # as motion resumes: memory near rest + offset, without it near the rest bias
    err_on = np.abs(on.bias[resumed + 1] - (rest_bias + offset))
    err_off = np.abs(off.bias[resumed + 1] - (rest_bias + offset))
    # (the offset about the axis that is vertical at rest, z, is learnt least: it moves tilt
    # least; across it the memory more than halves the error: measured 0.26 of it)
    assert np.linalg.norm(err_on[:2]) < 0.5 * np.linalg.norm(err_off[:2]), np.degrees([err_on, err_off])
    assert err_on[2] < err_off[2], np.degrees([err_on, err_off])
    # (x and y: about the vertical the break measures the bias for its last 0.6 s only, past
    # rest.vertical_s, so part of the offset learnt in motion is still there without memory;
    # across it the break takes back 55-60 % of the offset: 0.6 before rest.drift_noise, when
    # the drift test's own noise broke the break in two and the motion-bias variance added at
    # that break made the rest after it learn faster)
    assert np.all(err_off[:2] > 0.5 * np.abs(offset[:2])), np.degrees(err_off)
    # the first motion is the same with and without memory (nothing learnt yet)
    np.testing.assert_allclose(on.bias[:second - 1], off.bias[:second - 1], atol=1e-12)
    # and the tilt over the first 10 s of the second motion is better for it
    sl = slice(second, second + int(10 * rate))
    tilt = lambda r: np.sqrt(np.mean(np.arccos(np.clip(np.sum(r.dcm[sl] * up[sl], 1), -1, 1)) ** 2))
    assert tilt(on) < tilt(off)


def test_motion_bias_memory_needs_a_long_enough_motion():
    """A motion shorter than motion_bias.memory_s teaches no offset: the next motion starts from rest."""
    gyr, acc, rate, up, moving, rest_bias = _rest_motion_rest_motion()
    second = np.flatnonzero(moving)[int(40 * rate)]
    short = estimate(gyr, acc, rate=rate, params=Params().with_values({"motion_bias.memory_s": 60.0}))
    off = estimate(gyr, acc, rate=rate, params=Params().with_values({"motion_bias.memory_s": 0.0}))
    np.testing.assert_allclose(short.bias, off.bias, atol=1e-12)
    assert second > 0



def test_motion_bias_memory_clips_an_implausible_offset():
    """An offset beyond 3 motion_bias.std (here 2 deg/s in motion) is kept only up to that
    (memory_follow off: the whole offset, however far the accelerometer followed gravity)."""
    offset = (2.0, -2.0, 0.05)
    gyr, acc, rate, up, moving, rest_bias = _rest_motion_rest_motion(offset=offset)
    f = DCMIMU(Params().with_values({"motion_bias.memory_follow": False}))
    lim = 3.0 * Params().motion_bias.std
    learnt = None
    for k in range(len(gyr)):
        f.update(gyr[k], acc[k], 1.0 / rate)
        raw = f.get_state().raw
        if learnt is None and raw[dcmimu._kernels.dcm.I_DVALID] == 1.0:
            learnt = raw[dcmimu._kernels.dcm.I_DOFF:dcmimu._kernels.dcm.I_DOFF + 3].copy()
    assert learnt is not None
    np.testing.assert_allclose(np.abs(learnt[:2]), lim, rtol=1e-12)
    assert abs(learnt[2]) < lim

def test_prediction_record_includes_what_motion_resuming_adds():
    """The smoother's recorded x- and P- carry the bias variance and offset added as motion
    resumes (they are part of the prediction, not information from a measurement)."""
    from dcmimu._kernels import dcm as K

    gyr, acc, rate, up, moving, rest_bias = _rest_motion_rest_motion()
    for scale_std in (0.005, 0.0):
        p = Params(gyr_scale=GyrScale(std=scale_std) if scale_std > 0 else None)
        f = DCMIMU(p)
        f._cfg[K.C_RECORD] = 1.0  # record predictions, as the smoother does
        seen = shifted = 0
        for k in range(len(gyr)):
            was_rest = f.get_state().raw[K.I_REST]
            f.update(gyr[k], acc[k], 1.0 / rate)
            raw = f.get_state().raw
            if was_rest == 1.0 and raw[K.I_REST] == 0.0:
                seen += 1
                n = 9 if scale_std > 0 else 6
                # the record holds x- (n), then the upper triangle of P-
                rec_b = raw[K.I_REC + K.I_B:K.I_REC + K.I_B + 3]
                rec_var = raw[K.I_REC + n + np.array([K.tri(i, i, n) for i in range(3, 6)])]
                # the recorded bias variance already holds motion_bias.std^2 (it is far larger
                # than what a single step's update can remove)
                assert np.all(rec_var > p.motion_bias.std ** 2)
                # the recorded bias is the rest bias, plus the offset once one has been learnt
                # (not after a mere flicker of rest)
                rest_b = raw[K.I_BSTART:K.I_BSTART + 3]
                if np.allclose(rec_b, rest_b + raw[K.I_DOFF:K.I_DOFF + 3], rtol=0, atol=1e-15):
                    shifted += raw[K.I_DVALID] == 1.0
                else:
                    np.testing.assert_allclose(rec_b, rest_b, rtol=0, atol=1e-15)
        assert seen >= 2 and shifted >= 1


# ---- gyroscope scale-error states (Params.gyr_scale: x = (c, b, k), rate (1 - k)(g - b))

def _into(fn, size, *args):
    """Call a generated function that writes its result into an output array (the last argument)."""
    out = np.empty(size)
    fn(*args, out)
    return out


def _inplace(fn, tri, *args):
    """Call a generated function that updates the covariance triangle in place; return it."""
    P = np.array(tri, dtype=float)
    fn(P, *args)
    return P


def _tri9(P):
    return tuple(P[i, j] for i in range(9) for j in range(i, 9))


def _full9(tri):
    M = np.zeros((9, 9))
    M[np.triu_indices(9)] = tri
    return M + np.triu(M, 1).T


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_nine_state_algebra_matches_matrix_form():
    """The generated 9-state prediction, updates and projection against plain numpy."""
    from dcmimu._kernels import _ekf
    rng = np.random.default_rng(11)
    X = rng.normal(size=(9, 9))
    P = X @ X.T + 0.1 * np.eye(9)
    tri = _tri9(P)
    A = rng.normal(size=(3, 3))
    s, u = rng.normal(size=3), rng.normal(size=3)
    qd, qb, qk = 0.3, 0.02, 0.001
    F = np.eye(9)
    F[:3, :3] = A
    F[:3, 3:6] = -_skew(s)
    F[:3, 6:] = -_skew(s) @ np.diag(u)
    expect = F @ P @ F.T + np.diag([qd] * 3 + [qb] * 3 + [qk] * 3)
    got = _inplace(_ekf.predict_cov9, tri, *A.ravel(), *s, *u, qd, qb, qk)
    assert np.allclose(_full9(got), expect, atol=1e-12 * np.abs(expect).max())
    # accelerometer update with H = [I G Gk]
    G, Gk, r = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), 0.4
    H = np.hstack([np.eye(3), G, Gk])
    M = _into(_ekf.cross9, 27, np.array(tri), *G.ravel(), *Gk.ravel())
    assert np.allclose(np.reshape(M, (9, 3)), P @ H.T, atol=1e-12)
    S = H @ P @ H.T + r * np.eye(3)
    E = _ekf.innov9(M, *G.ravel(), *Gk.ravel())
    assert np.allclose(np.array(E) + r * np.array([1, 0, 0, 1, 0, 1]), S[np.triu_indices(3)], atol=1e-10)
    Si = np.linalg.inv(S)
    K = _into(_ekf.gain9, 27, M, *Si[np.triu_indices(3)])
    Km = P @ H.T @ Si
    assert np.allclose(np.reshape(K, (9, 3)), Km, atol=1e-12)
    assert np.allclose(_full9(_inplace(_ekf.update_cov9, tri, K, M)), (np.eye(9) - Km @ H) @ P, atol=1e-10)
    # zero-rate update of the bias, H = [0 I 0]
    Hb = np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))])
    Sb = np.linalg.inv(Hb @ P @ Hb.T + r * np.eye(3))
    Kb = _into(_ekf.gain_bias9, 27, np.array(tri), *Sb[np.triu_indices(3)])
    Kbm = P @ Hb.T @ Sb
    assert np.allclose(np.reshape(Kb, (9, 3)), Kbm, atol=1e-12)
    assert np.allclose(_full9(_inplace(_ekf.update_cov_bias9, tri, Kb)), (np.eye(9) - Kbm @ Hb) @ P, atol=1e-10)
    # projection onto |c| = 1
    c = rng.normal(size=3)
    L = np.linalg.norm(c)
    uu = c / L
    J = np.eye(9)
    J[:3, :3] = (np.eye(3) - np.outer(uu, uu)) / L
    assert np.allclose(_full9(_inplace(_ekf.project_cov9, tri, *uu, L)), J @ P @ J.T, atol=1e-12)


def test_scale_jacobian_matches_finite_differences():
    """One predict-only step of the 9-state filter: P- = J F P F^T J^T with F from finite
    differences of the exact step c- = exp(-[w]x h) c, w = (1 - k)(g - b)."""
    from dcmimu._kernels import dcm as K
    rng = np.random.default_rng(12)
    c = rng.normal(size=3)
    c /= np.linalg.norm(c)
    b = rng.normal(scale=0.05, size=3)
    k = rng.normal(scale=0.01, size=3)
    g = rng.normal(size=3) * 3.0
    h = 0.005

    def f(x):
        v = (1.0 - x[6:]) * (g - x[3:6])
        return np.concatenate([np.reshape(K.rotation(*v, h), (3, 3)) @ x[:3], x[3:]])

    x = np.concatenate([c, b, k])
    eps = 1e-6
    Fd = np.column_stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(9)])
    X = rng.normal(size=(9, 9))
    P0 = X @ X.T * 1e-3
    p = Params(q_dcm2=1e-30, q_bias2=1e-30, q_scale2=0.0, lowpass=None, start=None, rest=None, motion_bias=None)
    filt = DCMIMU(p, init="params")
    filt.set_state(dcmimu.FilterState(x=x, P=P0, yaw=0.0, raw=filt.get_state().raw))
    filt.update(g, np.full(3, np.nan), h)
    cc = f(x)[:3]
    J = np.eye(9)
    J[:3, :3] -= np.outer(cc, cc)
    expect = J @ (Fd @ P0 @ Fd.T) @ J.T
    got = filt.cov
    # the bias and scale blocks of F are first order in h about the middle of the step
    assert np.allclose(got, expect, rtol=1e-3, atol=1e-3 * np.abs(expect).max())
    assert np.array_equal(filt.get_state().P, got) and got.shape == (9, 9)  # one covariance of all nine states
    assert np.allclose(filt.dcm, cc, atol=1e-12)


def test_tiny_scale_prior_reproduces_the_six_state_filter():
    """With a negligible prior the scale states stay at 0 and the 9-state algebra gives the
    six-state filter's results (an independent path through the kernel)."""
    gyr, acc, dt, _ = synthetic_motion(n=4000, seed=8, bias=(0.02, -0.01, 0.03))
    six = estimate(gyr, acc, dt=dt, params=Params(gyr_scale=None), cov=True)
    nine = estimate(gyr, acc, dt=dt, params=Params(gyr_scale=GyrScale(std=1e-9)), cov=True)
    assert six.gyr_scale is None and np.abs(nine.gyr_scale).max() < 1e-12
    assert np.abs(nine.dcm - six.dcm).max() < 1e-9 and np.abs(nine.bias - six.bias).max() < 1e-9
    assert nine.cov.shape[1:] == (9, 9) and six.cov.shape[1:] == (6, 6)
    assert np.abs(nine.cov[:, :6, :6] - six.cov).max() < 1e-9 * np.abs(six.cov).max()


def test_scale_errors_are_learnt_in_motion():
    """A gyroscope that reads +1.5 / -1 / +1.2 % off: the scale states learn it and the tilt
    error falls well below the six-state filter's; the 9-state P stays symmetric PSD."""
    from dcmimu._kernels import dcm as K
    scale = np.array([0.015, -0.010, 0.012])
    g0, a, dt, cs = synthetic_motion(n=24000, seed=2, noise_gyr=0.0)
    rng = np.random.default_rng(2)
    gyr = g0 * (1.0 + scale) + np.array([0.01, -0.02, 0.015]) + 0.002 * rng.standard_normal(g0.shape)
    p = Params(gyr_scale=GyrScale(std=0.02))
    f = DCMIMU(p)
    err = np.empty(len(dt))
    for i in range(len(dt)):
        f.update(gyr[i], a[i], dt[i])
        err[i] = np.arccos(min(1.0, abs(f.dcm @ cs[i])))
        if i % 4000 == 3999:
            P9 = f.cov
            assert np.linalg.eigvalsh(P9).min() > -1e-15
    k = f.gyr_scale
    assert np.all(np.abs(k - scale) < 0.3 * np.abs(scale)), k
    six = estimate(gyr, a, dt=dt, params=Params(gyr_scale=None))
    e6 = np.arccos(np.minimum(1.0, np.abs(np.sum(six.dcm * cs, axis=1))))
    late = slice(len(dt) // 2, None)
    assert np.sqrt(np.mean(err[late] ** 2)) < 0.5 * np.sqrt(np.mean(e6[late] ** 2))
    batch = estimate(gyr, a, dt=dt, params=p)
    assert np.array_equal(batch.gyr_scale, k)  # streaming = batch


# ---- the accelerometer variance that falls with the rate (Params.slow_turn)

def _tilt_decay(params: Params, rate_rad_s: float, n: int = 100) -> float:
    """Tilt error (rad) left after n steps at 100 Hz of a steady turn about the vertical,
    started 5 degrees off (and its variance (5 deg)^2), rest detection off (the accelerometer
    sees gravity alone)."""
    tilt = math.radians(5.0)
    p = params.replace(x0=(math.sin(tilt), 0.0, math.cos(tilt), 0.0, 0.0, 0.0), rest=None,
                       motion_bias=None, p_dcm2_init=tilt ** 2)
    gyr = np.tile([0.0, 0.0, rate_rad_s], (n, 1))
    acc = np.tile([0.0, 0.0, p.g0], (n, 1))
    r = estimate(gyr, acc, rate=100.0, params=p, init="params")
    return float(np.arccos(np.clip(r.dcm[-1, 2], -1.0, 1.0)))


@pytest.mark.parametrize("scale_std", [0.005, 0.0])
def test_still_variance_slows_corrections_only_when_turning_slowly(scale_std):
    known = Params(gyr_scale=GyrScale(std=scale_std) if scale_std > 0 else None, p_bias2_init=math.radians(0.05) ** 2, q_bias2=0.0)
    flat = known.replace(slow_turn=None)
    # turning slowly: the extra variance (0.25 on top of 0.06) slows the correction down
    assert _tilt_decay(known, 0.05) > 2.0 * _tilt_decay(flat, 0.05)
    # turning at 20 rad/s (13 x slow_turn.rate) it has fallen to 1/180: the same correction
    fast, fast_flat = _tilt_decay(known, 20.0), _tilt_decay(flat, 20.0)
    assert abs(fast - fast_flat) < 0.05 * fast_flat


def test_still_variance_fades_while_the_bias_is_unknown():
    """With the bias uncertain by 20 deg/s (cold start) the extra variance is faded out: the
    correction is as fast as without it; not faded (slow_turn.bias_std = 0) it is slower."""
    cold = Params(p_bias2_init=math.radians(20.0) ** 2, bias_hold=None, slow_innovation=None)
    flat = _tilt_decay(cold.replace(slow_turn=None), 0.05, n=400)
    assert abs(_tilt_decay(cold, 0.05, n=400) - flat) < 0.05 * flat
    assert _tilt_decay(cold.with_values({"slow_turn.bias_std": 0.0}), 0.05, n=400) > 2.0 * flat


@pytest.mark.parametrize("params", [Params(), Params.paper(), Params(gyr_scale=None)])
def test_a_recording_in_parts_equals_it_in_one_call(params):
    """estimate(..., state=res.state) goes on exactly where the previous part stopped: the
    parts together are bit for bit the whole (with timestamps, the first period of a part comes
    from the previous part's last timestamp)."""
    from dcmimu.simulate import simulate

    s = simulate(40, 200.0, seed=3, jitter=0.2)
    cuts = [(0, 3000), (3000, 3001), (3001, 6000), (6000, len(s.t))]
    dt = np.concatenate(([np.median(np.diff(s.t[:3000]))], np.diff(s.t)))
    whole = estimate(s.gyr, s.acc, dt=dt, params=params)
    parts, state = [], None
    for a, b in cuts:
        r = estimate(s.gyr[a:b], s.acc[a:b], t=s.t[a:b], params=params, state=state)
        state = r.state
        parts.append(r)
    for name in ("quat", "bias", "bias_std", "yaw", "status"):
        assert np.array_equal(np.concatenate([getattr(r, name) for r in parts]), getattr(whole, name)), name
    assert parts[-1].state.t_last == s.t[-1]
    # the streaming filter takes the same state, and the batch one the streaming filter's
    f = DCMIMU(params)
    f.set_state(parts[1].state)
    for k in range(3001, 6000):
        f.update(s.gyr[k], s.acc[k], dt[k])
    assert np.allclose(f.quat, parts[2].quat[-1], atol=1e-12)
    with pytest.raises(InputError, match="go on after"):
        estimate(s.gyr[:10], s.acc[:10], t=s.t[:10], params=params, state=parts[-1].state)
    with pytest.raises(InputError, match="FilterState"):
        estimate(s.gyr[:10], s.acc[:10], rate=200.0, state="yesterday")


def test_params_files_round_trip_and_old_layouts_load(tmp_path):
    """Params.save/load own the file format; a plain object of fields and {"params": {...}}
    (older files) still load; a newer version or another kind of file is refused."""
    import json

    p = Params(q_dcm2=2e-5, bias_hold=BiasHold(fraction=0.5))
    f = tmp_path / "p.json"
    p.save(f, fitted=["q_dcm2"])
    doc = json.loads(f.read_text())
    assert doc["format"] == "dcmimu-params" and doc["version"] == 2 and doc["fitted"] == ["q_dcm2"]
    assert Params.load(f) == p
    assert doc["params"]["bias_hold"]["fraction"] == 0.5 and Params.from_dict(Params.paper().to_dict()) == Params.paper()
    # the published filter written before gyr_jump and gap_s existed is still the published filter
    before = {k: v for k, v in Params.paper().to_dict().items() if k not in ("gyr_jump", "gap_s")}
    assert Params.from_dict(before) == Params.paper()
    assert Params.from_dict({"q_dcm2": 2e-5}).gap_s == Params().gap_s  # a partial file: the defaults
    # a version-1 file (flat fields, written by dcmimu before the option groups)
    v1 = pathlib.Path(__file__).parent / "data" / "params_v1.json"
    # (it spells out the accelerometer threshold, the scale prior and the motion-bias std of its
    # time; fields it lacks take today's defaults)
    assert Params.load(v1) == Params().with_values({"bias_hold.fraction": 0.5, "bias_hold.follow_s": 5.0,
                                                    "rest.acc_thresh": 0.2, "gyr_scale.std": 0.005,
                                                    "motion_bias.std": math.radians(0.3)})
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"acc_lowpass_s": 0.0, "rest_gyr_thresh": 0.0, "gyr_scale_std": 0.0, "rest_gate": 3.0}))
    assert Params.load(old) == Params(lowpass=None, start=None, rest=None, motion_bias=None, gyr_scale=None)
    old.write_text(json.dumps({"rest_gate": 3.0, "bias_hold": 0.0}))
    assert Params.load(old) == Params(rest=Params().rest.replace(gate=3.0), bias_hold=None, slow_innovation=None)
    with pytest.raises(InputError, match="now rest.gate"):  # the flat name says where it went
        Params().replace(rest_gate=3.0)
    with pytest.raises(InputError, match=r"now lowpass.tau_s: Params\(lowpass=LowPass\(tau_s"):
        Params(acc_lowpass_s=1.0)
    on = Params.paper().with_values({"lowpass.tau_s": 1.0})  # a group that is off is switched on
    assert on.lowpass == Params().lowpass.replace(tau_s=1.0) and on.rest is None
    with pytest.raises(InputError, match="off"):
        Params.paper().value("rest.gate")
    old.write_text(json.dumps({"q_dcm2": 2e-5}))
    assert Params.load(old) == Params(q_dcm2=2e-5)
    old.write_text(json.dumps({"params": {"r_acc2": 0.1}, "trials": []}))
    assert Params.load(old) == Params(r_acc2=0.1)
    for text, msg in (('{"format": "dcmimu-params", "version": 9, "params": {}}', "newer"),
                      ('{"format": "dcmimu-calibration"}', "not dcmimu parameters"),
                      ('{"warp": 1}', "unknown parameter"), ("[1, 2]", "object"), ("{", "not valid JSON"),
                      ('{"rest": {"gait": 1}}', "unknown field"), ('{"rest": 3}', "object of its fields"),
                      ('{"rest": null}', "motion_bias needs rest")):
        old.write_text(text)
        with pytest.raises(InputError, match=msg):
            Params.load(old)


def _steady_turn(rate_deg_s, n=4000, rate=100.0, before_s=0.0):
    """A level sensor turning steadily about z (after ``before_s`` of stillness): the
    accelerometer never changes, so only the rest gate tells the turn from a bias."""
    k0 = int(before_s * rate)
    gyr = np.zeros((n, 3))
    gyr[k0:, 2] = np.radians(rate_deg_s)
    acc = np.tile([0.0, 0.0, 9.8189], (n, 1))
    return gyr, acc, rate


def test_rest_gate_bias_max_keeps_a_cold_start_from_taking_a_turn_for_a_bias():
    """With a wide prior (20 deg/s) the gate alone would accept a steady 30 deg/s as a bias
    (4 sigma = 80 deg/s); capping the sigma at 6 deg/s (24 deg/s) keeps it a turn."""
    gyr, acc, rate = _steady_turn(30.0)
    wide = Params(p_bias2_init=np.radians(20.0) ** 2)
    capped = estimate(gyr, acc, rate=rate, params=wide)
    uncapped = estimate(gyr, acc, rate=rate, params=wide.with_values({"rest.gate_bias_max": 0.0}))
    assert np.degrees(abs(capped.bias[-1, 2])) < 3.0
    assert np.degrees(abs(uncapped.bias[-1, 2])) > 25.0


def test_rest_rate_tol_is_the_rate_the_gate_forgives_once_the_bias_is_known():
    """After 20 s still (the bias known to a small sigma), a steady 3 deg/s turn is a turn with
    the 0.5 deg/s tolerance (gate 4 x 0.5 = 2 deg/s), but taken for a bias with 2 deg/s."""
    gyr, acc, rate = _steady_turn(3.0, n=6000, before_s=20.0)
    tight = estimate(gyr, acc, rate=rate)
    loose = estimate(gyr, acc, rate=rate, params=Params().with_values({"rest.rate_tol": np.radians(2.0)}))
    assert np.degrees(abs(tight.bias[-1, 2])) < 0.5
    assert np.degrees(abs(loose.bias[-1, 2])) > 2.5


def test_q_gyr_scale2_lets_the_scale_errors_wander():
    """Still, nothing informs the scale errors: their variance stays at the prior without a
    random walk and grows by gyr_scale.q2 per second with one."""
    gyr, acc, rate = _steady_turn(0.0, n=3000)
    fixed = estimate(gyr, acc, rate=rate, cov=True)
    walk = estimate(gyr, acc, rate=rate, cov=True, params=Params().with_values({"gyr_scale.q2": 1e-6}))
    v0 = Params().gyr_scale.std ** 2
    assert np.allclose(np.diagonal(fixed.cov[-1])[6:], v0, rtol=1e-6)
    grown = np.diagonal(walk.cov[-1])[6:] - v0
    assert np.allclose(grown, 1e-6 * 30.0, rtol=0.05)


def test_every_field_states_its_paper_value():
    """Params.paper() is built from PAPER, which names every field: a plain field added without
    saying what the published filter does with it fails here; every option group is off
    (and the golden test then checks that paper() is still the published filter)."""
    import dataclasses

    from dcmimu import params as P

    assert set(P.PAPER) == {f.name for f in dataclasses.fields(Params)}
    p = Params.paper()
    for k, v in P.PAPER.items():
        assert getattr(p, k) == v, k
    assert all(getattr(p, name) is None for name in P.GROUPS)
    assert all(getattr(Params(), name) is not None for name in P.GROUPS)


def test_a_still_start_with_a_wild_first_sample_is_found_still():
    """Still from the first sample, whose gyroscope reads 4 deg/s off (a reading taken as the
    sensor powers up; then white noise of 0.3 deg/s). The rest detection's low-passes are
    means of the samples so far until their time constant is filled, so that sample weighs
    1/n and the rest is found after rest.min_s (1.5 s): the z bias, about the vertical, is
    measured then. Begun as that sample instead (mutation: the deviations from them then
    stayed above rest.gyr_thresh for 0.2 s), the start counted as motion, and after motion
    the first rest.vertical_s (8 s) of a rest say nothing about the vertical: the z bias was
    still unknown (3 deg/s, 0.4 deg/s off) at 9 s; measured 0.75 deg/s at 2 s, 0.30 at 5 s."""
    rate, n = 100.0, 1000
    rng = np.random.default_rng(4)
    bias = np.radians([0.5, -0.3, 0.4])
    gyr = bias + np.radians(0.3) * rng.standard_normal((n, 3))
    gyr[0, 0] += np.radians(4.0)
    acc = np.array([0.0, 0.0, 9.8189]) + 0.02 * rng.standard_normal((n, 3))
    r = estimate(gyr, acc, rate=rate)
    sd = np.degrees(r.bias_std)
    assert sd[140, 2] > 2.9 and sd[200, 2] < 1.0 and sd[500, 2] < 0.5  # rest from 1.5 s on (0.75, 0.30)
    assert np.degrees(abs(r.bias[500, 2] - bias[2])) < 0.1              # the vertical measured with it


def test_a_still_start_that_tilts_slowly_is_a_weaker_rest():
    """The sensor is held "still" but tilts at 1.5 deg/s about x for its first 3 s, then rests
    (a phone in a hand as a log begins). The drift test acts from one rest.lowpass_s on, and a
    tilt slower than rest.start_tilt keeps the still period as a rest whose zero-rate update
    takes the tilt rate as its error: the x bias is off by at most 0.41 deg/s in the first 5 s
    (measured), within its stated standard deviation. Without it (start_tilt 0, the mechanism
    removed: the reference set until 1.5 s = rest.min_s) the start is a quiet rest at 1.5 s,
    and the tilt rate is taken for bias: 1.4 deg/s off with a stated 0.5 until a later rest."""
    from dcmimu.simulate.trajectories import truth_from_euler

    rate = 100.0
    t = np.arange(1200) / rate
    euler = np.column_stack((np.radians(1.5) * np.minimum(t, 3.0), np.zeros_like(t), np.zeros_like(t)))
    tr = truth_from_euler(t, euler, np.zeros((t.size, 3)), np.ones(t.size, bool), np.full(t.size, 25.0), 9.8189)
    rng = np.random.default_rng(7)
    bias = np.radians([0.2, -0.1, 0.15])
    gyr = tr.rate + bias + np.radians(0.05) * rng.standard_normal((t.size, 3))
    acc = tr.f_body + 0.01 * rng.standard_normal((t.size, 3))
    early = slice(150, 500)
    for params, weak in ((Params(), True), (Params().with_values({"rest.start_tilt": 0.0}), False)):
        r = estimate(gyr, acc, rate=rate, params=params)
        err = np.abs(np.degrees(r.bias[:, 0] - bias[0]))
        sd = np.degrees(r.bias_std[:, 0])
        if weak:
            assert err[early].max() < 0.6 and (err[early] < sd[early]).all()
        else:
            assert err[250] > 1.0 and err[250] > 2.0 * sd[250]
        assert err[1100] < 0.1  # the rest after the tilt measures it either way


def _vibrating_then_still(rate=100.0, n=1200, vib_s=3.0, turn_deg_s=0.0, turn_at_s=None):
    """Level and still; a 15 Hz angular vibration of 4 deg/s for the first ``vib_s`` (a phone's
    vibrator, motors run up); optionally a steady turn about the vertical from ``turn_at_s``."""
    rng = np.random.default_rng(5)
    t = np.arange(n) / rate
    bias = np.radians([0.3, -0.2, 0.5])
    gyr = bias + np.radians(0.1) * rng.standard_normal((n, 3))
    vib = (t < vib_s) * np.radians(4.0) * np.sin(2 * np.pi * 15.0 * t)
    gyr[:, 0] += vib
    gyr[:, 1] -= vib
    if turn_at_s is not None:
        gyr[t >= turn_at_s, 2] += np.radians(turn_deg_s)
    acc = np.array([0.0, 0.0, 9.8189]) + 0.02 * rng.standard_normal((n, 3))
    return gyr, acc, rate, bias


def test_vibration_alone_is_not_motion_for_the_vertical_bias():
    """Vibration puts the gyroscope's deviations above rest.gyr_thresh, so those samples are
    not still; but the low-passed rate stays where it was (GLP and the slower GSLOW agree), so
    no turn can have begun and the still period after it measures the bias about the vertical
    at once (measured 0.25 deg/s sd at 6 s, 0.03 deg/s off). Counted as motion (mutation: any
    sample not still), the first rest.vertical_s (8 s) of that rest said nothing about it."""
    gyr, acc, rate, bias = _vibrating_then_still()
    r = estimate(gyr, acc, rate=rate)
    assert np.degrees(r.bias_std[600, 2]) < 0.5
    assert np.degrees(abs(r.bias[600, 2] - bias[2])) < 0.1


def test_a_turn_begun_in_a_still_start_is_still_motion():
    """The other side: still, then from 1 s on (before a rest has measured the bias, so the gate
    is wide) a steady 5 deg/s turn about the vertical, which the accelerometer cannot see. The
    low-passed rate moves away from the slower one, so the sensor has moved and the turn is
    not taken for a bias about the vertical during rest.vertical_s."""
    gyr, acc, rate, bias = _vibrating_then_still(vib_s=0.0, turn_deg_s=5.0, turn_at_s=1.0, n=900)
    r = estimate(gyr, acc, rate=rate)
    assert np.degrees(abs(r.bias[-1, 2] - bias[2])) < 1.0
