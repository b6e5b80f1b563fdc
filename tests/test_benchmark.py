import json

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu import Params, estimate
from dcmimu.cli import main
from dcmimu.errors import InputError
from dcmimu.experiments import benchmark as bm
from dcmimu.experiments import tune as tn
from dcmimu.simulate import simulate


@pytest.fixture(scope="module")
def trial_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("trials")
    for i, motion in enumerate(("mixed", "rotation", "translation")):
        simulate(40, 100, motion=motion, seed=20 + i, max_acc=3.0, max_rate_deg_s=120, rest_s=10.0,
                 gyr_bias=np.radians([0.5, -0.3, 0.2])).write_hdf5(d / f"{i:02d}_{motion}.hdf5")
    return d


def test_load_and_benchmark(trial_dir):
    trials = bm.load_trials(trial_dir)
    assert [t.name for t in trials] == ["00_mixed", "01_rotation", "02_translation"]
    ests = bm.estimators(["dcmimu", "dcmimu-paper", "madgwick"])
    res = bm.run_benchmark(trials, ests)
    assert res.mean("dcmimu") < 0.5 * res.mean("madgwick")
    assert res.mean("dcmimu") < res.mean("dcmimu-paper")
    # an added bias is learnt in the 10 s of rest by the default filter, not by Madgwick
    rb = bm.run_benchmark(trials, ests, bias_deg_s=4.0)
    assert rb.mean("dcmimu") < res.mean("dcmimu") + 0.25
    t = trials[0].prepared(4.0)
    r = estimate(t.gyr, t.acc, rate=t.rate)
    end_of_rest = int(np.argmax(t.movement)) - 1
    assert np.all(np.abs(np.degrees(r.bias[end_of_rest]) - (4.0 + np.array([0.5, -0.3, 0.2]))) < 0.25)
    assert rb.mean("madgwick") > 2 * res.mean("madgwick")
    # starting at the first moving sample cuts the rest phase off
    fm = trials[0].prepared(0.0, from_motion=True)
    assert fm.movement.all() and len(fm.gyr) < len(trials[0].gyr)
    table = bm.format_table(res)
    assert "dcmimu-paper" in table and "mean" in table.splitlines()[-1]


