"""Real logs in, results out: ULog, ROS 1/2 bags, MAT, frames, exact timestamps, Parquet."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

import dcmimu
from dcmimu.simulate import simulate
from dcmimu.cli import main
from dcmimu.errors import DcmimuWarning, InputError
from dcmimu.io import read, to_dataframe, write_csv
from dcmimu.orientation import FRAMES, quat_from_euler, to_frame
from tests.ulog_writer import SENSOR_COMBINED, VEHICLE_IMU, write_ulog

N = 600
T0_US = 12_345_678


def _motion():
    s = simulate(N / 200.0, 200.0, seed=3, rest_s=1.0)
    return s.gyr, s.acc


def _sc_rows(gyr, acc, step_us=5000, t0=T0_US):
    # PX4 FRD: flip y and z of dcmimu's FLU samples
    f = np.array([1, -1, -1])
    return [(t0 + k * step_us, *(gyr[k] * f), 5000, 0, *(acc[k] * f), 5000) for k in range(len(gyr))]


@pytest.fixture
def ulog_file(tmp_path):
    pytest.importorskip("pyulog")
    g, a = _motion()
    p = tmp_path / "flight.ulg"
    write_ulog(p, {"sensor_combined": (SENSOR_COMBINED, _sc_rows(g, a))})
    return p, g, a


def test_ulog_sensor_combined(ulog_file):
    p, g, a = ulog_file
    rec = read(p)
    assert np.allclose(rec.gyr, g, atol=1e-6) and np.allclose(rec.acc, a, atol=1e-5)  # float32 in the log
    assert rec.t_ns[0] == T0_US * 1000 and np.all(np.diff(rec.t_ns) == 5_000_000)
    assert "FRD" in rec.source
    # at rest the accelerometer reads +g upwards after the axis conversion
    assert rec.acc[0, 2] > 9


def test_ulog_vehicle_imu_fallback(tmp_path):
    pytest.importorskip("pyulog")
    g, a = _motion()
    f = np.array([1, -1, -1])
    rows = [(T0_US + k * 5000, T0_US + k * 5000, *(g[k] * f * 0.005), *(a[k] * f * 0.005), 5000, 5000)
            for k in range(N)]
    p = tmp_path / "imu.ulg"
    write_ulog(p, {"vehicle_imu": (VEHICLE_IMU, rows)})
    rec = read(p)
    assert np.allclose(rec.gyr, g, atol=1e-4) and np.allclose(rec.acc, a, atol=1e-3)


def test_malformed_ulogs_name_the_file_and_the_problem(tmp_path, ulog_file):
    p, g, a = ulog_file
    data = p.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) // 2 + 3])
    with pytest.warns(DcmimuWarning, match=r"cut\.ulg: the ULog file is truncated"):
        half = read(cut)  # a crash log: the part before the cut is kept
    assert 0.4 * N < len(half) < 0.6 * N and np.allclose(half.gyr, g[: len(half)], atol=1e-6)
    other = tmp_path / "other.ulg"
    write_ulog(other, {"battery_status": ([("uint64_t", "timestamp"), ("float", "voltage_v")],
                                          [(k * 1000, 12.0) for k in range(10)])})
    with pytest.raises(InputError, match=r"other\.ulg: no sensor_combined or vehicle_imu"):
        read(other)
    with pytest.raises(InputError, match="no topic 'vehicle_imu'"):
        read(p, topic="vehicle_imu")
    with pytest.raises(InputError, match="has instance\\(s\\) 0, not 1"):
        read(p, topic="sensor_combined:1")
    assert len(read(p, topic="sensor_combined:0")) == N
    nofield = tmp_path / "nofield.ulg"
    write_ulog(nofield, {"sensor_combined": ([("uint64_t", "timestamp"), ("float[3]", "gyro_rad")],
                                             [(k * 1000, 0.0, 0.0, 0.0) for k in range(10)])})
    with pytest.raises(InputError, match=r"lacks field\(s\) accelerometer_m_s2\[0\]"):
        read(nofield)
    back = tmp_path / "back.ulg"
    rows = _sc_rows(g, a)
    rows[100], rows[101] = rows[101], rows[100]
    write_ulog(back, {"sensor_combined": (SENSOR_COMBINED, rows)})
    with pytest.raises(InputError, match=r"back\.ulg: sensor_combined timestamps do not increase at sample 102"):
        read(back)
    bad = tmp_path / "junk.ulg"
    bad.write_bytes(b"not a ulog at all, just text\n" * 10)
    with pytest.raises(InputError, match=r"junk\.ulg: not a readable ULog"):
        read(bad)


def _write_bag(path, version, msgs_per_topic, t0_ns=1_700_000_000_123_456_789, step_ns=5_000_000, swap=None, ori=None):
    rosbags = pytest.importorskip("rosbags")  # noqa: F841
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    Imu = ts.types["sensor_msgs/msg/Imu"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Quat = ts.types["geometry_msgs/msg/Quaternion"]
    Vec = ts.types["geometry_msgs/msg/Vector3"]
    if version == 1:
        from rosbags.rosbag1 import Writer
        w = Writer(path)
    else:
        from rosbags.rosbag2 import Writer
        w = Writer(path, version=8)
    with w:
        for topic, (g, a) in msgs_per_topic.items():
            conn = w.add_connection(topic, "sensor_msgs/msg/Imu", typestore=ts)
            for k in range(len(g)):
                bag_time = stamp = t0_ns + k * step_ns
                if swap is not None and k in swap:  # header stamps out of order, bag times in order
                    stamp = t0_ns + swap[1 - swap.index(k)] * step_ns
                hdr = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="imu") if version == 2 else \
                    Header(seq=k, stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="imu")
                q = (1.0, 0.0, 0.0, 0.0) if ori is None else ori[k]  # w x y z
                msg = Imu(header=hdr, orientation=Quat(x=q[1], y=q[2], z=q[3], w=q[0]),
                          orientation_covariance=np.full(9, -1.0) if ori is None else np.zeros(9),
                          angular_velocity=Vec(x=g[k, 0], y=g[k, 1], z=g[k, 2]),
                          angular_velocity_covariance=np.zeros(9),
                          linear_acceleration=Vec(x=a[k, 0], y=a[k, 1], z=a[k, 2]),
                          linear_acceleration_covariance=np.zeros(9))
                data = ts.serialize_ros1(msg, "sensor_msgs/msg/Imu") if version == 1 else \
                    ts.serialize_cdr(msg, "sensor_msgs/msg/Imu")
                w.write(conn, bag_time, data)
    return t0_ns, step_ns


@pytest.mark.parametrize("version", [1, 2])
def test_ros_bags(tmp_path, version):
    g, a = _motion()
    path = tmp_path / ("imu.bag" if version == 1 else "imu_bag2")
    t0, step = _write_bag(path, version, {"/imu/data": (g, a)})
    rec = read(path)
    assert np.allclose(rec.gyr, g) and np.allclose(rec.acc, a)
    assert rec.t_ns[0] == t0 and np.all(np.diff(rec.t_ns) == step)  # exact nanoseconds
    two = tmp_path / ("two.bag" if version == 1 else "two_bag2")
    _write_bag(two, version, {"/imu/a": (g, a), "/imu/b": (g, a)})
    with pytest.raises(InputError, match="several IMU topics"):
        read(two)
    assert np.allclose(read(two, topic="/imu/b").gyr, g)
    with pytest.raises(InputError, match="no sensor_msgs/Imu topic '/nope'"):
        read(two, topic="/nope")


def test_mat_files(tmp_path):
    import scipy.io

    g, a = _motion()
    q = np.tile([1.0, 0, 0, 0], (N, 1))
    scipy.io.savemat(tmp_path / "trial.mat", dict(imu_gyr=g, imu_acc=a, opt_quat=q, sampling_rate=200.0,
                                                  movement=np.ones((N, 1), dtype=np.uint8)))
    rec = read(tmp_path / "trial.mat")
    assert np.array_equal(rec.gyr, g) and rec.rate == 200.0 and rec.movement.all()
    scipy.io.savemat(tmp_path / "bad.mat", dict(x=g))
    with pytest.raises(InputError, match="lacks variable"):
        read(tmp_path / "bad.mat")


def test_frames_are_the_documented_fixed_rotations():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    q = quat_from_euler(rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20), rng.uniform(-3, 3, 20))
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    M = {"nwu": np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]]), "ned": np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])}
    B = {"nwu": np.eye(3), "ned": np.diag([1.0, -1.0, -1.0])}
    for f in ("nwu", "ned"):
        out = to_frame(q, f)
        Ro = Rotation.from_quat(out[:, [1, 2, 3, 0]]).as_matrix()
        assert np.allclose(Ro, M[f] @ R @ B[f].T, atol=1e-12)
        assert np.all(out[:, 0] >= 0)
    assert np.allclose(to_frame(q, "enu"), q * np.sign(q[:, :1]))
    assert set(FRAMES) == {"enu", "nwu", "ned"}
    # level with its x axis along ENU x (east): in NED/FRD it is level with yaw +90 deg (facing east)
    assert np.allclose(to_frame(np.array([[1.0, 0, 0, 0]]), "ned"), [[math.sqrt(0.5), 0, 0, math.sqrt(0.5)]])


def test_result_interop_and_exact_timestamps(tmp_path):
    g, a = _motion()
    res = dcmimu.estimate(g, a, rate=200.0)
    rot = res.rotation()
    assert np.allclose(rot.as_matrix()[:, 2, :], res.dcm, atol=1e-12)  # the bottom row is the DCM vector
    t_ns = 1_700_000_000_000_000_001 + np.arange(N, dtype=np.int64) * 5_000_000
    text = write_csv(None, res, t_ns=t_ns, quat_order="xyzw", frame="ned")
    head, first = text.splitlines()[:2]
    assert head.startswith("time_ns,roll_deg,pitch_deg,yaw_deg,qx,qy,qz,qw,")
    assert first.split(",")[0] == "1700000000000000001"
    df = to_dataframe(res, t_ns=t_ns)
    assert df["time_ns"].to_numpy()[-1] == t_ns[-1] and len(df) == N
    assert np.allclose(res.to_dataframe()["qw"], res.quat[:, 0])
    t = np.cumsum(np.full(N, 1 / 200.0))
    back = np.loadtxt(write_csv(None, res, t=t).splitlines()[1:], delimiter=",")
    assert np.array_equal(back[:, 0], t)  # seconds round-trip bit for bit


def test_parquet_and_cli_options(tmp_path):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    g, a = _motion()
    path = tmp_path / "in.csv"
    t_us = 5_000_000 + np.arange(N) * 5000
    lines = ["t_us,gx,gy,gz,ax,ay,az"] + [f"{t_us[k]}," + ",".join(f"{v:.17g}" for v in (*g[k], *a[k]))
                                          for k in range(N)]
    path.write_text("\n".join(lines))
    out = tmp_path / "o.parquet"
    r = CliRunner().invoke(main, ["run", str(path), "--time-unit", "us", "--frame", "ned", "-o", str(out)])
    assert r.exit_code == 0, r.output
    tab = pq.read_table(out).to_pandas()
    assert tab["time_ns"].iloc[0] == 5_000_000_000 and len(tab) == N
    r = CliRunner().invoke(main, ["run", str(path), "--time-unit", "us", "--topic", "/imu"])
    assert r.exit_code == 2 and "topic applies to ULog and ROS bag files only (CLI: --topic)" in r.output


def test_missing_extras_say_what_to_install(tmp_path, monkeypatch, ulog_file):
    import sys

    p, _, _ = ulog_file
    monkeypatch.setitem(sys.modules, "pyulog", None)
    with pytest.raises(InputError, match=r"pip install 'dcmimu\[ulog\]'"):
        read(p)
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    (tmp_path / "x.bag").write_bytes(b"#ROSBAG V2.0\n")
    with pytest.raises(InputError, match=r"pip install 'dcmimu\[ros\]'"):
        read(tmp_path / "x.bag")


def test_malformed_bags(tmp_path):
    g, a = _motion()
    path = tmp_path / "imu.bag"
    _write_bag(path, 1, {"/imu/data": (g, a)})
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.bag"):
        read(cut)
    back = tmp_path / "back_bag2"
    _write_bag(back, 2, {"/imu/data": (g[:50], a[:50])}, swap=[10, 11])
    with pytest.raises(InputError, match=r"stamps do not increase at message 12"):
        read(back)


@pytest.mark.parametrize("version", [1, 2])
def test_ros_bag_orientation_becomes_the_reference(tmp_path, version):
    """The Imu messages' own orientation (REP 145: covariance[0] = -1 means none) is read as
    the recording's reference, normalised; without one there is no reference."""
    g, a = _motion()
    q = quat_from_euler(np.linspace(0, 0.3, len(g)), np.zeros(len(g)), np.linspace(0, 2.0, len(g))) * 2.0
    path = tmp_path / ("ref.bag" if version == 1 else "ref_bag2")
    _write_bag(path, version, {"/imu/data": (g, a)}, ori=q)
    rec = read(path)
    assert np.allclose(rec.ref_quat, q / 2.0, atol=1e-12)
    plain = tmp_path / ("plain.bag" if version == 1 else "plain_bag2")
    _write_bag(plain, version, {"/imu/data": (g, a)})
    assert read(plain).ref_quat is None


