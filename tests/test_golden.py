"""Golden regression: the filter's outputs on two fixed recordings, frozen in tests/data/golden.npz.

A behaviour-preserving refactor must reproduce them to 1e-12; a change that is meant to alter
the numbers regenerates the file with ``python tools/make_golden.py`` and says so in its commit.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden.npz"


def _maker():
    spec = importlib.util.spec_from_file_location("make_golden", ROOT / "tools" / "make_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def fresh(golden):
    mk = _maker()
    out = {}
    sim = (golden["sim_in/gyr"], golden["sim_in/acc"], golden["sim_in/dt"])
    veh = (golden["veh_in/gyr"], golden["veh_in/acc"], golden["veh_in/dt"])
    for rec, data in (("sim", sim), ("excerpt", mk.excerpt_recording()), ("veh", veh)):
        for k, v in mk.compute(*data).items():
            out[f"{rec}/{k}"] = v
    return out


@pytest.mark.parametrize("rec", ["sim", "excerpt", "veh"])
@pytest.mark.parametrize("case", ["default", "default6", "paper", "cpp", "smooth", "smooth6", "smooth_rts", "smooth6_rts"])
def test_outputs_match_the_snapshot(golden, fresh, rec, case):
    prefix = f"{rec}/{case}/"
    keys = sorted(k for k in golden if k.startswith(prefix))
    assert keys, f"no golden arrays for {prefix}"
    assert sorted(k for k in fresh if k.startswith(prefix)) == keys
    for k in keys:
        want, got = golden[k], fresh[k]
        assert got.shape == want.shape, k
        assert np.isfinite(want).all() or k.endswith("acc_ng"), k
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=k)


def test_the_snapshot_sees_every_stage(golden):
    """The simulated recording passes through rest, predict-only and skipped samples, and
    the scale states move: the snapshot would miss a change in any of them otherwise."""
    from dcmimu.filter import estimate
    from dcmimu.params import Params

    g, a, d = golden["sim_in/gyr"], golden["sim_in/acc"], golden["sim_in/dt"]
    res = estimate(g, a, dt=d, params=Params())
    assert {0, 1, 2} <= set(np.unique(res.status).tolist())
    assert np.abs(res.gyr_scale).max() > 1e-4
    # the bias is learnt from a cold start to within 0.55 deg/s of the simulated one (the run ends
    # in motion, where the bias hold slows learning; measured 0.49, the vertical component, which
    # the 6 s rest in the middle does not measure: rest.vertical_s is 8 s; 0.31 without that)
    assert np.abs(res.bias[-1] - np.radians([1.5, -0.8, 2.0])).max() < np.radians(0.55)
    # the vehicle: its sustained turns pass through the sustained-acceleration variance, the
    # bias hold and the slow-innovation variance (without any of them the outputs differ well
    # beyond the tolerance)
    g, a, d = golden["veh_in/gyr"], golden["veh_in/acc"], golden["veh_in/dt"]
    q = estimate(g, a, dt=d, params=Params()).quat
    for off in ({"sustained": None}, {"bias_hold": None, "slow_innovation": None}, {"slow_innovation": None}):
        assert np.abs(estimate(g, a, dt=d, params=Params().replace(**off)).quat - q).max() > 1e-3, off


@pytest.fixture(scope="module")
def fresh_heading(golden):
    mk = _maker()
    out = {}
    sim = tuple(golden[f"hsim_in/{k}"] for k in ("gyr", "acc", "dt", "mag"))
    for rec, data in (("hsim", sim), ("hexcerpt", mk.excerpt_recording() + (mk.excerpt_mag(),))):
        for k, v in mk.compute_heading(*data).items():
            out[f"{rec}/{k}"] = v
    return out


@pytest.mark.parametrize("rec", ["hsim", "hexcerpt"])
def test_heading_filter_matches_the_snapshot(golden, fresh_heading, rec):
    keys = sorted(k for k in golden if k.startswith(rec + "/"))
    assert keys and sorted(k for k in fresh_heading if k.startswith(rec + "/")) == keys
    for k in keys:
        np.testing.assert_allclose(fresh_heading[k], golden[k], rtol=1e-12, atol=1e-12, err_msg=k)


def test_the_heading_snapshot_sees_every_mechanism(golden):
    """The simulated heading recording exercises rejection, the hard-iron takeover and missing samples."""
    from dcmimu import heading as H

    st = golden["hsim/mag/mag_status"]
    for flag in (H.MAG_USED, H.MAG_DISTURBED, H.MAG_MISSING):
        assert (st == flag).any(), flag
    from dcmimu.filter import estimate

    full = estimate(golden["hsim_in/gyr"], golden["hsim_in/acc"], dt=golden["hsim_in/dt"], mag=golden["hsim_in/mag"])
    assert (full.mag_status == H.MAG_HARD_IRON).any()
