"""Many recordings: one pipeline per file, run in-process, on a process pool or on Dask.

:func:`process_file` is the whole of ``dcmimu run`` for one file (read, calibrate,
estimate, write); the command and :func:`run` both call it, so a batch output is the
same file ``dcmimu run`` writes. :func:`run` maps it over many files and returns the
summary table (one dict per file); a failing file becomes an ``error`` row, the others
go on. An output that is newer than its input and was made with the same options is
skipped unless ``force``.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import math
import os
import pathlib
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Optional, Sequence

import numpy as np

from dcmimu.errors import DcmimuWarning, InputError
from dcmimu.params import Params

if TYPE_CHECKING:
    from dcmimu.experiments.metrics import Errors
    from dcmimu.filter import Result
    from dcmimu.io.readers import Recording


@dataclass(frozen=True)
class Options:
    """How each file is read and processed (plain values, so that jobs pickle)."""

    columns: Optional[tuple] = None
    gyr_unit: Optional[str] = None  # None: the CSV header's unit, else SI
    acc_unit: Optional[str] = None
    time_unit: Optional[str] = None
    rate: Optional[float] = None
    topic: Optional[str] = None
    params: dict = field(default_factory=lambda: Params().to_dict())
    init: str = "accel"
    calibration: Optional[str] = None
    smooth: bool = False
    frame: str = "enu"
    quat_order: str = "wxyz"
    delimiter: Optional[str] = None
    skip_rows: int = 0
    mag: Optional[bool] = None      # None: use the magnetometer when the file has one; False: never; True: required
    mag_unit: Optional[str] = None  # None: the header's, else µT
    declination_deg: float = 0.0    # magnetic declination, degrees east (heading to true north)
    mag_axes: Optional[str] = None  # e.g. "y,x,-z": which magnetometer axis is each IMU axis

    def digest(self) -> str:
        d = dataclasses.asdict(self)
        if self.calibration:
            d["calibration_mtime"] = os.stat(self.calibration).st_mtime_ns
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class FileRun:
    """What :func:`process_file` produced for one file.

    ``result`` and ``recording`` are None when a large CSV was streamed in chunks (only the
    output file holds the rows); ``summary`` is always there: samples, duration_s, rate_hz,
    jitter, gyr_skipped, acc_missing, restarted, gyr_scale, and gyr_bias / gyr_bias_std (rad/s,
    FLU body axes) at the end of the recording.
    """

    result: Optional["Result"]
    recording: Optional["Recording"]
    warnings: list
    errors: Optional["Errors"]  # against the reference, if the file has one
    summary: dict = field(default_factory=dict)


#: CSV inputs larger than this are streamed in chunks (bounded memory) when pyarrow is
#: installed, the output is a CSV file and neither the smoother nor a calibration is asked for.
STREAM_BYTES = int(os.environ.get("DCMIMU_STREAM_BYTES", 256 * 2**20))


def _check_mag_axes(path, gyr, acc, mag, params, options, rec) -> None:
    """Most magnetometer samples were left out: see whether its axes are not the IMU's (an
    MPU-9250's magnetometer, for one, has x and y swapped and z reversed) and say so."""
    from dcmimu import heading as _h
    from dcmimu.filter import estimate

    rel = estimate(gyr, acc, params=params, init=options.init, **rec.timing())
    A, ratio = _h.axes_check(rel.quat, mag, rel.dt)
    if ratio >= 3.0 and not np.array_equal(A, np.eye(3)):
        now = options.mag_axes or "x,y,z"
        best = _h.axes_name(A @ _h.parse_axes(now))
        warnings.warn(f"{path}: most magnetometer samples were left out as disturbed, and its axes fit the IMU's "
                      f"{ratio:.0f} times better as {best} than as {now}: the magnetometer's axes are probably not "
                      f"the gyroscope's (CLI: --mag-axes {best})", DcmimuWarning, stacklevel=2)