def test_decimated_trial_is_the_same_motion_at_a_lower_rate(trial_dir):
    t = bm.load_trials(trial_dir)[0]
    d = t.decimated(3)
    n = (len(t.gyr) // 3) * 3
    assert d.rate == t.rate / 3 and len(d.gyr) == len(d.acc) == len(d.ref) == len(d.movement) == n // 3
    # the gyroscope over each new period is the mean of the three it stands for (the rotation
    # integrates to the same); the rest is taken at the last sample of the three
    np.testing.assert_allclose(d.gyr.sum(0) * 3, t.gyr[:n].sum(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d.gyr[5], t.gyr[15:18].mean(0))
    assert np.array_equal(d.acc[5], t.acc[17]) and np.array_equal(d.ref[5], t.ref[17])
    assert t.decimated(1) is t
    for bad in (0, -2, 1.5, True):
        with pytest.raises(InputError, match="decimation"):
            t.decimated(bad)
    # the filter keeps its accuracy at the lower rate (errors in degrees, the same motion)
    full = bm.run_benchmark([t], bm.estimators(["dcmimu"])).mean("dcmimu")
    low = bm.run_benchmark([d], bm.estimators(["dcmimu"])).mean("dcmimu")
    assert low < full + 0.05  # misaligned by one period (20 ms at 120 deg/s) it would be degrees off
    r = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--estimators", "dcmimu", "--decimate", "3"])
    assert r.exit_code == 0 and "00_mixed" in r.output, r.output
    r = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--decimate", "0"])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_unknown_estimator_and_empty_dir(tmp_path):
    with pytest.raises(InputError, match="unknown estimator"):
        bm.estimators(["kalman9000"])
    with pytest.raises(InputError, match="no .hdf5"):
        bm.load_trials(tmp_path)


def test_benchmark_cli_writes_table_files_and_plot(trial_dir, tmp_path):
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--estimators", "dcmimu,mahony",
                                  "--bias", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "01_rotation" in r.output
    rows = json.loads((out / "benchmark.json").read_text())["rows"]
    assert {row["estimator"] for row in rows} == {"dcmimu", "mahony"} and rows[0]["bias_deg_s"] == 2.0
    assert (out / "benchmark.csv").read_text().startswith("estimator,trial,")
    assert (out / "benchmark.png").stat().st_size > 10_000
    bad = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--estimators", "nope"])
    assert bad.exit_code == 2 and "unknown estimator" in bad.output


def test_before_starts_that_long_before_the_first_moving_sample(trial_dir):
    t = bm.load_trials(trial_dir)[0]
    first = int(np.argmax(t.movement))
    for before_s, skipped in ((0.0, first), (0.5, first - round(0.5 * t.rate)), (1e6, 0)):
        assert len(t.prepared(0.0, True, before_s).gyr) == len(t.gyr) - skipped
    r = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--estimators", "dcmimu", "--before", "0.5"])
    assert r.exit_code == 0, r.output
    assert "from 0.5 s before the first moving sample" in r.output
    bad = CliRunner().invoke(main, ["benchmark", "broad", str(trial_dir), "--before", "-1"])
    assert bad.exit_code == 2 and "--before" in bad.output
    with pytest.raises(InputError, match="before_s"):
        bm.run_benchmark([t], {}, from_motion=True, before_s=float("nan"))


def test_tune_improves_a_bad_start_on_held_out_trials(trial_dir):
    trials = bm.load_trials(trial_dir)
    bad = Params().with_values({"q_dcm2": Params().q_dcm2 * 300, "lowpass.tau_s": 0.1})
    res = tn.tune(trials, bad, names=("q_dcm2", "lowpass.tau_s"), folds=3, max_evals=25)
    assert res.inclination < 0.7 * res.start_inclination
    # held out: parameters fitted on two trials do better on the third than the start does
    # (pooled over the folds; the start was not fitted, so its error is its held-out error)
    assert res.cv_inclination < 0.8 * res.start_inclination
    assert sorted(sum((f.held_out for f in res.folds), [])) == [t.name for t in trials]
    assert res.cv_inclination == pytest.approx(np.mean([f.inclination for f in res.folds]))


def test_tune_cli_and_run_with_params(trial_dir, tmp_path):
    out = tmp_path / "p.json"
    r = CliRunner().invoke(main, ["tune", str(trial_dir), "--fit", "r_acc2", "--folds", "0",
                                  "--max-evals", "8", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "r_acc2" in r.output and "in-sample" in r.output
    doc = json.loads(out.read_text())
    assert Params.from_dict(doc["params"]).r_acc2 == doc["params"]["r_acc2"]
    run = CliRunner().invoke(main, ["run", str(trial_dir / "00_mixed.hdf5"), "--params", str(out),
                                    "-o", str(tmp_path / "o.csv"), "--smooth"])
    assert run.exit_code == 0, run.output
    assert "inclination" in run.output
    bad = CliRunner().invoke(main, ["tune", str(trial_dir), "--fit", "yaw_method"])
    assert bad.exit_code == 2 and "cannot fit" in bad.output
    (tmp_path / "bad.json").write_text('{"q_dcm3": 1}')
    bad = CliRunner().invoke(main, ["run", str(trial_dir / "00_mixed.hdf5"), "--params", str(tmp_path / "bad.json")])
    assert bad.exit_code == 2 and "unknown parameter" in bad.output


def test_params_dict_round_trip():
    for p in (Params(), Params.paper(), Params.cpp()):
        assert Params.from_dict(json.loads(json.dumps(p.to_dict()))) == p


def test_advance_predicts_with_the_gyro_and_shift_applies_to_all(trial_dir):
    from dcmimu.orientation import quat_about_z

    q = quat_about_z(np.array([0.1, 0.2]))
    w = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]])
    assert np.allclose(bm.advance(q, w, 0.01), quat_about_z(np.array([0.12, 0.22])), atol=1e-15)
    assert bm.advance(q, w, 0.0) is q
    trials = bm.load_trials(trial_dir)
    ests = bm.estimators(["dcmimu", "madgwick"])
    a = bm.run_benchmark(trials, ests)
    b = bm.run_benchmark(trials, ests, shift_s=0.002)
    # simulated data has no time offset: a shift can only add error, to every estimator
    for name in ests:
        assert b.mean(name) > a.mean(name)


def test_figure_credit_only_for_broad_trials():
    from dcmimu.experiments.demo import credit_for
    assert "CC BY 4.0" in credit_for(["02_undisturbed_slow_rotation_B", "24_disturbed_tapping_A"])
    assert "excerpt" not in credit_for(["02_undisturbed_slow_rotation_B"])
    assert credit_for(["02_undisturbed_slow_rotation_B", "my_drone_log"]) == "" and credit_for([]) == ""
