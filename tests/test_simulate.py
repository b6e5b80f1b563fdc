import pathlib

import numpy as np
import pytest

import dcmimu
from dcmimu.errors import InputError
from dcmimu.experiments.metrics import rmse
from dcmimu.orientation import quat_conj, quat_mul
from dcmimu.simulate import simulate


def test_truth_is_consistent():
    s = simulate(20, 100, motion="mixed", seed=3, gyr_noise=0, acc_noise=0, jitter=0.2)
    assert np.allclose(np.linalg.norm(s.quat, axis=1), 1, atol=1e-12)
    # the orientation change over each step is the rotation by the true rate over that period
    dq = quat_mul(quat_conj(s.quat[:-1]), s.quat[1:])
    ang = 2 * np.arctan2(np.linalg.norm(dq[:, 1:], axis=1), np.abs(dq[:, 0]))
    assert np.allclose(ang, np.linalg.norm(s.rate_true[1:], axis=1) * np.diff(s.t), atol=1e-12)
    # at rest the accelerometer reads g0 upwards, and |f| - g0 follows the acceleration
    rest = ~s.movement
    assert np.allclose(s.acc[rest], [0, 0, s.g0], atol=1e-12)
    assert np.allclose(np.linalg.norm(s.acc, axis=1), np.linalg.norm(s.acc_nav + [0, 0, s.g0], axis=1), atol=1e-9)


def test_deterministic_and_validated():
    a = simulate(5, 50, seed=1)
    b = simulate(5, 50, seed=1)
    assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.quat, b.quat)
    assert not np.array_equal(a.gyr, simulate(5, 50, seed=2).gyr)
    with pytest.raises(InputError, match="motion"):
        simulate(5, 50, motion="dance")


def test_noise_free_rotation_is_recovered_by_the_exact_filter():
    s = simulate(40, 200, motion="rotation", seed=4, gyr_noise=0, acc_noise=0, max_rate_deg_s=300)
    res = dcmimu.estimate(s.gyr, s.acc, t=s.t)
    e = rmse(res.quat, s.quat, s.movement)
    assert e.inclination < 0.01 and e.heading < 0.1


def test_device_model_inverts_with_the_calibration_formula():
    from dcmimu.simulate import DEVICE_B, measure, warmup

    truth = warmup(10.0, duration_s=300.0, tilt_deg=(20.0, -10.0))
    dev = DEVICE_B.replace(gyr_noise=0.0, acc_noise=0.0, gyr_bias_rw=0.0, gyr_lsb=0.0, acc_lsb=0.0)
    s = measure(truth, dev)
    T = s.temperature[:, None]
    for kind, meas, true in (("gyr", s.gyr, truth.rate), ("acc", s.acc, truth.f_body)):
        p = dev.calibration_parameters()[kind]
        bias = np.asarray(p["bias_slope"]) * T + np.asarray(p["bias_offset"])
        gain = np.asarray(p["gain_slope"]) * T + np.asarray(p["gain_offset"])
        assert np.allclose((meas - bias) / gain, true, atol=1e-12)
    # the temperature rises from 15 towards 35 C, and the gyro bias moves by about 0.5 deg/s
    assert s.temperature[0] == pytest.approx(15.0) and s.temperature[-1] > 20.0
    full = np.degrees(np.abs(dev.gyr_bias(35.0) - dev.gyr_bias(15.0)))
    assert np.all((0.3 < full) & (full < 0.7))


def test_quantisation_noise_and_random_walk():
    from dcmimu.simulate import DEVICE_B, measure, rotation_test

    truth = rotation_test(100.0, speeds=(1.0,))
    s = measure(truth, DEVICE_B, seed=2)
    lsb = np.radians(1 / 14.375)
    assert np.allclose(s.gyr / lsb, np.round(s.gyr / lsb), atol=1e-9)
    still = measure(truth, DEVICE_B.replace(gyr_lsb=0.0, gyr_bias_rw=0.0), seed=2)
    rest = ~truth.movement
    resid = still.gyr[rest] - still.gyr_bias_true[rest] - truth.rate[rest]
    # white noise per sample: density / sqrt(h)
    assert np.std(resid) == pytest.approx(np.radians(0.03) * np.sqrt(100.0), rel=0.05)
    walk = measure(truth, DEVICE_B.replace(gyr_noise=0.0, gyr_lsb=0.0), seed=2).gyr_bias_true
    assert not np.allclose(walk[0], walk[-1]) and np.ptp(walk, axis=0).max() < np.radians(0.5)


