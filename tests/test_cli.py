import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu.cli import main
from tests.conftest import synthetic_motion


@pytest.fixture
def runner():
    return CliRunner()


def _csv(tmp_path, gyr_scale=1.0, acc_scale=1.0):
    gyr, acc, dt, _ = synthetic_motion(n=1500, seed=20)
    t = np.cumsum(dt)
    p = tmp_path / "log.csv"
    np.savetxt(p, np.column_stack([t, gyr * gyr_scale, acc * acc_scale]), delimiter=",",
               header="time,gx,gy,gz,ax,ay,az", comments="")
    return p, gyr, acc, t


def test_run_writes_one_row_per_input_and_matches_library(runner, tmp_path):
    import dcmimu

    p, gyr, acc, t = _csv(tmp_path)
    out = tmp_path / "out.csv"
    r = runner.invoke(main, ["run", str(p), "-o", str(out), "--plot", str(tmp_path / "a.png")])
    assert r.exit_code == 0, r.output
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (1500, 15)
    res = dcmimu.estimate(gyr, acc, t=t)
    assert np.allclose(table[:, 1], np.degrees(res.roll), atol=1e-5)
    assert np.allclose(table[:, 0], t, atol=1e-9)
    assert (tmp_path / "a.png").stat().st_size > 10_000


def test_run_units_options_and_warning(runner, tmp_path):
    p, gyr, acc, t = _csv(tmp_path, gyr_scale=180 / np.pi, acc_scale=1 / 9.80665)
    r = runner.invoke(main, ["run", str(p), "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0 and "in g" in r.output
    r = runner.invoke(main, ["run", str(p), "--gyr-unit", "deg/s", "--acc-unit", "g", "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0 and "warning" not in r.output


def test_run_summary_says_what_it_read_and_the_bias_it_found(runner, tmp_path):
    """The summary names the file with the units it took (from the header, or assumed), the
    rate, and the bias at the end in the output frame's body axes (FRD for ned: y, z flip)."""
    import dcmimu

    bias = np.radians([1.0, -2.0, 0.5])
    gyr, acc, dt, _ = synthetic_motion(n=4000, seed=21, bias=tuple(bias))
    t = np.cumsum(dt)
    plain = tmp_path / "plain.csv"
    np.savetxt(plain, np.column_stack([t, gyr, acc]), delimiter=",", header="time,gx,gy,gz,ax,ay,az", comments="")
    r = runner.invoke(main, ["run", str(plain)])
    assert r.exit_code == 0, r.output
    assert "read " in r.output and "no units given, assumed: gyroscope rad/s, accelerometer m/s2, time in s" in r.output
    assert "4000 samples, " in r.output and " at 200 Hz" in r.output
    line = next(ln for ln in r.output.splitlines() if ln.startswith("gyro bias at the end"))
    got = [float(v.split()[1]) for v in line.split(": ", 1)[1].split(", ")]
    res = dcmimu.estimate(gyr, acc, t=t)
    assert np.allclose(got, np.degrees(res.bias[-1]), atol=6e-4)  # the printed value is the result's
    assert np.allclose(got, np.degrees(bias), atol=0.3)           # and that finds the added bias
    r = runner.invoke(main, ["run", str(plain), "--frame", "ned"])
    line = next(ln for ln in r.output.splitlines() if ln.startswith("gyro bias at the end"))
    assert "FRD" in line
    assert np.allclose([float(v.split()[1]) for v in line.split(": ", 1)[1].split(", ")], np.array(got) * [1, -1, -1])
    units = tmp_path / "units.csv"
    np.savetxt(units, np.column_stack([t * 1e3, np.degrees(gyr), acc / 9.80665]), delimiter=",",
               header="t_ms,gx_dps,gy_dps,gz_dps,ax_g,ay_g,az_g", comments="")
    r = runner.invoke(main, ["run", str(units)])
    assert r.exit_code == 0 and "units from its header: deg/s, g, time in ms" in r.output and "assumed" not in r.output


@pytest.mark.parametrize("content,msg", [("", "empty"), ("a,b\n1,2\n", "cannot find column"),
                                         ("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n", "bad.csv: timestamps need at least 2")])
def test_run_bad_input_exit_2_no_traceback(runner, tmp_path, content, msg):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    r = runner.invoke(main, ["run", str(p)])
    assert r.exit_code == 2
    assert msg in r.output and "Traceback" not in r.output
    assert r.output.startswith("error: ")


def test_run_missing_file_and_help(runner, tmp_path):
    r = runner.invoke(main, ["run", str(tmp_path / "none.csv")])
    assert r.exit_code == 2 and "no such file" in r.output
    r = runner.invoke(main, ["run", "--help"])
    assert r.exit_code == 0 and "Examples" in r.output and "--gyr-unit" in r.output


def test_demo_prints_errors_and_writes_plot(runner, tmp_path):
    png = tmp_path / "demo.png"
    r = runner.invoke(main, ["demo", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert "inclination" in r.output and "CC BY 4.0" in r.output
    line = [ln for ln in r.output.splitlines() if ln.strip().startswith("default")][0]
    incl = float(line.split()[1])
    assert 0.0 < incl < 2.0  # a working filter on slow rotations; a broken one is far off
    assert png.stat().st_size > 10_000
    scale = [ln for ln in r.output.splitlines() if "scale-factor error" in ln][0]
    k = [float(v) for v in scale.split(":")[1].split(",")]
    assert len(k) == 3 and max(abs(v) for v in k) < 1.0  # percent; a 55 s excerpt learns little


def test_run_on_hdf5_reports_error_against_reference(runner, tmp_path):
    from dcmimu.experiments.demo import sample_path

    out = tmp_path / "o.csv"
    r = runner.invoke(main, ["run", str(sample_path()), "--paper", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "inclination" in r.output
    assert np.loadtxt(out, delimiter=",", skiprows=1).shape[0] == 15714


def test_import_stays_light():
    import subprocess
    import sys

    code = "import sys, dcmimu; print('matplotlib' in sys.modules, 'h5py' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_first_run_says_once_that_it_compiles(tmp_path, monkeypatch):
    """Before the compiled filter is cached the CLI says so on stderr; once cached, nothing."""
    import dcmimu.filter as fm

    p, *_ = _csv(tmp_path)
    for cached, expect in ((False, True), (True, False)):
        monkeypatch.setattr(fm, "kernels_compiled", lambda heading=True, sweep=False, c=cached: c)
        try:
            runner = CliRunner(mix_stderr=False)  # click 8.1
        except TypeError:
            runner = CliRunner()  # click >= 8.2 keeps stderr apart by itself
        r = runner.invoke(main, ["run", str(p), "-o", str(tmp_path / "o.csv")])
        assert r.exit_code == 0, r.output
        assert ("compiling the filter" in r.stderr) is expect
        assert "compiling" not in r.stdout
        # a mistake in the input is said first, and alone: nothing is compiled for it
        r = runner.invoke(main, ["run", str(tmp_path / "none.csv")])
        assert r.exit_code == 2 and "compiling" not in r.stderr


def test_kernels_compiled_looks_at_the_cache(tmp_path):
    """Without the ahead-of-time build (DCMIMU_JIT=1), an empty numba cache directory means the
    filter is not compiled yet (checked in a new process, as a user's first run would be)."""
    import subprocess
    import sys

    code = "import dcmimu.filter as f; print(f.kernels_compiled())"
    env = dict(__import__("os").environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"), DCMIMU_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.strip() == "False", out.stderr