def _summary(res, rec) -> dict:
    dt = np.asarray(res.dt)
    med = float(np.median(dt))
    out = dict(samples=len(res), duration_s=float(rec.duration()), rate_hz=1.0 / med, jitter=float(np.std(dt) / med),
               gyr_skipped=int(len(res.skipped)), acc_missing=int(len(res.predict_only)),
               restarted=int(len(res.restarted)), gyr_scale=res.gyr_scale,
               gyr_bias=np.array(res.bias[-1]), gyr_bias_std=np.array(res.bias_std[-1]))
    if res.mag_status is not None:
        from dcmimu import heading

        st = res.mag_status
        have = st != heading.MAG_MISSING
        out.update(mag_samples=int(have.sum()), mag_disturbed=int((st == heading.MAG_DISTURBED).sum()),
                   mag_hard_iron=int((st == heading.MAG_HARD_IRON).sum()))
    return out


def _streams(path, output, options: "Options", allow: bool) -> bool:
    from dcmimu.io import stream

    p = pathlib.Path(path)
    return (allow and output is not None and not str(output).lower().endswith(".parquet") and not options.smooth
            and not options.calibration and p.is_file() and p.suffix.lower() in (".csv", ".txt", "")
            and p.stat().st_size > STREAM_BYTES and stream.available())


def process_file(path, output: Optional[str], options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None, allow_stream: bool = True) -> FileRun:
    """Read, calibrate, estimate and (if ``output``) write one recording.

    ``output`` ending in ``.parquet`` writes Parquet, anything else CSV. Library warnings
    (units, timing) are collected in ``FileRun.warnings`` rather than printed.
    """
    from dcmimu.filter import estimate
    from dcmimu.io import read

    try:
        params = Params.from_dict(dict(options.params))
    except (TypeError, ValueError) as exc:
        raise InputError(f"parameters: {exc}") from None
    if _streams(path, output, options, allow_stream):
        return _process_streamed(path, output, options, params, progress)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DcmimuWarning)
        rec = read(path, columns=list(options.columns) if options.columns else None, gyr_unit=options.gyr_unit,
                   acc_unit=options.acc_unit, time_unit=options.time_unit, rate=options.rate, topic=options.topic,
                   delimiter=options.delimiter, skip_rows=options.skip_rows, mag_unit=options.mag_unit)
        mag = _magnetometer(path, rec.mag, options)
        gyr, acc, mag = _calibrated(path, rec, rec.gyr, rec.acc, mag, options)
        heading = None
        if mag is not None:
            from dcmimu import heading as _h

            if options.mag_axes:
                mag = mag @ _h.parse_axes(options.mag_axes).T
            heading = _h.HeadingParams(declination=math.radians(options.declination_deg))
        try:
            res = estimate(gyr, acc, params=params, init=options.init, smooth=options.smooth, progress=progress,
                           mag=mag, heading=heading, **rec.timing())
        except InputError as exc:  # the data of this file cannot be filtered: say which file
            if str(path) in str(exc):
                raise
            raise InputError(f"{path}: {exc}") from None
        if mag is not None and np.mean(res.mag_status == 1) > 0.5:
            _check_mag_axes(path, gyr, acc, mag, params, options, rec)
        err = None
        if rec.ref_quat is not None and rec.movement is not None:
            from dcmimu.experiments.metrics import rmse

            try:
                err = rmse(res.quat, rec.ref_quat, rec.movement, remove_heading="none" if mag is not None else "first")
            except ValueError:
                err = None
        if output:
            _write(output, res, rec, options)
    return FileRun(res, rec, [str(w.message) for w in caught], err, _summary(res, rec))


