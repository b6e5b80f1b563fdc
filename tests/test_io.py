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
    ("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n0.1,1,2,3\n0.2,1,2,3,4,5,6\n", "truncated"),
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


def test_units_in_the_header_and_lenient_rows(tmp_path):
    """Units written in the header are used (and a contradicting option refused); a comment
    header with units (EuRoC style); semicolons with a second header row (--skip-rows,
    --delimiter); a truncated last line and repeated timestamps dropped with a warning."""
    import warnings

    from dcmimu.errors import DcmimuWarning

    rows = "\n".join(f"{k * 10},{57.29577951308232 * k},0,0,0,0,1" for k in range(5))
    p = _write(tmp_path, "u.csv", "t_ms,gx (deg/s),gy (deg/s),gz (deg/s),ax [g],ay [g],az [g]\n" + rows + "\n")
    rec = read(p)
    assert np.allclose(rec.gyr[:, 0], np.arange(5)) and np.allclose(rec.acc[:, 2], 9.80665)
    assert np.allclose(rec.t, np.arange(5) * 0.01) and "units from its header" in rec.source
    with pytest.raises(InputError, match="header says the gyr columns are in deg/s"):
        read(p, gyr_unit="rad/s")
    assert np.allclose(read(p, gyr_unit="deg/s").gyr[:, 0], np.arange(5))
    e = _write(tmp_path, "euroc.csv", "#timestamp [ns],w_x [rad s^-1],w_y [rad s^-1],w_z [rad s^-1],"
               "a_x [m s^-2],a_y [m s^-2],a_z [m s^-2]\n"
               + "\n".join(f"{1403636579758555392 + 5_000_000 * k},0.1,0,0,0,0,9.8" for k in range(4)) + "\n")
    rec = read(e)  # columns found by name, the time unit from "[ns]"
    assert rec.t_ns[0] == 1403636579758555392 and np.all(np.diff(rec.t_ns) == 5_000_000)
    semi = _write(tmp_path, "semi.csv", "exported by a logger v2\nt;gx;gy;gz;ax;ay;az\n"
                  + "\n".join(f"{k * 0.01};0;0;0;0;0;9.8" for k in range(5)) + "\n")
    assert len(read(semi, skip_rows=1, delimiter=";")) == 5
    dup = _write(tmp_path, "dup.csv", "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n"
                 "0.01,0,0,0,0,0,9.8\n0.02,0,0,0,0,0,9.8\n0.03,0,0")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", DcmimuWarning)
        rec = read(dup)
    said = " ".join(str(x.message) for x in w)
    assert len(rec) == 3 and "repeated timestamp" in said and "truncated" in said
    h5 = tmp_path / "x.h5"
    from dcmimu.simulate import simulate
    simulate(2, 50.0).write_hdf5(h5)
    with pytest.raises(InputError, match="columns apply to CSV files only"):
        read(h5, columns=["a"] * 6)


def test_a_large_csv_streams_in_chunks_to_the_same_numbers(tmp_path, monkeypatch):
    """Above the size threshold a CSV is read, estimated and written in chunks (bounded memory);
    the rows equal the in-memory run's to the printed precision (float32 text), the summary too."""
    pytest.importorskip("pyarrow")
    import csv as _csv

    from dcmimu import batch as bt
    from dcmimu.simulate import simulate

    s = simulate(20, 200.0, seed=7)  # even sampling: the first period (a median) is the same both ways
    p = tmp_path / "big.csv"
    from dcmimu.io import write_recording_csv

    write_recording_csv(p, s.t, s.gyr, s.acc)
    whole = bt.process_file(p, tmp_path / "whole.csv")
    monkeypatch.setattr(bt, "STREAM_BYTES", 0)
    from dcmimu.io import stream

    calls = []
    real = stream.csv_chunks

    def small_chunks(*a, **kw):
        kw["chunk_rows"] = 700  # several chunks, one boundary inside a row block
        for ch in real(*a, **kw):
            calls.append(len(ch["gyr"]))
            yield ch

    monkeypatch.setattr(stream, "csv_chunks", small_chunks)
    part = bt.process_file(p, tmp_path / "part.csv")
    assert part.result is None and len(calls) > 3 and sum(calls) == len(s.t)
    assert part.summary["samples"] == whole.summary["samples"] == len(s.t)
    for k in ("gyr_bias", "gyr_bias_std"):  # the streamed summary's bias is the whole run's
        assert np.allclose(part.summary[k], whole.summary[k], rtol=1e-9, atol=1e-12), k
    a = list(_csv.DictReader(open(tmp_path / "whole.csv")))
    b = list(_csv.DictReader(open(tmp_path / "part.csv")))
    assert list(a[0]) == list(b[0]) and len(a) == len(b)
    for ra, rb in zip(a[::97], b[::97]):
        for k in ra:
            assert abs(float(ra[k]) - float(rb[k])) <= 1e-6 * max(1.0, abs(float(ra[k]))), k  # float32 text
