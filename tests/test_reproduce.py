"""The paper's qualitative claims (docs/equations.md §1–5) on simulated data with fixed seeds, and the report."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu import Params, baselines, estimate
from dcmimu.cli import main
from dcmimu.experiments.reproduce import euler_errors, methods, rmse3
from dcmimu.simulate import CALIBRATED, acceleration_test, measure, rotation_test


@pytest.fixture(scope="module")
def rot():
    return measure(rotation_test(150.0, speeds=(1.0, 0.5)), CALIBRATED["A"], seed=3, rate=150.0)


@pytest.fixture(scope="module")
def accel():
    return measure(acceleration_test(150.0, speeds=(1.0, 0.5)), CALIBRATED["A"], seed=4, rate=150.0)


def _roll_pitch(name, s):
    q = methods()[name](s.gyr, s.acc, s.t)
    return float(np.mean(rmse3(euler_errors(q, s.quat, s.movement))[1:]))


def test_calibrated_and_unbiased_all_three_are_similar(rot):
    e = {m: _roll_pitch(m, rot) for m in ("DCM-IMU", "Madgwick", "Mahony")}
    assert max(e.values()) < 3 * min(e.values()) and max(e.values()) < 0.5


def test_under_acceleration_dcm_roll_pitch_far_below_madgwick(accel):
    d, mg, mh = (_roll_pitch(m, accel) for m in ("DCM-IMU", "Madgwick", "Mahony"))
    assert d < 0.3 * mg and d < mh


@pytest.mark.parametrize("bias_deg_s", [1.0, 7.0])
def test_added_bias_dcm_stays_small_while_the_others_grow(rot, bias_deg_s):
    s = rot.with_gyr_bias(math.radians(bias_deg_s))
    d, mg, mh = (_roll_pitch(m, s) for m in ("DCM-IMU", "Madgwick", "Mahony"))
    assert d < mg and d < mh
    if bias_deg_s <= 1.0:
        assert d < _roll_pitch("DCM-IMU", rot) + 0.3
    else:  # the cold-start transient costs a little; the others are off by an order of magnitude more
        assert d < 0.1 * mg and d < 0.2 * mh
    # and DCM-IMU converges to the true bias on all axes when the motion rotates the sensor
    r = estimate(s.gyr, s.acc, t=s.t, params=Params.paper())
    assert np.all(np.abs(np.degrees(r.bias[-1] - s.gyr_bias_true[-1])) < 0.15)


def test_z_bias_variance_does_not_grow_when_unobservable(accel):
    s = accel.with_gyr_bias(math.radians(2.0))
    r = estimate(s.gyr, s.acc, t=s.t, params=Params.paper())
    sz = r.bias_std[s.movement, 2]
    assert sz.max() <= sz[0] * (1 + 1e-9) and sz[-1] < sz[0]
    # the x and y biases are observable through the tilt and converge, z much more slowly
    err = np.abs(np.degrees(r.bias[-1] - s.gyr_bias_true[-1]))
    assert np.all(err[:2] < 0.1) and r.bias_std[-1, 2] > 5 * r.bias_std[-1, :2].max()


def test_baselines_have_the_paper_settings():
    import inspect
    assert inspect.signature(baselines.madgwick).parameters["beta"].default == 0.1
    assert inspect.signature(baselines.mahony).parameters["kp"].default == 0.5
    assert inspect.signature(baselines.mahony).parameters["ki"].default == 0.0


def test_reproduce_quick_writes_report_and_figures(tmp_path):
    r = CliRunner().invoke(main, ["reproduce", "--out", str(tmp_path), "--quick", "--no-broad"])
    assert r.exit_code == 0, r.output
    text = (tmp_path / "report.md").read_text()
    assert "Table 2 analogue" in text and "Table 3 analogue" in text and "1.57 / 0.56 / 0.61" in text
    assert "Table 4 analogue" in text and "bias_slope" in text
    assert "✘" not in text  # every claim holds
    for f in ("fig_rotation_box.png", "fig_acceleration_box.png", "fig_bias_sweep.png",
              "fig_bias_convergence.png", "fig_temperature.png"):
        assert (tmp_path / f).stat().st_size > 10_000