def test_ulog_vehicle_attitude_becomes_the_reference(tmp_path):
    """PX4's vehicle_attitude (FRD body -> NED) is converted to FLU -> ENU and interpolated to
    the IMU samples: level and facing north is a +90 deg turn about ENU z; a roll to the right
    (+20 deg about FRD x, right side down) is the same rotation in FLU (+20 deg about x
    forward: the left side, y, goes up); NaN outside the attitude's time span."""
    pytest.importorskip("pyulog")
    g, a = _motion()
    p = tmp_path / "att.ulg"
    att_fields = [("uint64_t", "timestamp"), ("float[4]", "q")]
    r = math.radians(20.0)
    # attitude at 50 Hz over the middle of the log: level/north, then rolled 20 deg right
    t_att = [T0_US + 50_000 + 20_000 * k for k in range(100)]
    rows = [(t, 1.0, 0.0, 0.0, 0.0) if k < 50 else (t, math.cos(r / 2), math.sin(r / 2), 0.0, 0.0)
            for k, t in enumerate(t_att)]
    write_ulog(p, {"sensor_combined": (SENSOR_COMBINED, _sc_rows(g, a)), "vehicle_attitude": (att_fields, rows)})
    rec = read(p)
    ts_us = T0_US + 5000 * np.arange(len(g))
    before = ts_us < t_att[0]
    assert np.isnan(rec.ref_quat[before]).all() and np.isfinite(rec.ref_quat[~before & (ts_us <= t_att[-1])]).all()
    k_level = int(np.flatnonzero(ts_us == t_att[10])[0])
    s = math.sqrt(0.5)
    assert np.allclose(np.abs(rec.ref_quat[k_level]), [s, 0, 0, s], atol=1e-6)
    k_roll = int(np.flatnonzero(ts_us == t_att[80])[0])
    # FLU -> ENU of a body facing north, rolled right by 20 deg: yaw +90 deg, roll +20 deg
    want = quat_from_euler(np.array([r]), np.array([0.0]), np.array([math.pi / 2]))[0]
    got = rec.ref_quat[k_roll]
    assert abs(abs(got @ want) - 1.0) < 1e-9


def test_run_takes_a_ros2_bag_folder(tmp_path):
    """`dcmimu run FOLDER` for a ROS 2 bag, as its help promises (batch already did)."""
    g, a = _motion()
    folder = tmp_path / "imu_bag2"
    _write_bag(folder, 2, {"/imu/data": (g, a)})
    res = CliRunner().invoke(main, ["run", str(folder), "-o", str(tmp_path / "o.csv")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "o.csv").read_text().count("\n") == len(g) + 1
    res = CliRunner().invoke(main, ["run", str(tmp_path)])
    assert res.exit_code == 2 and "is a directory" in res.output