def _process_streamed(path, output, options: Options, params: Params, progress) -> FileRun:
    """A large CSV in chunks (:func:`dcmimu.io.stream.run_csv`): only the output file holds the rows."""
    from dcmimu.heading import HeadingParams
    from dcmimu.io import stream

    read_kw = dict(columns=list(options.columns) if options.columns else None, gyr_unit=options.gyr_unit,
                   acc_unit=options.acc_unit, time_unit=options.time_unit, delimiter=options.delimiter,
                   skip_rows=options.skip_rows, mag_unit=options.mag_unit)
    summ = stream.run_csv(path, output, params=params, init=options.init, rate=options.rate, frame=options.frame,
                          quat_order=options.quat_order, read_kw=read_kw, progress=progress, mag=options.mag,
                          heading=HeadingParams(declination=math.radians(options.declination_deg)),
                          mag_axes=options.mag_axes)
    return FileRun(None, None, summ.pop("warnings"), None, summ)


def _magnetometer(path, mag: Optional[np.ndarray], options: Options) -> Optional[np.ndarray]:
    """The magnetometer rows to use, or None: never with ``mag=False``; not when its columns hold
    nothing usable (a warning; an error when one was required with ``mag=True``)."""
    from dcmimu.heading import usable

    if options.mag is False:
        return None
    if mag is None:
        if options.mag:
            raise InputError(f"{path}: a magnetometer was required (mag=True; CLI: --mag), but this file has none "
                             "(CSV: mx, my, mz columns; BROAD: imu_mag; ULog: vehicle_magnetometer or sensor_mag; "
                             "ROS: one sensor_msgs/MagneticField topic)")
        return None
    if not usable(mag):
        if options.mag:
            raise InputError(f"{path}: a magnetometer was required (mag=True; CLI: --mag), but its columns hold no "
                             "usable sample (all zero or empty)")
        warnings.warn(f"{path}: the magnetometer columns hold no usable sample (all zero or empty); the "
                      "heading stays relative", DcmimuWarning, stacklevel=3)
        return None
    return mag


def _calibrated(path, rec, gyr, acc, mag, options: Options):
    """gyr, acc (and mag, in its own axes, as it was fitted) through ``options.calibration``."""
    if not options.calibration:
        return gyr, acc, mag
    from dcmimu import calibration

    cal = calibration.load(options.calibration)
    temp = None
    if rec.temperature is not None:
        temp = calibration.smooth_temperature(rec.temperature)
    elif cal.temperature_dependent:
        raise InputError(f"{path}: no temperature column, but {options.calibration} depends on temperature; "
                         "log the IMU temperature (a temp column) or use a calibration without slopes")
    gyr, acc = cal.apply(gyr, acc, temp)
    if mag is not None and cal.mag is not None:
        mag = cal.apply_mag(mag)
    return gyr, acc, mag


def _write(output, res, rec, options: Options) -> None:
    """The result table to ``output`` (Parquet for *.parquet, else CSV), through a .part file so
    that a half-written output is never left behind."""
    from dcmimu.io import write_csv, write_parquet

    kw = dict(t=rec.t, t_ns=rec.t_ns if options.rate is None else None, frame=options.frame,
              quat_order=options.quat_order)
    tmp = f"{output}.part"
    if str(output).lower().endswith(".parquet"):
        write_parquet(tmp, res, **kw)
    else:
        write_csv(tmp, res, **kw)
    os.replace(tmp, output)


# ------------------------------------------------------------------------------------ many files

SUMMARY_COLUMNS = ("file", "output", "status", "message", "samples", "duration_s", "rate_hz", "jitter",
                   "gyr_skipped", "acc_missing", "bias_x_dps", "bias_y_dps", "bias_z_dps", "warnings",
                   "inclination_deg", "heading_deg", "seconds")


def expand(inputs: Sequence[str]) -> list[str]:
    """Inputs with glob patterns expanded (sorted, duplicates removed, order kept)."""
    out: list[str] = []
    for s in inputs:
        hits = sorted(glob.glob(s, recursive=True)) if any(c in s for c in "*?[") else [s]
        if not hits:
            raise InputError(f"{s}: no file matches")
        out += [h for h in hits if h not in out]
    if not out:
        raise InputError("no input files")
    return out


RESERVED = ("summary.csv",)


