"""Many files: in-process, process pool and a local Dask cluster give identical results."""

import os

import numpy as np
import pytest
from click.testing import CliRunner

from dcmimu import LowPass, Params
from dcmimu import batch as bt
from dcmimu.cli import main
from dcmimu.experiments.benchmark import load_trials
from dcmimu.experiments.tune import evaluate, evaluate_many
from dcmimu.io import write_recording_csv
from dcmimu.simulate import simulate


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    paths = []
    for i in range(4):
        s = simulate(20, 100.0, seed=30 + i, jitter=0.1 * i, rest_s=3.0)
        p = d / f"log{i}.csv"
        write_recording_csv(p, s.t, s.gyr, s.acc, ref_quat=s.quat, movement=s.movement)
        paths.append(str(p))
        if i < 2:
            s.write_hdf5(d / f"trial{i}.hdf5")
    bad = d / "broken.csv"
    bad.write_text("t,gx,gy,gz,ax,ay,az\n0,1,2\n")
    return d, paths, str(bad)


_REAL_JOB = bt._job


def _dying_job(src, out, options, digest):
    """bt._job, except that the worker is killed on log2.csv (module level: it must pickle)."""
    import signal

    if src.endswith("log2.csv"):
        os.kill(os.getpid(), signal.SIGKILL)
    return _REAL_JOB(src, out, options, digest)


def _contents(rows):
    return {os.path.basename(r["output"]): open(r["output"], "rb").read() for r in rows if r["status"] == "ok"}