def test_dropped_samples_and_jitter_keep_the_truth_consistent():
    from dcmimu.simulate import Device, drop_samples, measure, random_motion

    truth = drop_samples(random_motion(20, 200.0, seed=4, jitter=0.3), 0.05, seed=1)
    s = measure(truth, Device(), rate=200.0)
    gaps = np.diff(s.t)
    assert gaps.max() > 1.5 / 200 and 0.9 * 0.95 * 4000 < len(s.t) < 1.1 * 0.95 * 4000
    res = dcmimu.estimate(s.gyr, s.acc, t=s.t)  # exact rates over each gap: the filter follows
    # (0.055 deg; 0.048 with rest.drift_noise 0, and equal to 1e-3 on seeds 5-7 of the motion)
    assert rmse(res.quat, s.quat, s.movement).inclination < 0.06


def test_simulate_cli_writes_a_file_that_run_reads(tmp_path):
    from click.testing import CliRunner

    from dcmimu.cli import main

    out = tmp_path / "rot.csv"
    r = CliRunner().invoke(main, ["simulate", "random", "-o", str(out), "--device", "A", "--rate", "100",
                                  "--duration", "30", "--jitter", "0.1", "--bias", "1"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["run", str(out), "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0, r.output
    assert "error vs reference" in r.output
    bad = CliRunner().invoke(main, ["simulate", "rotation", "-o", str(tmp_path / "x.h5"), "--jitter", "0.1"])
    assert bad.exit_code == 2 and "CSV" in bad.output


def test_simulate_cli_writes_a_platform_with_its_truth(tmp_path):
    """`dcmimu simulate vehicle` writes the platform recording of dcmimu.simulate.platforms (the
    same samples), says its true bias, and `dcmimu run` reads it back with the reference."""
    from click.testing import CliRunner

    from dcmimu.cli import main
    from dcmimu.io import read
    from dcmimu.simulate.platforms import platform_recording

    out = tmp_path / "car.csv"
    r = CliRunner().invoke(main, ["simulate", "vehicle", "-o", str(out), "--rate", "30", "--grade", "industrial",
                                  "--duration", "40", "--seed", "2", "--bias", "1"])
    assert r.exit_code == 0, r.output
    sim = platform_recording("vehicle", 30.0, "industrial", seed=2, duration_s=40.0)
    rec = read(out)
    assert np.allclose(rec.gyr, sim.gyr + np.radians(1.0), atol=1e-9)
    assert np.allclose(rec.acc, sim.acc, atol=1e-8) and np.allclose(rec.ref_quat, sim.quat, atol=1e-9)
    said = next(ln for ln in r.output.splitlines() if ln.startswith("true gyro bias"))
    first = [float(v) for v in said.split(": ", 1)[1].split(" at ")[0].split(", ")]
    assert np.allclose(first, np.degrees(np.atleast_2d(sim.gyr_bias_true)[0]) + 1.0, atol=1e-3)
    assert np.allclose(rec.gyr_bias_true, np.broadcast_to(sim.gyr_bias_true, sim.gyr.shape) + np.radians(1.0), atol=1e-12)
    r = CliRunner().invoke(main, ["run", str(out)])
    assert r.exit_code == 0 and "error vs reference" in r.output and "true (from the file)" in r.output, r.output


def test_a_simulated_file_scores_as_the_simulation_itself():
    """Two paths to the same numbers: the platform evaluated in memory (dcmimu benchmark
    platforms) and written by `dcmimu simulate`'s writer, read back and evaluated as a file
    (dcmimu benchmark files): the same inclination and, from the file's true-bias columns, the
    same bias error."""
    import tempfile

    from dcmimu import Params
    from dcmimu.experiments import recordings as rb
    from dcmimu.io import write_recording_csv
    from dcmimu.simulate.platforms import platform_recording

    sim = platform_recording("multirotor", 50.0, "consumer", seed=4, duration_s=40.0)
    est = {"d": rb.dcmimu_estimator(Params())}
    mem = rb.evaluate([rb.case_from_simulation("m", sim)], est).scores["m"]["d"]
    with tempfile.TemporaryDirectory() as d:
        f = pathlib.Path(d) / "m.csv"
        write_recording_csv(f, sim.t, sim.gyr, sim.acc, sim.temperature, sim.quat, sim.movement, sim.gyr_bias_true)
        case = rb.load_cases([f])[0]
    got = rb.evaluate([case], est).scores["m.csv"]["d"]
    assert case.bias_true is not None and np.isfinite(got.bias_error)
    assert abs(got.inclination - mem.inclination) < 1e-6 and abs(got.bias_error - mem.bias_error) < 1e-6

