import numpy as np
import pytest

from dcmimu import Params, estimate
from dcmimu._kernels import dcm as K
from dcmimu._kernels import smoother as _sm
from dcmimu.experiments.metrics import rmse
from dcmimu.errors import InputError
from dcmimu.filter import _config, _initial_state, _reversed, fuse_two, prepare_inputs
from dcmimu.simulate import simulate


@pytest.fixture(scope="module")
def sim():
    return simulate(60, 100, motion="mixed", seed=7, max_acc=3.0, gyr_bias=np.radians([1.0, -0.5, 0.8]))


@pytest.mark.parametrize("method", ["two-filter", "rts"])
def test_smoother_beats_filter_on_simulated_motion(sim, method):
    f = estimate(sim.gyr, sim.acc, t=sim.t)
    s = estimate(sim.gyr, sim.acc, t=sim.t, smooth=method)
    ef, es = rmse(f.quat, sim.quat, sim.movement), rmse(s.quat, sim.quat, sim.movement)
    assert es.inclination < 0.8 * ef.inclination
    assert np.allclose(np.linalg.norm(s.dcm, axis=1), 1, atol=1e-12)
    # at the end both have seen the same data: the bias (from the RTS pass in both methods) and,
    # for the RTS pass, c are the filter's
    assert np.allclose(s.bias[-1], f.bias[-1], atol=1e-12)
    if method == "rts":
        assert np.allclose(s.dcm[-1], f.dcm[-1], atol=1e-12)
    # smoothing never increases the variance; the bias is known better early on
    assert np.all(s.bias_std <= f.bias_std * (1 + 1e-9) + 1e-15)
    assert np.all(s.bias_std[0] < 0.5 * f.bias_std[0])


def test_the_two_filter_smoother_changes_only_the_dcm_vector_of_the_rts_pass(sim):
    """Bias, its standard deviation, the scale errors and the covariance are the RTS pass's;
    c differs (and with it the yaw, integrated from it)."""
    r = estimate(sim.gyr, sim.acc, t=sim.t, smooth="rts", cov=True)
    s = estimate(sim.gyr, sim.acc, t=sim.t, smooth=True, cov=True)
    for name in ("bias", "bias_std", "gyr_scale", "cov", "status"):
        assert np.array_equal(getattr(s, name), getattr(r, name)), name
    assert np.abs(s.dcm - r.dcm).max() > 1e-4


def test_smooth_takes_only_a_known_method(sim):
    with pytest.raises(InputError, match="smooth must be"):
        estimate(sim.gyr[:100], sim.acc[:100], t=sim.t[:100], smooth="kalman")


def test_time_reversal_is_exact_and_its_own_inverse(sim):
    """The reversed recording undoes the forward one: integrating the gyroscope forward and
    then the reversed rates from where it ended comes back to the start (to rounding), and
    reversing twice gives the recording back."""
    g, a, h = prepare_inputs(sim.gyr[:2000], sim.acc[:2000], t=sim.t[:2000])
    gr, ar, hr = _reversed(g, a, h)
    g2, a2, h2 = _reversed(gr, ar, hr)
    assert np.array_equal(g2[1:], g[1:]) and np.array_equal(a2, a) and np.array_equal(h2[1:], h[1:])
    assert np.isclose(hr[1:].sum(), h[1:].sum())
    dead = Params.paper().replace(q_dcm2=1e-12, prediction="exact")
    nan = np.full_like(a, np.nan)  # predict only: the gyroscope alone turns c
    c0 = (0.3, -0.2, 0.93)
    fwd = estimate(g, nan, dt=h, params=dead.replace(x0=c0 + (0, 0, 0)), init="params")
    gr[0] = 0.0
    back = estimate(gr, nan, dt=hr, params=dead.replace(x0=tuple(fwd.dcm[-1]) + (0, 0, 0)), init="params")
    c0 = np.array(c0) / np.linalg.norm(c0)
    # the first forward step turns c by g[0] over h[0], which the reversed recording does not undo
    first = estimate(g[:1], nan[:1], dt=h[:1], params=dead.replace(x0=tuple(c0) + (0, 0, 0)), init="params")
    assert np.degrees(np.arccos(min(1.0, back.dcm[-1] @ first.dcm[0]))) < 1e-6
    assert np.degrees(np.arccos(min(1.0, back.dcm[-1] @ c0))) > 1e-3  # that step is not nothing
    # shifted by a sample, the rates no longer retrace the motion
    off = np.roll(gr, 1, axis=0)
    off[0] = 0.0
    wrong = estimate(off, nan, dt=hr, params=dead.replace(x0=tuple(fwd.dcm[-1]) + (0, 0, 0)), init="params")
    assert np.degrees(np.arccos(min(1.0, wrong.dcm[-1] @ first.dcm[0]))) > 1e-3


