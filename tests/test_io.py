import numpy as np
import pytest

from dcmimu import InputError
from dcmimu.io import read
from dcmimu.experiments.demo import load_sample, sample_path


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_by_header_names_units_and_delimiters(tmp_path):
    rows = "\n".join(f"{i * 10};{i};0;0;0;0;1" for i in range(5))
    p = _write(tmp_path, "a.csv", "Time [ms];gyro_x;gyro_y;gyro_z;acc_x;acc_y;acc_z\n" + rows)
    rec = read(p, gyr_unit="deg/s", acc_unit="g", time_unit="ms")
    assert np.allclose(rec.t, np.arange(5) * 0.01)
    assert np.allclose(rec.gyr[:, 0], np.radians(np.arange(5)))
    assert np.allclose(rec.acc[:, 2], 9.80665)
    p2 = _write(tmp_path, "b.txt", "gx\tgy\tgz\tax\tay\taz\n" + "\n".join("1\t2\t3\t4\t5\t6" for _ in range(3)))
    rec2 = read(p2, rate=100.0)
    assert rec2.rate == 100.0 and rec2.t is None and rec2.gyr[0, 1] == 2 and rec2.acc[0, 2] == 6


def test_csv_explicit_columns_and_no_header(tmp_path):
    p = _write(tmp_path, "c.csv", "\n".join(f"{i},{i * 0.1},1,2,3,4,5,6" for i in range(4)))
    rec = read(p, columns=["1", "2", "3", "4", "5", "6", "7"])
    assert np.allclose(rec.t, np.arange(4) * 0.1) and rec.acc[0, 2] == 6
    p2 = _write(tmp_path, "d.csv", "\n".join("0.01,1,2,3,4,5,6" for _ in range(3)))
    assert read(p2).gyr[0, 0] == 1


@pytest.mark.parametrize("text,msg", [
    ("", "empty"),
    ("gx,gy,gz,ax,ay,az\n", "no data rows"),
    ("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n0.1,1,2,3\n", "truncated"),
    ("t,gx,gy,gz,ax,ay\n0,1,2,3,4,5\n", "az"),
    ("t,gx,gyr_x,gy,gz,ax,ay,az\n0,1,1,2,3,4,5,6\n", "ambiguous"),
    ("gx,gy,gz,ax,ay,az\n1,2,3,4,5,6\n", "rate"),
    ("t,gx,gy,gz,ax,ay,az\n0,1,2,x,4,5,6\n", "non-numeric"),
])
def test_bad_csv_files_name_the_problem(tmp_path, text, msg):
    p = _write(tmp_path, "bad.csv", text)
    with pytest.raises(InputError, match=msg):
        read(p)


def test_missing_file_and_bad_units(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read(tmp_path / "nope.csv")
    p = _write(tmp_path, "x.csv", "gx,gy,gz,ax,ay,az\n1,2,3,4,5,6\n")
    with pytest.raises(InputError, match="unit"):
        read(p, gyr_unit="rpm", rate=10)


def test_hdf5_sample_and_broken_hdf5(tmp_path):
    rec = load_sample()
    assert sample_path().stat().st_size < 1_000_000
    assert rec.gyr.shape == rec.acc.shape == (len(rec), 3) and rec.rate == pytest.approx(285.714, rel=1e-4)
    assert rec.ref_quat.shape == (len(rec), 4) and rec.movement.any()
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    with pytest.raises(InputError, match="HDF5"):
        read(bad)
    import h5py
    p = tmp_path / "nogyr.h5"
    with h5py.File(p, "w") as f:
        f["imu_acc"] = np.zeros((3, 3))
    with pytest.raises(InputError, match="imu_gyr"):
        read(p)


def test_time_in_ms_without_unit_warns(tmp_path):
    import dcmimu

    p = _write(tmp_path, "ms.csv", "t,gx,gy,gz,ax,ay,az\n" + "\n".join(f"{i * 5},0,0,0,0,0,9.8" for i in range(5)))
    with pytest.warns(dcmimu.UnitsWarning, match="time-unit"):
        read(p)
