"""Calibration on simulated devices with known parameters (docs/equations.md §7)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu import calibration as C
from dcmimu.cli import main
from dcmimu.errors import InputError
from dcmimu.simulate import DEVICE_B, measure, static_poses, turntable, warmup
from dcmimu.simulate.trajectories import SIX_POSES

G0 = 9.8189
DEV = DEVICE_B.replace(gyr_bias_rw=0.0)  # the random walk is not part of the temperature model


def _at(dev, kind, what, T):
    return np.asarray(getattr(dev, f"{kind}_{what}_slope")) * T + np.asarray(getattr(dev, f"{kind}_{what}_offset"))


def _six(T, seed=1):
    s = measure(static_poses(100.0, temperature_c=T), DEV, seed=seed, rate=100.0)
    segs = C.static_segments(s.gyr, s.acc, 100.0)
    return s, segs, C.six_position(np.array([s.acc[a:b].mean(0) for a, b in segs]), G0)


def test_static_segments_find_the_six_poses():
    s, segs, _ = _six(25.0)
    assert len(segs) == 6
    for (a, b), (roll, pitch) in zip(segs, SIX_POSES):
        assert not s.movement[a:b].any()  # truly static


def test_six_position_recovers_accelerometer_gain_and_bias():
    _, _, fit = _six(25.0)
    assert np.all(np.abs(fit.gain - _at(DEV, "acc", "gain", 25.0)) < 1e-3)
    assert np.all(np.abs(fit.bias - _at(DEV, "acc", "bias", 25.0)) < 0.01)
    assert np.all(np.abs(fit.residuals) < 0.01)


def test_gyro_regression_and_static_bias():
    s = measure(turntable(100.0), DEV, seed=2, rate=100.0)
    fit = C.gyro_fit(s.gyr, s.truth.rate)
    assert np.all(np.abs(np.degrees(fit.bias - _at(DEV, "gyr", "bias", 25.0))) < 0.01)
    assert np.all(np.abs(fit.gain - _at(DEV, "gyr", "gain", 25.0)) < 1e-3)
    still = measure(warmup(100.0, duration_s=120.0, t_start_c=25.0, t_end_c=25.0), DEV, seed=3, rate=100.0)
    b = C.gyro_bias_static(still.gyr)
    assert np.all(np.abs(np.degrees(b - _at(DEV, "gyr", "bias", 25.0))) < 0.01)


def test_two_temperature_strategy_recovers_the_slopes():
    cals = {}
    for T in (15.0, 35.0):
        _, _, fa = _six(T)
        sg = measure(turntable(100.0, temperature_c=T), DEV, seed=4, rate=100.0)
        fg = C.gyro_fit(sg.gyr, sg.truth.rate)
        cals[T] = C.Calibration(C.SensorCalibration.at(fg.bias, fg.gain), C.SensorCalibration.at(fa.bias, fa.gain))
    for kind in ("gyr", "acc"):
        sc = C.two_temperatures(getattr(cals[15.0], kind), 15.0, getattr(cals[35.0], kind), 35.0)
        for what in ("bias", "gain"):
            true = np.asarray(getattr(DEV, f"{kind}_{what}_slope"))
            assert np.all(np.abs(np.asarray(getattr(sc, f"{what}_slope")) - true) < 0.1 * np.abs(true)), (kind, what)


def test_warmup_strategy_recovers_the_slopes():
    runs = [measure(warmup(20.0, duration_s=900.0, tau_s=200.0, tilt_deg=rp), DEV, seed=10 + i, rate=20.0)
            for i, rp in enumerate(SIX_POSES)]
    poses = [(C.smooth_temperature(s.temperature), s.acc) for s in runs]
    acc, info = C.accel_from_warmups(poses, G0)
    assert info["t_hi"] - info["t_lo"] > 15
    true = np.asarray(DEV.acc_bias_slope)
    assert np.all(np.abs(np.asarray(acc.bias_slope) - true) < 0.1 * np.abs(true))
    gyr = C.gyro_from_warmup(np.concatenate([p[0] for p in poses]), np.vstack([s.gyr for s in runs]))
    true = np.asarray(DEV.gyr_bias_slope)
    assert np.all(np.abs(np.asarray(gyr.bias_slope) - true) < 0.1 * np.abs(true))


def test_file_round_trip_and_apply_give_the_true_values_back(tmp_path):
    dev = DEV.replace(gyr_noise=0.0, acc_noise=0.0, gyr_lsb=0.0, acc_lsb=0.0)
    p = dev.calibration_parameters()
    cal = C.Calibration(C.SensorCalibration(**p["gyr"]), C.SensorCalibration(**p["acc"]), {"source": "truth"})
    C.save(cal, tmp_path / "cal.json")
    back = C.load(tmp_path / "cal.json")
    assert back == cal
    s = measure(warmup(10.0, duration_s=600.0, tilt_deg=(30.0, -20.0)), dev, rate=10.0)
    g, a = back.apply(s.gyr, s.acc, s.temperature)
    assert np.allclose(g, s.truth.rate, atol=1e-12) and np.allclose(a, s.truth.f_body, atol=1e-12)


def test_smoothing_is_a_centred_moving_average():
    T = np.arange(1000.0)
    sm = C.smooth_temperature(T, 501)
    assert np.allclose(sm[300:700], T[300:700])  # linear data: unchanged away from the ends
    noisy = 25 + np.random.default_rng(0).normal(0, 0.5, 5000)
    assert np.std(C.smooth_temperature(noisy)) < 0.05


def test_bad_input_is_explained(tmp_path):
    _, segs, _ = _six(25.0)
    s, _, _ = _six(25.0)
    means = np.array([s.acc[a:b].mean(0) for a, b in segs])
    with pytest.raises(InputError, match="at least 6 static poses"):
        C.six_position(means[:5], G0)
    with pytest.raises(InputError, match=r"-z up"):
        C.six_position(np.vstack([means[[0, 2, 3, 4, 5]], means[0] + 0.01]), G0)
    sc = C.SensorCalibration()
    with pytest.raises(InputError, match="too small a span"):
        C.two_temperatures(sc, 25.0, sc, 25.5)
    with pytest.raises(InputError, match="too small for a slope"):
        C.warmup_lines(np.full(100, 25.0), np.zeros((100, 3)))
    dep = C.Calibration(C.SensorCalibration(bias_slope=(1e-4, 0, 0)), C.SensorCalibration())
    with pytest.raises(InputError, match="no temperature"):
        dep.apply(np.zeros((3, 3)), np.tile([0.0, 0.0, 9.81], (3, 1)))
    d = json.loads(json.dumps(C.files.to_dict(dep)))
    d["units"]["gyr"] = "deg/s"
    (tmp_path / "deg.json").write_text(json.dumps(d))
    with pytest.raises(InputError, match="refit the calibration"):
        C.load(tmp_path / "deg.json")
    with pytest.raises(InputError, match="too few samples"):
        C.gyro_fit(np.zeros((100, 3)), np.zeros((100, 3)))
    ok = C.Calibration()
    with pytest.raises(InputError, match="made for m/s"):
        ok.apply(np.zeros((50, 3)), np.tile([0.0, 0.0, 1.0], (50, 1)))  # data in g
    with pytest.raises(InputError, match="deg/s"):
        ok.apply(np.full((50, 3), 100.0), np.tile([0.0, 0.0, 9.81], (50, 1)))


def test_calibrate_commands_end_to_end(tmp_path):
    r = CliRunner()
    ok = lambda res: res.exit_code == 0 or pytest.fail(res.output)  # noqa: E731
    ok(r.invoke(main, ["simulate", "poses", "-o", str(tmp_path / "p.csv"), "--rate", "100"]))
    ok(r.invoke(main, ["simulate", "turntable", "-o", str(tmp_path / "t.csv"), "--rate", "100"]))
    res = r.invoke(main, ["calibrate", "accel", str(tmp_path / "p.csv"), "-o", str(tmp_path / "c.json")])
    ok(res)
    assert "6 static poses" in res.output and "|a|-g0" in res.output
    res = r.invoke(main, ["calibrate", "gyro", str(tmp_path / "t.csv"), "--base", str(tmp_path / "c.json"),
                          "-o", str(tmp_path / "c.json")])
    ok(res)
    cal = C.load(tmp_path / "c.json")
    assert np.all(np.abs(np.asarray(cal.acc.gain_offset) - _at(DEVICE_B, "acc", "gain", 25.0)) < 1e-3)
    assert np.all(np.abs(np.degrees(np.asarray(cal.gyr.bias_offset) - _at(DEVICE_B, "gyr", "bias", 25.0))) < 0.05)
    res = r.invoke(main, ["run", str(tmp_path / "p.csv"), "--calibration", str(tmp_path / "c.json"),
                          "-o", str(tmp_path / "o.csv")])
    ok(res)
    # missing temperature column -> a clear error, not a traceback
    (tmp_path / "nt.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + "\n".join(
        f"{k / 100},0,0,0,0,0,9.81" for k in range(2000)))
    res = r.invoke(main, ["calibrate", "temperature", str(tmp_path / "nt.csv"), "-o", str(tmp_path / "x.json")])
    assert res.exit_code == 2 and "no temperature column" in res.output
    res = r.invoke(main, ["calibrate", "accel", str(tmp_path / "nt.csv"), "-o", str(tmp_path / "x.json")])
    assert res.exit_code == 2 and "at least 6 static poses" in res.output
    res = r.invoke(main, ["calibrate", "gyro", str(tmp_path / "nt.csv"), "-o", str(tmp_path / "x.json")])
    assert res.exit_code == 2 and "--static" in res.output


def test_workflows_are_library_functions_the_cli_only_prints(tmp_path):
    """calibration.workflows turns recordings into a Calibration without the command line, and
    `dcmimu calibrate accel` writes the same file."""
    from dcmimu.calibration import workflows
    from dcmimu.io import read, write_recording_csv

    s = measure(static_poses(100.0, temperature_c=25.0), DEV, seed=1, rate=100.0)
    p = tmp_path / "poses.csv"
    write_recording_csv(p, s.t, s.gyr, s.acc, temperature=s.temperature)
    rep = workflows.accel_six_position([(str(p), read(p))], G0)
    assert len(rep.poses) == 6 and rep.temperatures
    assert np.all(np.abs(np.asarray(rep.calibration.acc.gain_offset) - _at(DEV, "acc", "gain", 25.0)) < 1e-3)
    out = tmp_path / "cal.json"
    assert CliRunner().invoke(main, ["calibrate", "accel", str(p), "-o", str(out)]).exit_code == 0
    assert C.load(out).acc == rep.calibration.acc
    with pytest.raises(InputError, match="no reference orientation"):
        workflows.gyro([(str(p), read(p))])