def test_pool_and_single_process_agree_and_match_run(files, tmp_path):
    d, paths, bad = files
    a = bt.run(paths + [bad], tmp_path / "a", jobs=1)
    b = bt.run(paths + [bad], tmp_path / "b", jobs=2)
    assert [r["status"] for r in a] == ["ok"] * 4 + ["error"] == [r["status"] for r in b]
    assert "broken.csv" in a[-1]["message"] and "fields" in a[-1]["message"]
    assert _contents(a) == _contents(b)
    r = CliRunner().invoke(main, ["run", paths[2], "-o", str(tmp_path / "single.csv")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "single.csv").read_bytes() == _contents(a)["log2.csv"]
    row = a[2]
    assert row["samples"] == 2000 and abs(row["rate_hz"] - 100) < 5 and row["jitter"] > 0.05
    assert row["inclination_deg"] < 1.0
    import dcmimu
    from dcmimu.io import read

    rec = read(paths[2])
    last = np.degrees(dcmimu.estimate(rec.gyr, rec.acc, **rec.timing()).bias[-1])
    assert np.allclose([row["bias_x_dps"], row["bias_y_dps"], row["bias_z_dps"]], last, atol=1e-5)
    text = (tmp_path / "a" / "summary.csv").read_text()
    assert text.startswith("file,output,status") and text.count("\n") == 6


def test_rerun_skips_up_to_date_outputs(files, tmp_path):
    d, paths, bad = files
    bt.run(paths, tmp_path, jobs=1)
    again = bt.run(paths, tmp_path, jobs=1)
    assert all(r["status"] == "skipped" for r in again)
    redo = bt.run(paths, tmp_path, jobs=1, force=True)
    assert all(r["status"] == "ok" for r in redo)
    other = bt.run(paths, tmp_path, bt.Options(params=Params.paper().to_dict()), jobs=1)
    assert all(r["status"] == "ok" for r in other)  # options changed: redone


def test_local_dask_cluster_reproduces_the_results(files, tmp_path):
    distributed = pytest.importorskip("distributed")
    d, paths, bad = files
    ref = bt.run(paths + [bad], tmp_path / "ref", jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        got = bt.run(paths + [bad], tmp_path / "dask", client=client)
        trials = load_trials(d)
        ps = [Params(), Params(q_dcm2=1e-4), Params.paper()]
        e_local = evaluate_many(ps, trials)
        e_dask = evaluate_many(ps, trials, client=client, chunk=2)
    assert [r["status"] for r in got] == [r["status"] for r in ref]
    assert _contents(got) == _contents(ref)
    assert np.array_equal(e_local, e_dask)


def test_sweep_kernel_agrees_with_estimate(files):
    d, _, _ = files
    trials = load_trials(d)
    ps = [Params(), Params(lowpass=LowPass(tau_s=0.5)), Params.paper(), Params(rest=None, motion_bias=None)]
    E = evaluate_many(ps, trials)
    for i, p in enumerate(ps):
        inc, hd = evaluate(p, trials)
        assert E[i, :, 0].mean() == pytest.approx(inc, rel=1e-10, abs=1e-12)
        assert E[i, :, 1].mean() == pytest.approx(hd, rel=1e-10, abs=1e-12)


def test_batch_cli(files, tmp_path):
    d, paths, bad = files
    r = CliRunner().invoke(main, ["batch", str(d / "log*.csv"), bad, "--out", str(tmp_path), "--jobs", "2",
                                  "--format", "parquet"])
    assert r.exit_code == 1, r.output  # a file failed: nonzero, and the others were done
    assert "4 processed, 0 up to date, 1 failed" in r.output and "broken.csv" in r.output
    assert (tmp_path / "log0.parquet").exists()
    r = CliRunner().invoke(main, ["batch", str(d / "nothing*.csv"), "--out", str(tmp_path)])
    assert r.exit_code == 2 and "no file matches" in r.output
    r = CliRunner().invoke(main, ["batch", paths[0], "--out", str(tmp_path), "--dask", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "cannot reach the Dask scheduler" in r.output


def test_colliding_names_get_distinct_outputs(tmp_path):
    """a.csv and a.hdf5 in one folder, and an input called summary.csv: every output is its
    own file, none is the summary, and each row points at its own output."""
    d = tmp_path / "in"
    d.mkdir()
    s = simulate(10, 100.0, seed=1, rest_s=2.0)
    write_recording_csv(d / "a.csv", s.t, s.gyr, s.acc)
    s.write_hdf5(d / "a.hdf5")
    write_recording_csv(d / "summary.csv", s.t, s.gyr, s.acc)
    rows = bt.run([str(d / "a.csv"), str(d / "a.hdf5"), str(d / "summary.csv")], tmp_path / "out")
    outs = [r["output"] for r in rows]
    assert [r["status"] for r in rows] == ["ok"] * 3 and len(set(outs)) == 3
    assert all(os.path.basename(o) != "summary.csv" for o in outs)
    assert all(os.path.exists(o) for o in outs)
    again = bt.run([str(d / "a.csv"), str(d / "a.hdf5"), str(d / "summary.csv")], tmp_path / "out")
    assert [r["status"] for r in again] == ["skipped"] * 3  # a rerun finds each up to date


def test_an_input_changed_while_processing_is_redone(tmp_path, monkeypatch):
    """The up-to-date record holds the input's size and time from before processing."""
    s = simulate(10, 100.0, seed=2, rest_s=2.0)
    p = tmp_path / "x.csv"
    write_recording_csv(p, s.t, s.gyr, s.acc)
    real = bt.process_file

    def touching(path, output, options=bt.Options(), progress=None):
        fr = real(path, output, options, progress)
        write_recording_csv(p, s.t, s.gyr * 1.01, s.acc)  # the logger appended / rewrote it meanwhile
        return fr

    monkeypatch.setattr(bt, "process_file", touching)
    assert bt.run([str(p)], tmp_path / "o")[0]["status"] == "ok"
    monkeypatch.setattr(bt, "process_file", real)
    assert bt.run([str(p)], tmp_path / "o")[0]["status"] == "ok"  # not taken for up to date


def test_a_killed_worker_costs_one_file_not_the_batch(files, tmp_path, monkeypatch):
    """A pool worker killed (SIGKILL) on one file: that file is retried once, then recorded as
    failed; every other file is done and the summary is written."""
    d, paths, _bad = files
    monkeypatch.setattr(bt, "_job", _dying_job)
    rows = bt.run(paths, tmp_path / "k", jobs=2)
    by = {os.path.basename(r["file"]): r for r in rows}
    assert by["log2.csv"]["status"] == "error" and "died twice" in by["log2.csv"]["message"]
    assert all(by[f"log{i}.csv"]["status"] == "ok" for i in (0, 1, 3))
    assert (tmp_path / "k" / "summary.csv").read_text().count("\n") == len(paths) + 1


def test_ctrl_c_leaves_a_summary(files, tmp_path):
    """Interrupted after the first file: KeyboardInterrupt goes on up, and summary.csv lists the
    finished file and the others as interrupted."""
    d, paths, _bad = files
    seen = []

    def progress(row):
        seen.append(row)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bt.run(paths, tmp_path / "c", progress=progress)
    text = (tmp_path / "c" / "summary.csv").read_text()
    assert text.count("interrupted before it finished") == len(paths) - 1 and ",ok," in text