def test_fuse_two_weights_by_the_inverse_covariances():
    rng = np.random.default_rng(3)
    n = 200
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    d = 1e-3 * rng.standard_normal((n, 3))
    c1 = u + d
    c1 /= np.linalg.norm(c1, axis=1)[:, None]
    c2 = u - d
    c2 /= np.linalg.norm(c2, axis=1)[:, None]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    # equal covariances: the normalised mean; swapping the inputs changes nothing
    mid = (c1 + c2) / np.linalg.norm(c1 + c2, axis=1)[:, None]
    assert np.allclose(fuse_two(c1, 1e-4 * eye, c2, 1e-4 * eye), mid, atol=1e-14)
    assert np.allclose(fuse_two(c2, 1e-4 * eye, c1, 1e-4 * eye), mid, atol=1e-14)
    # variances 1 : 3 put the result a quarter of the way from c1 to c2 (small angles)
    got = fuse_two(c1, 1e-4 * eye, c2, 3e-4 * eye)
    want = 0.75 * c1 + 0.25 * c2
    want /= np.linalg.norm(want, axis=1)[:, None]
    assert np.allclose(got, want, atol=1e-8) and np.allclose(np.linalg.norm(got, axis=1), 1, atol=1e-14)
    # only the covariance across the vector counts: variance along it changes nothing
    along = 1e-4 * eye + np.einsum("ni,nj->nij", mid, mid)
    assert np.allclose(fuse_two(c1, along, c2, 3e-4 * eye), got, atol=1e-8)
    # an anisotropic covariance pulls only across its uncertain direction
    e = np.cross(u, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e, axis=1)[:, None]
    P1 = 1e-8 * eye + 1e2 * np.einsum("ni,nj->nij", e, e)  # c1 unsure only along e
    got = fuse_two(c1, P1, c2, 1e-4 * eye)
    assert np.allclose(np.sum((got - c2) * e, axis=1), 0, atol=1e-5)  # c2 decides along e
    f = np.cross(u, e)
    assert np.allclose(np.sum((got - c1) * f, axis=1), 0, atol=1e-6)  # c1 across it


def test_the_two_filter_pass_gains_on_a_vehicle_where_the_rts_pass_does_not():
    """A vehicle in sustained turns (industrial part, 50 Hz, seed 0): the RTS pass's tilt
    keeps most of the online filter's error in the turns (4.1 -> 3.2 deg); the filter run
    both ways with the smoothed bias and the two combined gets 2.0 deg. Each pass alone
    (measured 2.3 forward, 2.4 backward) is worse than the two combined."""
    import dcmimu.filter as F
    from dcmimu.experiments import recordings as R
    from dcmimu.simulate.platforms import platform_recording

    sim = platform_recording("vehicle", 50.0, "industrial", seed=0)
    case = R.case_from_simulation("vehicle", sim)

    def incl(smooth):
        return R.score(case, R.dcmimu_estimator(Params(), smooth=smooth)(case)).inclination

    rts, two = incl("rts"), incl(True)
    assert two < 0.7 * rts
    orig = F.fuse_two
    try:
        for pick in (lambda c1, P1, c2, P2: c1, lambda c1, P1, c2, P2: c2):
            F.fuse_two = pick
            assert incl(True) > 1.08 * two
    finally:
        F.fuse_two = orig


@pytest.mark.parametrize("params", [Params(), Params(gyr_scale=None)], ids=["9 states", "6 states"])
def test_backward_pass_matches_plain_numpy_rts(sim, params):
    n = 1500
    params, cfg = _config(params, "accel")
    cfg[K.C_RECORD] = 1.0
    N, T, nf = _sm.record_shapes(cfg)
    assert N == (9 if params.gyr_scale is not None else 6)
    g, a, h = prepare_inputs(sim.gyr[:n], sim.acc[:n], t=sim.t[:n])
    st = _initial_state(params)
    xm, Pm, Fr, xp, Pp = (np.empty((n, N)), np.empty((n, T)), np.empty((n, nf)), np.empty((n, N)), np.empty((n, T)))
    status = np.empty(n, dtype=np.int8)
    hf = np.empty(n)
    _sm.forward(st, cfg, g, a, h, xm, Pm, Fr, xp, Pp, hf, status)
    iu = np.triu_indices(N)

    def full(tri):
        M = np.zeros((N, N))
        M[iu] = tri
        return M + np.triu(M, 1).T

    def skew(v):
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    xs = xp[-1].copy()
    Ps = full(Pp[-1])
    out = [xs]
    for k in range(n - 2, -1, -1):
        F = np.eye(N)
        F[:3, :3] = Fr[k + 1, :9].reshape(3, 3)
        F[:3, 3:6] = -skew(Fr[k + 1, 9:12])
        if N == 9:  # d c- / d k = d c- / d b diag(g - b)
            F[:3, 6:] = -skew(Fr[k + 1, 9:12]) @ np.diag(Fr[k + 1, 12:15])
        Pk, Pn = full(Pp[k]), full(Pm[k + 1])
        C = Pk @ F.T @ np.linalg.inv(Pn)
        xs = xp[k] + C @ (xs - xm[k + 1])
        xs[:3] /= np.linalg.norm(xs[:3])
        if hf[k] > 0:  # where the forward filter held the bias: the vertical component, and the scale
            d = xs[3:6] - xp[k, 3:6]
            xs[3:6] -= hf[k] * (d @ xs[:3]) * xs[:3]
            xs[6:] -= hf[k] * (xs[6:] - xp[k, 6:])
        Ps = Pk + C @ (Ps - Pn) @ C.T
        out.append(xs)
    ref = np.array(out[::-1])
    res = estimate(sim.gyr[:n], sim.acc[:n], t=sim.t[:n], params=params, smooth="rts", cov=True)
    assert np.allclose(res.dcm, ref[:, :3], atol=1e-10) and np.allclose(res.bias, ref[:, 3:6], atol=1e-10)
    assert res.cov.shape[1:] == (N, N) and np.allclose(res.cov[0], Ps, rtol=1e-6, atol=1e-14)
    assert np.linalg.eigvalsh(res.cov).min() > -1e-12
    if N == 9:
        assert np.allclose(res.gyr_scale, ref[-1, 6:], atol=1e-12)
    else:
        assert res.gyr_scale is None


