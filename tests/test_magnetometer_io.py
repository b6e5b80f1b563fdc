"""The magnetometer in files and on the command line: readers (CSV units, BROAD, ULog, ROS),
time alignment, hard/soft-iron calibration with known truth, calibration files, `dcmimu run`
and `dcmimu calibrate mag`."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu import InputError, calibration, estimate
from dcmimu.cli import main
from dcmimu.experiments.demo import sample_path
from dcmimu.experiments.metrics import rmse
from dcmimu.io import read
from dcmimu.io.readers import align_to_imu
from dcmimu.simulate import simulate
from dcmimu.simulate.magnetic import earth_field, measure_mag
from tests.test_io_formats import T0_US, _motion, _sc_rows, _write_bag
from tests.ulog_writer import SENSOR_COMBINED, write_ulog

# a soft iron that is symmetric and near identity, and a hard iron of a few tens of µT
SOFT = np.array([[1.08, 0.04, -0.02], [0.04, 0.93, 0.05], [-0.02, 0.05, 1.01]])
HARD = np.array([12.0, -7.5, 20.0])


@pytest.fixture(scope="module")
def turning():
    """Two minutes of turning through every orientation with an iron-laden magnetometer, and its truth."""
    sim = simulate(120.0, 100.0, motion="rotation", max_rate_deg_s=180.0, seed=4, rest_s=1.0)
    return sim, measure_mag(sim.truth, hard_iron=HARD, soft_iron=SOFT, noise_uT=0.3, seed=5)


def _write_csv(path, sim, mag, unit_hdr="uT", scale=1.0):
    cols = np.column_stack([sim.t, sim.gyr, sim.acc, mag * scale])
    hdr = f"t,gx,gy,gz,ax,ay,az,mx ({unit_hdr}),my ({unit_hdr}),mz ({unit_hdr})"
    np.savetxt(path, cols, delimiter=",", header=hdr, comments="", fmt="%.9g")


def test_align_to_imu_puts_each_sample_once_at_or_after_its_time():
    t_imu = np.arange(10) * 0.01
    t_mag = np.array([-0.5, 0.0, 0.025, 0.031, 0.07, 0.2])
    m = np.arange(18.0).reshape(6, 3)
    out = align_to_imu(t_imu, t_mag, m)
    assert np.isnan(out[1]).all() and np.isnan(out[2]).all()
    np.testing.assert_array_equal(out[0], m[1])
    np.testing.assert_array_equal(out[3], m[2])      # 0.025 -> the sample at 0.03
    np.testing.assert_array_equal(out[4], m[3])      # 0.031 -> 0.04
    np.testing.assert_array_equal(out[7], m[4])
    assert np.isfinite(out).all(axis=1).sum() == 4   # before and after the IMU's span: dropped


def test_csv_magnetometer_columns_and_units(tmp_path, turning):
    sim, mr = turning
    p = tmp_path / "m.csv"
    _write_csv(p, sim, mr.mag, "gauss", scale=0.01)
    rec = read(p)
    np.testing.assert_allclose(rec.mag, mr.mag, rtol=1e-6, atol=1e-6)   # gauss -> µT
    assert "magnetometer in gauss" in rec.source
    with pytest.raises(InputError, match="header says"):
        read(p, mag_unit="uT")
    q = tmp_path / "nomag.csv"
    np.savetxt(q, np.column_stack([sim.t, sim.gyr, sim.acc]), delimiter=",", header="t,gx,gy,gz,ax,ay,az",
               comments="", fmt="%.9g")
    assert read(q).mag is None
    with pytest.raises(InputError, match="no magnetometer columns"):
        read(q, mag_unit="uT")


def test_broad_excerpt_ships_its_magnetometer():
    rec = read(sample_path())
    assert rec.mag is not None and rec.mag.shape == rec.gyr.shape
    assert 40 < np.median(np.linalg.norm(rec.mag, axis=1)) < 50      # µT, Berlin
    res = estimate(rec.gyr, rec.acc, rate=rec.rate, mag=rec.mag)
    e = rmse(res.quat, rec.ref_quat, rec.movement, remove_heading="none")
    assert e.heading < 2.0   # absolute heading against the optical reference (measured 1.07)


@pytest.mark.parametrize("topic", ["vehicle_magnetometer", "sensor_mag"])
def test_ulog_magnetometer_is_converted_to_flu_microtesla(tmp_path, topic):
    pytest.importorskip("pyulog")
    g, a = _motion()
    p = tmp_path / "mag.ulg"
    mag_frd = np.array([0.2, -0.05, 0.4])  # gauss, FRD
    fields = [("uint64_t", "timestamp")] + ([("float[3]", "magnetometer_ga")] if topic == "vehicle_magnetometer"
                                            else [("float", "x"), ("float", "y"), ("float", "z")])
    rows = [(T0_US + 20_000 * k + 1_000, *mag_frd) for k in range(25)]  # 50 Hz beside the 200 Hz IMU
    write_ulog(p, {"sensor_combined": (SENSOR_COMBINED, _sc_rows(g, a)), topic: (fields, rows)})
    rec = read(p)
    have = np.isfinite(rec.mag).all(axis=1)
    assert have.sum() == 25
    np.testing.assert_allclose(rec.mag[have][0], [20.0, 5.0, -40.0], rtol=1e-6)  # ×100, y and z negated
    assert f"magnetometer {topic}" in rec.source


@pytest.mark.parametrize("version", [1, 2])
def test_ros_magnetic_field_topic(tmp_path, version):
    rosbags = pytest.importorskip("rosbags")  # noqa: F841
    from rosbags.typesys import Stores, get_typestore

    g, a = _motion()
    path = tmp_path / ("m.bag" if version == 1 else "m_bag2")
    t0, step = _write_bag(path, version, {"/imu/data": (g, a)})
    # add a MagneticField topic at a quarter of the rate (tesla)
    ts = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    MF = ts.types["sensor_msgs/msg/MagneticField"]
    Header, Time, Vec = (ts.types[k] for k in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time",
                                               "geometry_msgs/msg/Vector3"))
    path2 = tmp_path / ("m2.bag" if version == 1 else "m2_bag2")
    if version == 1:
        from rosbags.rosbag1 import Reader, Writer
    else:
        from rosbags.rosbag2 import Reader, Writer
    with Reader(path) as r, (Writer(path2) if version == 1 else Writer(path2, version=8)) as w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts) for c in r.connections}
        for c, t, raw in r.messages():
            w.write(conns[c.id], t, raw)
        mc = w.add_connection("/imu/mag", "sensor_msgs/msg/MagneticField", typestore=ts)
        for k in range(0, len(g), 4):
            s = t0 + k * step
            hdr = Header(stamp=Time(sec=s // 10**9, nanosec=s % 10**9), frame_id="imu") if version == 2 else \
                Header(seq=k, stamp=Time(sec=s // 10**9, nanosec=s % 10**9), frame_id="imu")
            msg = MF(header=hdr, magnetic_field=Vec(x=2e-5, y=-1e-5, z=-4e-5), magnetic_field_covariance=np.zeros(9))
            w.write(mc, s, ts.serialize_ros1(msg, MF.__msgtype__) if version == 1 else ts.serialize_cdr(msg, MF.__msgtype__))
    rec = read(path2)
    have = np.isfinite(rec.mag).all(axis=1)
    assert have.sum() == len(range(0, len(g), 4)) and have[0] and not have[1]
    np.testing.assert_allclose(rec.mag[0], [20.0, -10.0, -40.0], rtol=1e-6)


def test_ellipsoid_fit_recovers_known_iron(turning):
    sim, mr = turning
    fit = calibration.ellipsoid_fit(mr.mag)
    assert not fit.hard_iron_only and fit.coverage > 0.15
    np.testing.assert_allclose(fit.calibration.hard_iron, HARD, atol=0.3)
    WA = np.asarray(fit.calibration.soft_iron) @ SOFT
    np.testing.assert_allclose(WA / WA[0, 0], np.eye(3), atol=0.01)  # undoes the soft iron (up to scale)
    assert fit.spread_after < 0.01 < fit.spread_before
    # the heading with the calibration is far better than without
    raw = estimate(sim.gyr, sim.acc, t=sim.t, mag=mr.mag)
    cal = estimate(sim.gyr, sim.acc, t=sim.t, mag=fit.calibration.apply(mr.mag))
    e_raw = rmse(raw.quat, sim.quat, remove_heading="none").heading
    e_cal = rmse(cal.quat, sim.quat, remove_heading="none").heading
    assert e_cal < 0.6 and e_raw > 3 * e_cal


def test_ellipsoid_fit_needs_turns_about_every_axis():
    # a magnetometer turned about z only: directions in a cone, no soft iron possible
    t = np.linspace(0, 60, 3000)
    b = earth_field()
    m = np.column_stack([b[1] * np.cos(t), b[1] * np.sin(t), np.full_like(t, b[2])])
    with pytest.raises(InputError, match="too few directions"):
        calibration.ellipsoid_fit(m)


def test_calibration_files_version_2_and_version_1(tmp_path, turning):
    _, mr = turning
    fit = calibration.ellipsoid_fit(mr.mag)
    cal = calibration.Calibration(mag=fit.calibration)
    p = tmp_path / "c.json"
    calibration.save(cal, p)
    d = json.loads(p.read_text())
    assert d["version"] == 2 and d["units"]["mag"] == "uT"
    back = calibration.load(p)
    np.testing.assert_allclose(back.apply_mag(mr.mag), cal.apply_mag(mr.mag), rtol=1e-12)
    d1 = {k: v for k, v in d.items() if k != "mag"}
    d1["version"] = 1
    d1["units"] = {k: v for k, v in d["units"].items() if k != "mag"}
    p1 = tmp_path / "v1.json"
    p1.write_text(json.dumps(d1))
    old = calibration.load(p1)
    assert old.mag is None and np.array_equal(old.apply_mag(mr.mag), mr.mag)
    d["mag"]["soft_iron"] = [[1, 0], [0, 1]]
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match="soft_iron"):
        calibration.load(p)


def test_cli_run_uses_the_magnetometer_and_calibrate_mag(tmp_path, turning):
    sim, mr = turning
    csv = tmp_path / "turn.csv"
    _write_csv(csv, sim, mr.mag)
    r = CliRunner().invoke(main, ["calibrate", "mag", str(csv), "-o", str(tmp_path / "cal.json"),
                                  "--plot", str(tmp_path / "fit.png")])
    assert r.exit_code == 0, r.output
    assert "hard iron [uT]: +12.0" in r.output and (tmp_path / "fit.png").stat().st_size > 0
    out_raw, out_cal = tmp_path / "raw.csv", tmp_path / "cal.csv"
    r = CliRunner().invoke(main, ["run", str(csv), "-o", str(out_raw)])
    assert r.exit_code == 0 and "magnetometer:" in r.output, r.output
    r = CliRunner().invoke(main, ["run", str(csv), "-o", str(out_cal), "--calibration", str(tmp_path / "cal.json")])
    assert r.exit_code == 0, r.output
    hdr = out_cal.read_text().splitlines()[0].split(",")
    assert "heading_std_deg" in hdr and "mag_status" in hdr
    yaw_cal = np.loadtxt(out_cal, delimiter=",", skiprows=1, usecols=hdr.index("yaw_deg"))
    from dcmimu.orientation import euler_from_quat
    true_yaw = np.degrees(euler_from_quat(sim.quat)[:, 2])
    err = np.abs((yaw_cal - true_yaw + 180) % 360 - 180)
    assert np.sqrt(np.mean(err[sim.t > 10] ** 2)) < 1.0
    r = CliRunner().invoke(main, ["run", str(csv), "--no-mag"])
    assert r.exit_code == 0 and "magnetometer:" not in r.output
    nomag = tmp_path / "nomag.csv"
    np.savetxt(nomag, np.column_stack([sim.t, sim.gyr, sim.acc]), delimiter=",", header="t,gx,gy,gz,ax,ay,az",
               comments="", fmt="%.9g")
    r = CliRunner().invoke(main, ["run", str(nomag), "--mag"])
    assert r.exit_code == 2 and "but this file has none" in r.output
    r = CliRunner().invoke(main, ["calibrate", "mag", str(nomag), "-o", str(tmp_path / "x.json")])
    assert r.exit_code == 2 and "no magnetometer" in r.output
    r = CliRunner().invoke(main, ["run", str(csv), "--declination", "500"])
    assert r.exit_code == 2


def test_benchmark_broad_9d_on_the_shipped_excerpt(tmp_path):
    import shutil

    shutil.copy(sample_path(), tmp_path / "02_excerpt.h5")
    r = CliRunner().invoke(main, ["benchmark", "broad", str(tmp_path), "--9d", "--estimators", "dcmimu,dcmimu-smooth",
                                  "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert "9-axis: total / heading / inclination" in r.output
    row = next(ln for ln in r.output.splitlines() if ln.startswith("02_excerpt"))
    total, heading, incl = (float(v) for v in row.split()[1].split("/"))
    assert total < 2.0 and incl < 0.5 and heading <= total
    rows = json.loads((tmp_path / "out" / "benchmark.json").read_text())
    assert any(r_["estimator"] == "dcmimu-smooth" for r_ in (rows["rows"] if isinstance(rows, dict) else rows))


def test_a_large_csv_streamed_in_chunks_uses_the_magnetometer_the_same_way(tmp_path, monkeypatch, turning):
    pytest.importorskip("pyarrow")
    import csv as _csv

    from dcmimu import batch as bt
    from dcmimu.io import stream

    sim, mr = turning
    p = tmp_path / "big.csv"
    _write_csv(p, sim, mr.mag)
    whole = bt.process_file(p, tmp_path / "whole.csv")
    monkeypatch.setattr(bt, "STREAM_BYTES", 0)
    real = stream.csv_chunks

    def small_chunks(*a, **kw):
        kw["chunk_rows"] = 1700
        yield from real(*a, **kw)

    monkeypatch.setattr(stream, "csv_chunks", small_chunks)
    part = bt.process_file(p, tmp_path / "part.csv")
    assert part.result is None and part.summary["mag_samples"] == whole.summary["mag_samples"] == len(sim.t)
    a = list(_csv.DictReader(open(tmp_path / "whole.csv")))
    b = list(_csv.DictReader(open(tmp_path / "part.csv")))
    assert list(a[0]) == list(b[0]) and "mag_status" in a[0]
    for ra, rb in zip(a[::89], b[::89]):
        for k in ra:
            assert abs(float(ra[k]) - float(rb[k])) <= 1e-5 * max(1.0, abs(float(ra[k]))), k  # float32 text


def test_magnetometer_columns_of_zeros_and_a_sensor_that_never_turns(tmp_path):
    t = np.arange(300) * 0.01
    g, a = np.zeros((300, 3)), np.tile([0.0, 0.0, 9.81], (300, 1))
    for name, m in (("zero.csv", np.zeros((300, 3))), ("still.csv", np.tile([20.0, 0.0, -40.0], (300, 1)))):
        np.savetxt(tmp_path / name, np.column_stack([t, g, a, m]), delimiter=",",
                   header="t,gx,gy,gz,ax,ay,az,mx,my,mz", comments="")
    r = CliRunner().invoke(main, ["run", str(tmp_path / "zero.csv")])
    assert r.exit_code == 0 and "no usable sample" in r.output and "magnetometer:" not in r.output
    r = CliRunner().invoke(main, ["run", str(tmp_path / "zero.csv"), "--mag"])
    assert r.exit_code == 2 and "no usable sample" in r.output
    r = CliRunner().invoke(main, ["run", str(tmp_path / "still.csv")])
    assert r.exit_code == 0 and "magnetometer:" in r.output
    r = CliRunner().invoke(main, ["calibrate", "mag", str(tmp_path / "still.csv"), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 2 and "too few directions" in r.output


def test_units_as_suffixes_of_column_names(tmp_path):
    """An Arduino-style log: time_ms, ax_g .. gz_dps, mx_mG: every unit from the names."""
    n = 200
    t = np.arange(n) * 0.01
    gyr = np.tile([0.1, -0.2, 0.3], (n, 1))            # rad/s
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))          # m/s^2
    mag = np.tile([20.0, 5.0, -40.0], (n, 1))           # uT
    cols = np.column_stack([t * 1000, acc / 9.80665, np.degrees(gyr), mag * 10.0])
    p = tmp_path / "ard.csv"
    np.savetxt(p, cols, delimiter=",", comments="", fmt="%.9g",
               header="time_ms,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps,mx_mG,my_mG,mz_mG")
    rec = read(p)
    np.testing.assert_allclose(rec.gyr, gyr, rtol=1e-7)
    np.testing.assert_allclose(rec.acc, acc, rtol=1e-7)
    np.testing.assert_allclose(rec.mag, mag, rtol=1e-7)
    np.testing.assert_allclose(rec.t, t, atol=1e-12)
    assert "deg/s" in rec.source and "magnetometer in mG" in rec.source


def test_a_magnetometer_on_other_axes_is_noticed_and_can_be_turned(tmp_path, turning):
    """An MPU-9250's magnetometer reports x and y swapped and z reversed: run says so and
    names the fix; --mag-axes applies it."""
    from dcmimu import heading as H

    sim, _ = turning
    mr = measure_mag(sim.truth, seed=5)
    A = H.parse_axes("y,x,-z")              # IMU axes from the magnetometer's
    raw = mr.mag @ np.linalg.inv(A).T       # what the magnetometer itself reports
    p = tmp_path / "mpu.csv"
    _write_csv(p, sim, raw)
    r = CliRunner().invoke(main, ["run", str(p)])
    assert r.exit_code == 0 and "axes fit the IMU" in r.output and "--mag-axes y,x,-z" in r.output, r.output
    out = tmp_path / "fixed.csv"
    r = CliRunner().invoke(main, ["run", str(p), "--mag-axes", "y,x,-z", "-o", str(out)])
    assert r.exit_code == 0 and "axes fit the IMU" not in r.output, r.output
    hdr = out.read_text().splitlines()[0].split(",")
    status = np.loadtxt(out, delimiter=",", skiprows=1, usecols=hdr.index("mag_status"))
    assert (status == H.MAG_USED).mean() > 0.9
    r = CliRunner().invoke(main, ["run", str(p), "--mag-axes", "y,y,z"])
    assert r.exit_code == 2 and "x, y and z once each" in r.output
    best, ratio = H.axes_check(estimate(sim.gyr, sim.acc, t=sim.t).quat, mr.mag, sim.dt)
    assert np.array_equal(best, np.eye(3)) and ratio == 1.0   # the right axes: nothing to say
