"""The benchmark for recordings with any reference (dcmimu.experiments.recordings) and its CLI."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu.cli import main
from dcmimu.errors import InputError
from dcmimu.experiments import recordings as rb
from dcmimu.orientation import quat_about_z, quat_mul
from dcmimu.simulate import simulate


def _csv_with_reference(path, sim, yaw_offset=0.0):
    q = quat_mul(quat_about_z(np.full(len(sim.t), yaw_offset)), sim.quat)
    cols = np.column_stack((sim.t, sim.gyr, sim.acc, q))
    np.savetxt(path, cols, delimiter=",", header="t,gx,gy,gz,ax,ay,az,ref_qw,ref_qx,ref_qy,ref_qz", comments="")


@pytest.fixture
def sim():
    return simulate(30, 100.0, motion="mixed", seed=5, gyr_bias=np.radians([0.5, -0.3, 0.2]))


def test_truth_scores_zero_and_a_heading_offset_is_not_an_error(sim, tmp_path):
    """The reference itself scores 0; a constant heading offset (6-axis filters have no absolute
    heading) scores 0 too; a constant tilt of 2 deg scores 2 deg of inclination."""
    p = tmp_path / "log.csv"
    _csv_with_reference(p, sim, yaw_offset=1.0)
    case = rb.case_from_file(p)
    assert case.bias_true is None and case.mask.all()
    s = rb.score(case, rb.Output(sim.quat))
    assert s.inclination < 1e-6 and s.yaw_change < 1e-6 and math.isnan(s.bias_max[0])
    tilt = quat_mul(np.array([math.cos(math.radians(1)), math.sin(math.radians(1)), 0, 0]), sim.quat)
    s2 = rb.score(case, rb.Output(tilt))
    assert s2.inclination == pytest.approx(2.0, abs=0.01)


def test_yaw_drift_is_the_rate_of_a_heading_error_that_grows_even_past_a_full_turn(sim):
    """An estimate that turns away from the reference about the vertical at 12 deg/s: the
    drift is 720 deg/min, though the error wraps past +-180 deg (the yaw-change RMSE is stuck
    near 100 deg there, whatever the rate); the reference itself drifts 0; a heading error
    that comes and goes (a sine) drifts by about 0."""
    case = rb.case_from_simulation("sim", sim)
    t = sim.t - sim.t[0]

    def turned(angle):
        return quat_mul(np.column_stack((np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2))), sim.quat)

    fast = rb.score(case, rb.Output(turned(np.radians(12.0) * t)))  # 360 deg over 30 s
    assert fast.yaw_drift == pytest.approx(12.0 * 60, rel=1e-3)
    assert 90.0 < fast.yaw_change < 120.0
    assert rb.score(case, rb.Output(sim.quat)).yaw_drift < 1e-6
    wobble = rb.score(case, rb.Output(turned(np.radians(20.0) * np.sin(2 * np.pi * t / 5.0))))
    assert wobble.yaw_drift < 0.05 * 20.0 * 60 and wobble.yaw_change > 10.0


def test_bias_measures(sim):
    """Largest |bias| per axis and when; with a true bias, the error after 10 s of motion and
    beyond the true offset's size."""
    case = rb.case_from_simulation("sim", sim)
    b = np.tile(sim.gyr_bias_true[0], (len(sim.t), 1))
    k = 3 * len(b) // 4
    b[k, 0] += math.radians(3.0)  # one excursion on x, late in the run
    s = rb.score(case, rb.Output(sim.quat, b))
    assert s.bias_max[0] == pytest.approx(3.5, abs=1e-9)
    assert s.bias_max_t[0] == pytest.approx(sim.t[k] - sim.t[0])
    assert s.bias_error == pytest.approx(3.0, abs=1e-9)
    assert s.bias_excess == pytest.approx(3.0 - 0.5, abs=1e-9)


def test_evaluate_table_files_and_plots(sim, tmp_path):
    pytest.importorskip("matplotlib")
    case = rb.case_from_simulation("sim", sim)
    ests = rb.estimators(["dcmimu", "dcmimu-paper"])
    keep = {}
    tab = rb.evaluate([case], ests, keep=keep)
    assert set(tab.scores["sim"]) == {"dcmimu", "dcmimu-paper"}
    assert tab.scores["sim"]["dcmimu"].inclination < 1.0
    text = rb.format_table(tab)
    assert "dcmimu-paper" in text and "yaw chg" in text
    paths = rb.save(tab, tmp_path / "out")
    assert [p.name for p in paths] == ["recordings.csv", "recordings.json"]
    rb.plot_case(case, keep["sim"], tmp_path / "out" / "sim.png")
    assert (tmp_path / "out" / "sim.png").stat().st_size > 10_000
    with pytest.raises(InputError, match="unknown estimator"):
        rb.estimators(["nope"])


def test_cli_files_and_platforms(sim, tmp_path):
    r = CliRunner()
    p = tmp_path / "log.csv"
    _csv_with_reference(p, sim)
    out = tmp_path / "bench"
    res = r.invoke(main, ["benchmark", "files", str(p), "--estimators", "dcmimu,dcmimu-paper", "--out", str(out),
                          "--plot"])
    assert res.exit_code == 0, res.output
    assert "log.csv" in res.output and (out / "recordings.csv").exists() and (out / "recordings-log.png").exists()
    res = r.invoke(main, ["benchmark", "platforms", "--platforms", "handheld", "--rates", "30", "--grades",
                          "industrial", "--estimators", "dcmimu"])
    assert res.exit_code == 0 and "handheld-industrial-30Hz-s0" in res.output
    res = r.invoke(main, ["benchmark", "platforms", "--platforms", "handheld", "--rates", "30", "--grades",
                          "industrial", "--estimators", "dcmimu", "--start", "3"])
    assert res.exit_code == 0 and "handheld-industrial-30Hz-s0-from3s" in res.output, res.output
    # user mistakes: one line, exit 2
    no_ref = tmp_path / "plain.csv"
    np.savetxt(no_ref, np.column_stack((sim.t, sim.gyr, sim.acc)), delimiter=",", header="t,gx,gy,gz,ax,ay,az",
               comments="")
    for args, msg in ((["files", str(no_ref)], "no reference orientation"),
                      (["files", str(tmp_path / "missing.csv")], "no such file"),
                      (["files", str(p), "--plot"], "--plot needs --out"),
                      (["files", str(p), "--out", str(tmp_path / "a" / "b")], "does not exist"),
                      (["platforms", "--platforms", "boat"], "unknown platform"),
                      (["platforms", "--rates", "fast"], "--rates")):
        res = r.invoke(main, ["benchmark"] + args)
        assert res.exit_code == 2 and msg in res.output and "Traceback" not in res.output, (args, res.output)