def test_smoother_keeps_rows_with_missing_samples(sim):
    gyr, acc = sim.gyr[:3000].copy(), sim.acc[:3000].copy()
    gyr[[100, 101, 2000]] = np.nan
    acc[500:520] = np.nan
    res = estimate(gyr, acc, t=sim.t[:3000], smooth=True)
    assert len(res) == 3000 and np.isfinite(res.quat).all()
    assert list(res.skipped) == [100, 101, 2000]
    assert np.array_equal(res.quat[101], res.quat[99]) and np.isnan(res.acc_ng[510]).all()


def test_smoother_for_the_paper_filter_too(sim):
    f = estimate(sim.gyr, sim.acc, t=sim.t, params=Params.paper())
    s = estimate(sim.gyr, sim.acc, t=sim.t, params=Params.paper(), smooth=True)
    assert rmse(s.quat, sim.quat, sim.movement).inclination < rmse(f.quat, sim.quat, sim.movement).inclination


def test_smoother_holds_the_vertical_bias_where_the_filter_held_it():
    """A vehicle in sustained turns (industrial part, 100 Hz): the forward filter's hold keeps
    the turns out of the z bias; the backward pass holds it alike, so the smoothed yaw change
    stays within 1.5x of the online one plus 1 deg (measured: 0.54 deg against the online
    0.28; without the smoother's hold it drifted 116 deg against the online 16, with the
    defaults of then) and the smoothed inclination is no worse than the online."""
    from dcmimu.experiments import recordings as R
    from dcmimu.simulate.platforms import platform_recording

    sim = platform_recording("vehicle", 100.0, "industrial", seed=0)
    case = R.case_from_simulation("vehicle", sim)
    on = R.score(case, R.dcmimu_estimator(Params())(case))
    sm = R.score(case, R.dcmimu_estimator(Params(), smooth=True)(case))
    assert sm.yaw_change < 1.5 * on.yaw_change + 1.0 and sm.inclination <= on.inclination


def test_smoother_chunks_do_not_change_results_and_progress_runs_to_the_end(sim, monkeypatch):
    import dcmimu.filter as fm

    g, a, t = sim.gyr[:2500], sim.acc[:2500], sim.t[:2500]
    full = estimate(g, a, t=t, smooth=True)
    monkeypatch.setattr(fm, "CHUNK", 333)
    calls = []
    chunked = estimate(g, a, t=t, smooth=True, progress=lambda d, n: calls.append((d, n)))
    assert np.array_equal(full.quat, chunked.quat) and np.array_equal(full.bias, chunked.bias)
    done = [d for d, _ in calls]
    assert done == sorted(done) and calls[-1] == (2500, 2500) and all(n == 2500 for _, n in calls)


def test_a_state_without_uncertainty_takes_the_pseudo_inverse_path(sim):
    """With the bias known exactly (no prior variance, no noise, no rest update) P⁻ is singular:
    the Cholesky solve refuses it, the pseudo-inverse takes over, and the bias stays put."""
    from dcmimu._kernels.smoother import _chol_solve

    X, L = np.empty((3, 3)), np.empty((3, 3))
    assert not _chol_solve(np.diag([1.0, 0.0, 2.0]), np.eye(3), X, L)
    assert _chol_solve(np.diag([1.0, 4.0, 2.0]), np.eye(3), X, L) and np.allclose(X, np.diag([1, 0.25, 0.5]))
    p = Params(p_bias2_init=0.0, q_bias2=0.0, rest=None, motion_bias=None, gyr_scale=None)
    for method in ("rts", "two-filter"):
        r = estimate(sim.gyr[:2000], sim.acc[:2000], t=sim.t[:2000], params=p, smooth=method)
        assert np.isfinite(r.quat).all() and np.array_equal(r.bias, np.zeros_like(r.bias))