def output_names(paths: Sequence[str], out_dir, suffix: str = ".csv") -> list[pathlib.Path]:
    """One distinct output per input, named after the input. Names that clash get the input's
    folder prefixed, then its extension (``a.csv`` and ``a.h5`` give ``a_csv`` and ``a_h5``),
    then a number; the summary's name is never taken."""
    d = pathlib.Path(out_dir)
    absp = [os.path.abspath(p) for p in paths]
    common = os.path.commonpath(absp) if len(absp) > 1 else os.path.dirname(absp[0])
    stems = [pathlib.Path(p).stem for p in paths]
    names = []
    for p, s in zip(absp, stems):
        if stems.count(s) > 1:
            rel = pathlib.Path(os.path.relpath(p, common))
            s = "__".join(rel.with_suffix("").parts)
        names.append(s)
    for i, (p, s) in enumerate(zip(absp, names)):  # still clashing: the same stem, other extensions
        if names.count(s) > 1 or f"{s}{suffix}" in RESERVED:
            names[i] = f"{s}_{pathlib.Path(p).suffix.lstrip('.') or 'noext'}"
    seen: dict[str, int] = {}
    out = []
    for s in names:
        k = seen.get(s, 0)
        seen[s] = k + 1
        name = f"{s}{suffix}" if k == 0 else f"{s}_{k}{suffix}"
        while name in RESERVED:
            name = "_" + name
        out.append(d / name)
    return out


