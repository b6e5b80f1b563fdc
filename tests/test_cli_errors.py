"""Every user mistake is one line on stderr and exit status 2, never a traceback (issue 16,
item 5): outputs into missing directories, unknown plot formats, bad options, damaged or
hostile files."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu.cli import main
from dcmimu.simulate import simulate


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_errors")
    s = simulate(12, 100.0, seed=1)
    csv = d / "log.csv"
    np.savetxt(csv, np.column_stack((s.t, s.gyr, s.acc)), delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="")
    h5py = pytest.importorskip("h5py")
    huge = d / "huge.h5"
    with h5py.File(huge, "w") as f:  # declares 1e13 x 3 samples, stores none
        f.create_dataset("imu_gyr", shape=(10**13, 3), dtype="f8", chunks=(1024, 3))
        f.create_dataset("imu_acc", shape=(10**13, 3), dtype="f8", chunks=(1024, 3))
        f.attrs["sampling_rate"] = 100.0
    strings = d / "strings.h5"
    with h5py.File(strings, "w") as f:
        f.create_dataset("imu_gyr", data=np.array([b"a", b"b"]))
        f.create_dataset("imu_acc", data=np.array([b"a", b"b"]))
        f.attrs["sampling_rate"] = "fast"
    good = d / "good.h5"
    with h5py.File(good, "w") as f:
        f.create_dataset("imu_gyr", data=s.gyr)
        f.create_dataset("imu_acc", data=s.acc)
        f.attrs["sampling_rate"] = 100.0
    raw = bytearray(good.read_bytes())
    flipped = []
    for k, pos in enumerate((40, 96, 200, 330, 600, 800, 1200, 2100, 4000)):
        b = bytearray(raw)
        for i in range(pos, min(pos + 64, len(b))):
            b[i] ^= 0xFF
        p = d / f"flipped{k}.h5"
        p.write_bytes(bytes(b))
        flipped.append(p)
    params = d / "huge_params.json"
    params.write_text(json.dumps({"g0": 1e300, "q_bias2": 1e30}))
    cal = d / "cal.json"
    cal.write_text(json.dumps({"format": "dcmimu-calibration", "version": 1,
                               "gyr": {"bias_offset": ["x", 0, 0]}}))
    return dict(d=d, csv=csv, huge=huge, strings=strings, flipped=flipped, params=params, cal=cal)


def cases(f):
    d, csv = f["d"], f["csv"]
    missing = d / "no_such_dir"
    out = [
        ["run", str(csv), "-o", str(missing / "a.csv")],
        ["run", str(csv), "--plot", str(missing / "a.png")],
        ["run", str(csv), "--plot", str(d / "p.xyz")],
        ["run", str(csv), "--rate", "1e300"],
        ["run", str(csv), "--g0", "1e300"],
        ["run", str(csv), "--params", str(f["params"])],
        ["run", str(csv), "--calibration", str(f["cal"])],
        ["run", str(f["huge"])],
        ["run", str(f["strings"])],
        ["demo", "--plot", str(missing / "demo.png")],
        ["demo", "--plot", str(d / "demo.xyz")],
        ["simulate", "rotation", "-o", str(missing / "s.csv")],
        ["simulate", "warmup", "--pose", "abc", "-o", str(d / "w.csv")],
        ["simulate", "vehicle", "--device", "A", "-o", str(d / "v.csv")],
        ["simulate", "rotation", "--grade", "consumer", "-o", str(d / "r.csv")],
        ["simulate", "handheld", "--duration", "5", "-o", str(d / "h.csv")],
        ["simulate", "rotation", "--start", "3", "-o", str(d / "r.csv")],
        ["simulate", "handheld", "--start", "-1", "-o", str(d / "h.csv")],
        ["simulate", "handheld", "--duration", "20", "--start", "30", "-o", str(d / "h.csv")],
        ["benchmark", "platforms", "--start", "nan"],
        ["benchmark", "platforms", "--vibration", "-1"],
        ["simulate", "multirotor", "--vibration", "nan", "-o", str(d / "m.csv")],
        ["simulate", "rotation", "--vibration", "2", "-o", str(d / "r.csv")],
        ["calibrate", "accel", str(csv), "-o", str(missing / "cal.json")],
        ["batch", str(csv), "--out", str(d / "bout"), "--dask", "notaurl"],
    ]
    return out


def test_user_mistakes_exit_2_with_one_line(files):
    r = CliRunner()
    failures = []
    for args in cases(files):
        res = r.invoke(main, args)
        if not (res.exit_code == 2 and any(ln.lower().startswith("error:") for ln in res.output.splitlines())
                and "Traceback" not in res.output):
            failures.append((args, res.exit_code, res.output[-300:], repr(res.exception)))
    assert not failures, "\n".join(map(str, failures))


def test_damaged_hdf5_is_read_or_refused_never_a_traceback(files):
    """Bytes flipped in the structure or the data: either the file still reads (the data
    changed) or it is refused in one line; never exit 1."""
    r = CliRunner()
    for p in files["flipped"]:
        res = r.invoke(main, ["run", str(p)])
        assert res.exit_code in (0, 2), (p, res.output, repr(res.exception))
        if res.exit_code == 2:
            assert res.output.lower().startswith("error:") or "\nerror:" in res.output.lower()


def test_output_folders_are_created(files, tmp_path):
    """`batch --out` and `reproduce --out` create their folder (and its parents)."""
    r = CliRunner()
    out = tmp_path / "a" / "b" / "out"
    res = r.invoke(main, ["batch", str(files["csv"]), "--out", str(out)])
    assert res.exit_code == 0 and (out / "summary.csv").exists()


def test_outputs_follow_the_frame_and_go_where_asked(files, tmp_path):
    """Biases follow --frame (FRD for ned: x, -y, -z); rows go to a file or to an explicit
    `-o -`, never flood stdout by default; `--plot p` writes and names p.png."""
    import csv as _csv

    from dcmimu.simulate import simulate as _sim

    s = _sim(20, 100.0, seed=2, gyr_bias=np.radians([2.0, 2.0, 2.0]), rest_s=5.0)
    p = tmp_path / "b.csv"
    np.savetxt(p, np.column_stack((s.t, s.gyr, s.acc)), delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="")
    r = CliRunner()
    rows = {}
    for frame in ("enu", "ned"):
        out = tmp_path / f"{frame}.csv"
        res = r.invoke(main, ["run", str(p), "--frame", frame, "-o", str(out)])
        assert res.exit_code == 0, res.output
        last = list(_csv.DictReader(out.open()))[-1]
        rows[frame] = np.array([float(last[f"bias_{a}_dps"]) for a in "xyz"])
    assert np.allclose(rows["enu"], 2.0, atol=0.3)
    assert np.allclose(rows["ned"], rows["enu"] * [1, -1, -1], atol=1e-9)
    res = r.invoke(main, ["run", str(p)])
    assert res.exit_code == 0 and "time_s" not in res.stdout and "no rows written" in res.output
    res = r.invoke(main, ["run", str(p), "-o", "-"])
    assert res.exit_code == 0 and res.stdout.startswith("time_s,") and res.stdout.count("\n") == len(s.t) + 1
    fig = tmp_path / "fig"
    res = r.invoke(main, ["run", str(p), "--plot", str(fig)])
    assert res.exit_code == 0 and (tmp_path / "fig.png").exists() and f"wrote {fig}.png" in res.output


def test_subpackages_after_a_plain_import():
    """As the README shows: dcmimu.baselines.madgwick(...) after `import dcmimu`."""
    import dcmimu

    s = simulate(5, 100.0, seed=0)
    assert dcmimu.baselines.madgwick(s.gyr, s.acc, rate=100.0).quat.shape == (len(s.t), 4)
    assert dcmimu.simulate.platforms.PLATFORMS
    with pytest.raises(AttributeError):
        dcmimu.nothing_here


def test_a_file_of_an_unknown_kind_says_what_is_read(tmp_path):
    p = tmp_path / "notes.md"
    p.write_text("# notes\nnothing here\n")
    res = CliRunner().invoke(main, ["run", str(p)])
    assert res.exit_code == 2 and "unknown kind of file (.md)" in res.output
