import numpy as np
import pytest

from dcmimu import Params, estimate
from dcmimu._kernels import dcm as K
from dcmimu._kernels import smoother as _sm
from dcmimu.experiments.metrics import rmse
from dcmimu.filter import _config, _initial_state, prepare_inputs
from dcmimu.simulate import simulate


@pytest.fixture(scope="module")
def sim():
    return simulate(60, 100, motion="mixed", seed=7, max_acc=3.0, gyr_bias=np.radians([1.0, -0.5, 0.8]))


def test_smoother_beats_filter_on_simulated_motion(sim):
    f = estimate(sim.gyr, sim.acc, t=sim.t)
    s = estimate(sim.gyr, sim.acc, t=sim.t, smooth=True)
    ef, es = rmse(f.quat, sim.quat, sim.movement), rmse(s.quat, sim.quat, sim.movement)
    assert es.inclination < 0.8 * ef.inclination
    assert np.allclose(np.linalg.norm(s.dcm, axis=1), 1, atol=1e-12)
    # at the end both have seen the same data
    assert np.allclose(s.dcm[-1], f.dcm[-1], atol=1e-12) and np.allclose(s.bias[-1], f.bias[-1], atol=1e-12)
    # smoothing never increases the variance; the bias is known better early on
    assert np.all(s.bias_std <= f.bias_std * (1 + 1e-9) + 1e-15)
    assert np.all(s.bias_std[0] < 0.5 * f.bias_std[0])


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
    res = estimate(sim.gyr[:n], sim.acc[:n], t=sim.t[:n], params=params, smooth=True, cov=True)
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
    stays within 1.5x of the online one (without the smoother's hold it drifts 116 deg against
    the online 16) and the smoothed inclination is no worse than the online."""
    from dcmimu.experiments import recordings as R
    from dcmimu.simulate.platforms import platform_recording

    sim = platform_recording("vehicle", 100.0, "industrial", seed=0)
    case = R.case_from_simulation("vehicle", sim)
    on = R.score(case, R.dcmimu_estimator(Params())(case))
    sm = R.score(case, R.dcmimu_estimator(Params(), smooth=True)(case))
    assert sm.yaw_change < 1.5 * on.yaw_change and sm.inclination <= on.inclination