def _up_to_date(src: str, out: pathlib.Path, digest: str) -> bool:
    side = out.with_name(out.name + ".json")
    if not (out.exists() and side.exists()):
        return False
    try:
        meta = json.loads(side.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    st = os.stat(src)
    return meta.get("digest") == digest and meta.get("input_mtime_ns") == st.st_mtime_ns and \
        meta.get("input_size") == st.st_size


def _job(src: str, out: str, options: Options, digest: str) -> dict:
    """One file, as a summary row; never raises (errors become an ``error`` row)."""
    t0 = time.perf_counter()
    row = dict.fromkeys(SUMMARY_COLUMNS)
    row.update(file=src, output=out, status="ok", message="")
    try:
        st = os.stat(src)  # before processing: an input that changes meanwhile is redone next time
        fr = process_file(src, out, options)
        sm = fr.summary
        row.update(samples=sm["samples"], duration_s=round(sm["duration_s"], 6), rate_hz=round(sm["rate_hz"], 6),
                   jitter=round(sm["jitter"], 6), gyr_skipped=sm["gyr_skipped"], acc_missing=sm["acc_missing"],
                   warnings="; ".join(fr.warnings))
        if sm.get("gyr_bias") is not None:  # at the end of the recording, in the output frame's body axes
            from dcmimu.orientation import body_matrix

            b = np.degrees(body_matrix(options.frame) @ sm["gyr_bias"])
            row.update(bias_x_dps=round(float(b[0]), 6), bias_y_dps=round(float(b[1]), 6), bias_z_dps=round(float(b[2]), 6))
        if fr.errors is not None:
            row.update(inclination_deg=round(fr.errors.inclination, 6), heading_deg=round(fr.errors.heading, 6))
        pathlib.Path(out + ".json").write_text(json.dumps(dict(digest=digest, input_mtime_ns=st.st_mtime_ns,
                                                               input_size=st.st_size)))
    except InputError as exc:
        row.update(status="error", message=str(exc))
    except Exception as exc:  # a bug or an unreadable file must not stop the other files
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row["seconds"] = round(time.perf_counter() - t0, 3)
    return row


def run(paths: Sequence[str], out_dir, options: Options = Options(), *, jobs: int = 1, client=None,
        force: bool = False, suffix: str = ".csv", progress: Optional[Callable[[dict], None]] = None) -> list[dict]:
    """Process many files; returns the summary rows (in input order) and writes ``summary.csv``.

    ``jobs`` > 1 uses a local process pool; ``client`` (a ``distributed.Client``) sends the
    same jobs to a Dask cluster. ``progress`` is called with each finished row.
    """
    given = expand(paths)
    paths = [os.path.abspath(p) for p in given]  # workers may run elsewhere: resolve here
    d = pathlib.Path(out_dir).resolve()
    d.mkdir(parents=True, exist_ok=True)
    outs = output_names(paths, d, suffix)
    digest = options.digest()
    rows: dict[int, dict] = {}
    todo = []
    for i, (src, out) in enumerate(zip(paths, outs)):
        if not force and os.path.exists(src) and _up_to_date(src, out, digest):
            rows[i] = dict(dict.fromkeys(SUMMARY_COLUMNS), file=given[i], output=str(out), status="skipped",
                           message="output up to date (use force to redo)")
            if progress:
                progress(rows[i])
        else:
            todo.append((i, src, str(out)))

    def done(i, row):
        row["file"] = given[i]  # as the user gave it
        rows[i] = row
        if progress:
            progress(row)

    interrupted = False
    try:
        if client is not None:
            _run_dask(client, todo, options, digest, done)
        elif jobs > 1 and len(todo) > 1:
            _run_pool(jobs, todo, options, digest, done)
        else:
            for i, src, out in todo:
                done(i, _job(src, out, options, digest))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for i, src, out in todo:  # whatever did not finish is in the summary too
            if i not in rows:
                rows[i] = dict(dict.fromkeys(SUMMARY_COLUMNS), file=given[i], output=out, status="error",
                               message="interrupted before it finished" if interrupted else "not run")
        table = [rows[i] for i in range(len(paths))]
        write_summary(table, d / "summary.csv")
    if interrupted:
        raise KeyboardInterrupt
    return table


def _failed(src: str, out: str, exc: BaseException) -> dict:
    row = dict(dict.fromkeys(SUMMARY_COLUMNS), file=src, output=out, status="error")
    row["message"] = f"the worker died twice on this file ({type(exc).__name__}: {exc})"
    return row


def _run_pool(jobs, todo, options, digest, done) -> None:
    """A local process pool. When a worker dies (killed, out of memory) the pool breaks and
    every unfinished file with it; those are retried one at a time, each in a worker of its
    own, so that only the file that kills its worker is recorded as failed."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    broken = []
    with ProcessPoolExecutor(max_workers=jobs, initializer=_die_with_parent) as pool:
        futs = {pool.submit(_job, src, out, options, digest): (i, src, out) for i, src, out in todo}
        try:
            for fut in as_completed(futs):
                i, src, out = futs[fut]
                try:
                    done(i, fut.result())
                except BrokenProcessPool:
                    broken.append((i, src, out))
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    for i, src, out in broken:
        with ProcessPoolExecutor(max_workers=1, initializer=_die_with_parent) as alone:
            try:
                done(i, alone.submit(_job, src, out, options, digest).result())
            except BrokenProcessPool as exc:
                done(i, _failed(src, out, exc))


def _die_with_parent() -> None:
    """Pool workers end when the main process does (Linux: PR_SET_PDEATHSIG), instead of
    writing outputs for a run nobody waits for."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _run_dask(client, todo, options, digest, done) -> None:
    """Jobs on a Dask cluster, with absolute paths (workers share the filesystem, not the
    working directory); a job whose worker dies is resubmitted once."""
    from distributed import as_completed

    futs = {client.submit(_job, src, out, options, digest, pure=False): (i, src, out, 0) for i, src, out in todo}
    ac = as_completed(futs)
    for fut in ac:
        i, src, out, k = futs.pop(fut)
        try:
            done(i, fut.result())
        except Exception as exc:  # KilledWorker, lost connection: once more, then failed
            if k == 0:
                nf = client.submit(_job, src, out, options, digest, pure=False)
                futs[nf] = (i, src, out, 1)
                ac.add(nf)
            else:
                done(i, _failed(src, out, exc))




def write_summary(rows: list[dict], path) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(SUMMARY_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None or (isinstance(r.get(k), float) and math.isnan(r[k])) else r[k])
                        for k in SUMMARY_COLUMNS})
