"""The ``dcmimu`` command line: parse arguments, call the library, print."""

from __future__ import annotations

import contextlib
import pathlib
import sys
import warnings

import click
import numpy as np

from dcmimu.errors import DcmimuWarning, InputError

EXAMPLES_RUN = """
\b
Examples:
  dcmimu run log.csv -o attitude.csv
  dcmimu run log.csv --gyr-unit deg/s --acc-unit g --rate 200 --plot attitude.png
  dcmimu run log.csv --columns time,wx,wy,wz,ax,ay,az --time-unit ms
  dcmimu run trial.hdf5 --paper -o paper.csv
  dcmimu run trial.hdf5 --smooth -o smoothed.csv
  dcmimu run flight.ulg --frame ned -o attitude.parquet
  dcmimu run recording.bag --topic /imu/data --quat-order xyzw -o out.csv
  dcmimu run log_with_mag.csv --declination 8.5 -o att.csv   # absolute heading, true north
  dcmimu run log_with_mag.csv --calibration cal.json          # iron from `dcmimu calibrate mag`
\b
Input: CSV with a header (columns found by name: t/time/timestamp, gx/gyr_x/gyro_x/...,
ax/acc_x/accel_x/...; units from the names too: 'gx (deg/s)', 'ax [g]', 'gx_dps', 'ax_g',
'time_ms') or without one (6 columns gx..az, or 7 with time first), comma,
semicolon or tab separated; BROAD-style HDF5 or MAT (imu_gyr, imu_acc, sampling_rate);
PX4 ULog .ulg (sensor_combined or vehicle_imu; FRD axes converted); ROS 1 .bag or ROS 2
bag folder/.db3/.mcap with sensor_msgs/Imu (--topic to choose). A magnetometer, when
there: CSV mx,my,mz (uT, or a unit in the header: 'mx (gauss)'), BROAD imu_mag, ULog
vehicle_magnetometer or sensor_mag, one ROS sensor_msgs/MagneticField topic.
Output (CSV, or Parquet for -o *.parquet; -o - for standard output; without -o only the
summary): time_ns (integer time kept exactly) or time_s, roll/pitch/yaw in degrees (ZYX;
yaw is relative, or absolute with a magnetometer), the quaternion (sensor to navigation;
--frame, --quat-order), gyro biases and their 1-sigma in deg/s in the output frame's body
axes; with a magnetometer heading_std_deg and mag_status (0 used, 1 disturbed and left
out, 2 no sample, 3 new hard iron); and a status (0 full step, 1 no accelerometer update,
2 gyroscope sample skipped: missing or a glitch, 3 filter restarted: after a gap or a
non-finite state). One row per input row.
"""


PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg")


class OutFile(click.ParamType):
    """An output file: its directory must exist; a figure gets a known format (no suffix
    means .png); ``-`` is standard output where allowed."""

    name = "FILE"

    def __init__(self, plot: bool = False, stdout: bool = False) -> None:
        self.plot = plot
        self.stdout = stdout

    def convert(self, value, param, ctx):
        if self.stdout and value == "-":
            return "-"
        p = pathlib.Path(value)
        if self.plot:
            if p.suffix == "":
                p = p.with_suffix(".png")
            elif p.suffix.lower().lstrip(".") not in PLOT_FORMATS:
                self.fail(f"{value}: figures are written as {', '.join(PLOT_FORMATS)}, not {p.suffix}", param, ctx)
        if p.is_dir():
            self.fail(f"{value} is a directory; give a file name", param, ctx)
        parent = p.parent if str(p.parent) else pathlib.Path(".")
        if not parent.is_dir():
            self.fail(f"the directory {parent} does not exist (create it first)", param, ctx)
        return str(p)


def _reading_options(f):
    """The options that say how to read a file, declared once (run, batch, calibrate)."""
    for opt in reversed([
            click.option("--gyr-unit", type=click.Choice(["rad/s", "deg/s"]), default=None,
                         help="Unit of the gyroscope columns (default: the one in the CSV header, e.g. "
                              "'gx (deg/s)' or 'gx_dps', else rad/s)."),
            click.option("--acc-unit", type=click.Choice(["m/s2", "g"]), default=None,
                         help="Unit of the accelerometer columns (default: the header's, else m/s2)."),
            click.option("--time-unit", type=click.Choice(["s", "ms", "us", "ns"]), default=None,
                         help="Unit of the time column (default: the header's, e.g. 't_ms' or "
                              "'timestamp [ns]', else s)."),
            click.option("--delimiter", help="CSV field separator (one character, or tab/space; default: found "
                                             "from the data)."),
            click.option("--skip-rows", type=click.IntRange(min=0), default=0, show_default=True,
                         help="Lines to skip at the top of a CSV before its header.")]):
        f = opt(f)
    return f


@contextlib.contextmanager
def _user_errors():
    """Print library warnings as one line each; turn input errors into exit code 2."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DcmimuWarning)
        try:
            yield
        except InputError as exc:
            _flush(caught)
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)
        _flush(caught)


def _flush(caught) -> None:
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    caught.clear()


def _filter_options(f):
    """Which filter and how it starts (run, batch)."""
    for opt in reversed([
            click.option("--g0", type=float, help="Local gravity in m/s^2 (default 9.8189, Helsinki)."),
            click.option("--paper", is_flag=True, help="Use the published filter exactly (Params.paper())."),
            click.option("--params", "params_file", type=click.Path(dir_okay=False),
                         help="Parameters from a JSON file (as written by `dcmimu tune --out`)."),
            click.option("--init", type=click.Choice(["accel", "params"]), default="accel", show_default=True,
                         help="Start from the first accelerometer sample, or level (the paper's x0)."),
            click.option("--calibration", "cal_file", type=click.Path(dir_okay=False),
                         help="Apply this calibration (from `dcmimu calibrate`) first; uses the temperature column."),
            click.option("--smooth", is_flag=True, help="Offline: smoother over the whole recording (each "
                         "estimate uses past and future samples): the Rauch-Tung-Striebel pass gives the bias, "
                         "then the filter run forward and backward with it, combined.")]):
        f = opt(f)
    return f


def _output_options(f):
    """How the output table is written (run, batch)."""
    for opt in reversed([
            click.option("--frame", type=click.Choice(["enu", "nwu", "ned"]), default="enu", show_default=True,
                         help="Output frame (docs/conventions.md): enu (z up, FLU body), nwu, or ned (z down, "
                              "FRD body)."),
            click.option("--quat-order", type=click.Choice(["wxyz", "xyzw"]), default="wxyz", show_default=True,
                         help="Quaternion column order in the output.")]):
        f = opt(f)
    return f


def _mag_options(f):
    """How the magnetometer is used (run, batch)."""
    for opt in reversed([
            click.option("--mag/--no-mag", "mag", default=None,
                         help="Use the file's magnetometer for an absolute heading (default: when the file has "
                              "one), or never; --mag makes one required."),
            click.option("--mag-unit", type=click.Choice(["uT", "gauss", "mG", "nT", "mT", "T"]), default=None,
                         help="Unit of the magnetometer columns mx, my, mz (default: the header's, else uT)."),
            click.option("--declination", "declination_deg", type=click.FloatRange(-180, 180), default=0.0,
                         show_default=True,
                         help="Magnetic declination in degrees, east positive: the heading is then to true north."),
            click.option("--mag-axes", help="Which magnetometer axis is each IMU axis, with a sign, when they "
                                            "differ, e.g. y,x,-z (an MPU-9250's); run says so when it looks wrong.")]):
        f = opt(f)
    return f


def _options(columns, gyr_unit, acc_unit, time_unit, rate, topic, g0, paper, params_file, init, cal_file, smooth,
             frame, quat_order, delimiter=None, skip_rows=0, mag=None, mag_unit=None, declination_deg=0.0,
             mag_axes=None):
    """The per-file options of `run` and `batch`, validated."""
    from dcmimu.batch import Options
    from dcmimu.params import Params

    if paper and params_file:
        raise InputError("give either --paper or --params, not both")
    params = Params.paper() if paper else Params.load(params_file) if params_file else Params()
    if g0 is not None:
        try:
            params = params.replace(g0=g0)
        except ValueError as exc:
            raise InputError(str(exc)) from None
    if cal_file:
        from dcmimu import calibration

        calibration.load(cal_file)  # fail early on a bad file
    cols = tuple(c.strip() for c in columns.split(",")) if columns else None
    if mag_axes:
        from dcmimu.heading import parse_axes

        parse_axes(mag_axes)  # fail early on a bad value
    return Options(columns=cols, gyr_unit=gyr_unit, acc_unit=acc_unit, time_unit=time_unit, rate=rate, topic=topic,
                   params=params.to_dict(), init=init, calibration=cal_file, smooth=smooth, frame=frame,
                   quat_order=quat_order, delimiter=delimiter, skip_rows=skip_rows, mag=mag, mag_unit=mag_unit,
                   declination_deg=float(declination_deg), mag_axes=mag_axes)


def _dask_client(address: str):
    """A connected ``distributed.Client``, or a clear error."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--dask needs dask.distributed: pip install 'dcmimu[dask]'") from None
    try:
        return Client(address, timeout="5s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r} (expected e.g. tcp://host:8786): "
                         f"{exc}") from None


def _pose(text):
    """--pose "roll,pitch" in degrees."""
    if not text:
        return (0.0, 0.0)
    try:
        r, p = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--pose takes roll,pitch in degrees (e.g. 0,-90), got {text!r}") from None
    return (r, p)


def _lazy_progress(desc: str):
    """A progress callback that opens a tqdm bar on its first call for long inputs; and a closer."""
    from dcmimu.filter import CHUNK

    state = {}

    def cb(done: int, n) -> None:  # n is None when the total is not known (a CSV streamed in chunks)
        if "bar" not in state:
            if n is not None and n <= CHUNK:
                state["bar"] = None
            else:
                from tqdm import tqdm

                state["bar"] = tqdm(total=n, desc=desc, unit="sample", unit_scale=True, file=sys.stderr)
        if state["bar"] is not None:
            state["bar"].update(done - state["bar"].n)

    def close() -> None:
        if state.get("bar") is not None:
            state["bar"].close()

    return cb, close


def _bias_line(b: np.ndarray, sd: np.ndarray, frame: str = "enu") -> str:
    """The summary line of a gyro bias and its 1-sigma (deg/s, in ``frame``'s body axes)."""
    return (f"gyro bias at the end [deg/s, {'FRD' if frame == 'ned' else 'FLU'} body axes]: "
            + ", ".join(f"{ax} {v:+.3f} +- {e:.3f}" for ax, v, e in zip("xyz", b, sd)))


#: Subcommands that run the compiled filter (and so compile it on a machine's first run).
_FILTER_COMMANDS = {"run", "demo", "benchmark", "batch", "reproduce", "tune"}


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="dcmimu")
@click.pass_context
def main(ctx: click.Context) -> None:
    """Attitude (roll, pitch, relative yaw) and gyroscope biases from a 6-axis IMU.

    The DCM-IMU Kalman filter of Hyyti & Visala (2015). Start with `dcmimu demo`,
    then `dcmimu run YOUR_LOG.csv`. Units inside are SI: rad/s, m/s^2, s.
    """
    import dcmimu.filter as _filter

    if ctx.invoked_subcommand in _FILTER_COMMANDS:  # said when the filter is first run, if it must compile
        _filter.on_first_compile = lambda: click.echo(
            "dcmimu: compiling the filter for this machine (first run only, about 30 s) ...", err=True)


@main.command(epilog=EXAMPLES_RUN)
@click.argument("input", type=click.Path())
@click.option("-o", "--output", type=OutFile(stdout=True),
              help="Write the results (one row per input row) here: CSV, or Parquet for *.parquet; '-' for "
              "standard output. Without it only the summary is printed.")
@click.option("--columns", help="Comma-separated CSV columns (names or 0-based indices): gx,gy,gz,ax,ay,az, "
              "optionally with the time column first.")
@_reading_options
@click.option("--rate", type=float, help="Sampling rate in Hz (for files without a time column; overrides it).")
@_filter_options
@click.option("--topic", help="ULog message, optionally with its instance (vehicle_imu:1; default sensor_combined, else vehicle_imu) or ROS topic "
              "(default: the only sensor_msgs/Imu topic).")
@_output_options
@_mag_options
@click.option("--plot", type=OutFile(plot=True), help="Draw angles and biases into this figure (.png, .pdf, .svg).")
def run(input, output, columns, gyr_unit, acc_unit, time_unit, delimiter, skip_rows, rate, g0, paper, params_file, init, cal_file,
        smooth, topic, frame, quat_order, mag, mag_unit, declination_deg, mag_axes, plot) -> None:
    """Estimate attitude and gyro biases for one recording INPUT.

    With a magnetometer in the file (CSV mx,my,mz; BROAD imu_mag; ULog; ROS MagneticField)
    the heading is absolute (yaw 0 = x east, 90 = north); a separate heading filter uses it,
    so roll, pitch and the biases are the same as without it.
    """
    from dcmimu.batch import process_file
    from dcmimu.io import write_csv

    with _user_errors():
        opts = _options(columns, gyr_unit, acc_unit, time_unit, rate, topic, g0, paper, params_file, init, cal_file,
                        smooth, frame, quat_order, delimiter, skip_rows, mag, mag_unit, declination_deg, mag_axes)
        cb, close = _lazy_progress("filtering")
        try:
            fr = process_file(input, None if output == "-" else output, opts, progress=cb, allow_stream=not plot)
        finally:
            close()
        for w in fr.warnings:
            click.echo(f"warning: {w}", err=True)
        res, rec, sm = fr.result, fr.recording, fr.summary
        n_skip, n_pred, n_rst = sm["gyr_skipped"], sm["acc_missing"], sm.get("restarted", 0)
        if rec is not None and rec.source:  # what was read, and how: units, topic, axis conversion
            click.echo(f"read {rec.source}", err=True)
        click.echo(f"{sm['samples']} samples, {sm['duration_s']:.1f} s at {sm['rate_hz']:.4g} Hz"
                   + (f", {n_skip} gyroscope sample{'s' * (n_skip != 1)} skipped (not finite, or a glitch)"
                      if n_skip else "")
                   + (f", {n_pred} without accelerometer update" if n_pred else "")
                   + (f", the filter restarted {n_rst} time{'s' * (n_rst != 1)} (after a gap, or a non-finite state)"
                      if n_rst else "")
                   + (" (streamed in chunks)" if res is None else ""), err=True)
        if "mag_samples" in sm:
            click.echo(f"magnetometer: {sm['mag_samples']} samples for an absolute heading (ENU"
                       + (f", declination {opts.declination_deg:+g} deg" if opts.declination_deg else ", magnetic north")
                       + f"), {sm['mag_disturbed']} of them left out as disturbed"
                       + (f"; a fixed disturbance was taken as new hard iron {sm['mag_hard_iron']} times"
                          if sm["mag_hard_iron"] else "") + " (--no-mag: relative yaw)", err=True)
        if fr.errors is not None:
            e = fr.errors
            click.echo(f"error vs reference over the movement phase: inclination {e.inclination:.2f} deg, "
                       f"heading {e.heading:.2f} deg (RMSE" + (", absolute" if "mag_samples" in sm else
                                                              ", after removing its offset at the start")
                       + ")", err=True)
        if sm.get("gyr_bias") is not None:  # in the output frame's body axes, as the rows
            from dcmimu.orientation import body_matrix

            B = body_matrix(frame)
            b = np.degrees(B @ sm["gyr_bias"])
            click.echo(_bias_line(b, np.degrees(np.abs(B) @ sm["gyr_bias_std"]), frame), err=True)
            if rec is not None and rec.gyr_bias_true is not None:  # a simulation that carries its truth
                bt = np.degrees(B @ rec.gyr_bias_true[-1])
                click.echo("  true (from the file): " + ", ".join(f"{ax} {v:+.3f}" for ax, v in zip("xyz", bt))
                           + f"; error {np.linalg.norm(b - bt):.3f} deg/s", err=True)
        if sm.get("gyr_scale") is not None:
            click.echo("gyro scale-factor error estimate [%, + = reads high]: "
                       + ", ".join(f"{100 * v:+.2f}" for v in sm["gyr_scale"]), err=True)
        if output == "-":
            sys.stdout.write(write_csv(None, res, t=rec.t, t_ns=rec.t_ns if rate is None else None, frame=frame,
                                       quat_order=quat_order))
        elif output:
            click.echo(f"wrote {output}", err=True)
        else:
            click.echo("(no rows written: give -o FILE, or -o - for standard output)", err=True)
        if plot:
            from dcmimu.experiments.plots import plot_result

            plot_result(res, plot, t=rec.t, ref_quat=rec.ref_quat, title=str(input))
            click.echo(f"wrote {plot}", err=True)


@main.command()
@click.option("--plot", type=OutFile(plot=True), default="dcmimu-demo.png", show_default=True,
              help="Where to write the figure (.png, .pdf, .svg).")
def demo(plot) -> None:
    """Run on the sample recording shipped with dcmimu and compare with its ground truth.

    The sample is 55 s of BROAD trial 02 (slow rotations; Laidig et al., Data 2021,
    CC BY 4.0) with an optical reference. Prints the RMSE of inclination and heading
    over the movement phase for the default and the published parameters, and draws
    the default run.
    """
    from dcmimu.experiments.demo import CREDIT, run_demo, sample_path
    from dcmimu.experiments.plots import plot_result

    with _user_errors():
        d = run_demo()
        rec = d.recording
        click.echo(f"sample: {sample_path().name}, {len(rec)} samples at {rec.rate:.1f} Hz ({rec.duration():.0f} s)")
        click.echo(f"  {'parameters':<12}{'inclination':>14}{'heading':>10}   (RMSE, deg, movement phase)")
        for name, e in d.errors.items():
            click.echo(f"  {name:<12}{e.inclination:>14.2f}{e.heading:>10.2f}")
        if "default+mag" in d.errors:
            click.echo("  (default+mag: absolute heading from the magnetometer, no offset removed; the others'\n"
                       "   relative yaw is compared after removing its offset at the first moving sample)")
        res = d.results["default"]
        click.echo("  " + _bias_line(np.degrees(res.bias[-1]), np.degrees(res.bias_std[-1])))
        if res.gyr_scale is not None:
            click.echo("  gyro scale-factor error estimate [%, + = reads high]: " + ", ".join(f"{100 * v:+.2f}" for v in res.gyr_scale))
        plot_result(res, plot, ref_quat=rec.ref_quat, title="dcmimu demo: BROAD trial 02 excerpt", credit=CREDIT)
        click.echo(f"wrote {plot}")
        click.echo(CREDIT)


BROAD_ESTIMATORS = "dcmimu,dcmimu-smooth,dcmimu-paper,madgwick,mahony,vqf,vqf-offline,imufusion"


@main.group()
def benchmark() -> None:
    """Compare estimators on recordings with a reference."""


EXAMPLES_BENCH = """
\b
Examples:
  dcmimu benchmark broad ../shared/data/broad
  dcmimu benchmark broad DIR --estimators dcmimu,vqf,vqf-offline --bias 4 --from-motion
  dcmimu benchmark broad DIR --9d          # with the magnetometer: absolute heading
  dcmimu benchmark broad DIR --decimate 3  # the same trials at a third of the rate
  dcmimu benchmark broad DIR --before 2    # each run begun 2 s before the motion
\b
Estimators: dcmimu (Params()), dcmimu-smooth (two-filter), dcmimu-smooth-rts (the RTS pass
alone), dcmimu-paper, dcmimu-cpp, madgwick, mahony,
and, when installed (pip install 'dcmimu[compare]'), vqf, vqf-clip10, vqf-offline,
vqf-offline-clip10, imufusion. Errors with BROAD's definitions over the movement phase:
inclination, heading (after removing the heading offset at the first moving sample) and
total, RMSE in degrees.
"""


@benchmark.command(epilog=EXAMPLES_BENCH)
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--estimators", default=BROAD_ESTIMATORS,
              show_default=True, help="Comma-separated names (peers that are not installed are left out). With "
              "--9d: dcmimu, dcmimu-smooth, vqf, vqf-offline, imufusion (default the first four).")
@click.option("--9d", "nine_d", is_flag=True, help="With the magnetometer (imu_mag): absolute heading, compared "
              "without removing an offset; the table gives total / heading / inclination.")
@click.option("--bias", "bias", type=float, default=0.0, show_default=True,
              help="Constant gyro bias added to every axis, deg/s.")
@click.option("--from-motion", is_flag=True, help="Start every run at the trial's first moving sample.")
@click.option("--before", "before_s", type=click.FloatRange(min=0.0), default=None,
              help="Start every run this many seconds before the trial's first moving sample (implies "
              "--from-motion): a log begun shortly before the motion. BROAD's trials rest about 40 s first.")
@click.option("--trials", help="Comma-separated trial name prefixes (default: every .hdf5 file in DIRECTORY).")
@click.option("--shift-ms", type=float, default=0.0, show_default=True,
              help="Compare every estimate predicted this far ahead with the gyroscope (IMU/reference time offset; BROAD's IMU lags its reference by ~2.4, see benchmarks/timing.py).")
@click.option("--decimate", type=click.IntRange(min=1), default=1, show_default=True,
              help="Keep every Nth sample (the gyroscope averaged over the N it stands for): the same motion at "
              "1/N of the rate.")
@click.option("--out", "out", type=click.Path(file_okay=False), help="Write benchmark.csv, benchmark.json and "
              "benchmark.png here.")
def broad(directory, estimators, bias, from_motion, before_s, trials, shift_ms, decimate, out, nine_d) -> None:
    """Errors of each estimator on the BROAD trials (HDF5) in DIRECTORY."""
    from dcmimu.experiments import benchmark as bm

    with _user_errors():
        if nine_d and estimators == BROAD_ESTIMATORS:
            estimators = "dcmimu,dcmimu-smooth,vqf,vqf-offline"
        names = [n.strip() for n in estimators.split(",") if n.strip()]
        ests = bm.estimators9(names) if nine_d else bm.estimators(names)
        missing = [n for n in names if n not in ests]
        if missing:
            click.echo(f"note: not installed, left out: {', '.join(missing)} (pip install 'dcmimu[compare]')", err=True)
        tr = bm.load_trials(directory, [t.strip() for t in trials.split(",")] if trials else None)
        tr = [t.decimated(decimate) for t in tr]
        from tqdm import tqdm

        with tqdm(total=len(tr) * len(ests), desc="benchmark", unit="run", file=sys.stderr) as bar:
            res = bm.run_benchmark(tr, ests, bias_deg_s=bias, from_motion=from_motion or before_s is not None,
                                   progress=lambda e, t: bar.update(1), shift_s=shift_ms * 1e-3, nine_d=nine_d,
                                   before_s=before_s or 0.0)
        click.echo(bm.format_table(res))
        if out:
            from dcmimu.experiments.demo import credit_for
            from dcmimu.experiments.plots import plot_benchmark

            paths = bm.save(res, out)
            png = paths[0].with_suffix(".png")
            plot_benchmark(res, png, credit=credit_for(res.trials))
            click.echo("wrote " + ", ".join(str(p) for p in paths + [png]), err=True)


EXAMPLES_FILES = """
\b
Examples:
  dcmimu benchmark files ../shared/data/vehicles
  dcmimu benchmark files flight.ulg robot.bag trial.hdf5 --out bench/
  dcmimu benchmark files log.csv --estimators dcmimu,vqf --plot
\b
Inputs: BROAD HDF5/MAT (opt_quat; errors over the movement phase), ROS bags (the
sensor_msgs/Imu orientation, e.g. a magnetometer-aided IMU's own estimate), PX4 ULogs
(vehicle_attitude, interpolated to the IMU samples), CSVs with columns ref_qw, ref_qx,
ref_qy, ref_qz (sensor to navigation, z up; with true_bias_x..z, as `dcmimu simulate`
writes them, also the bias error). A directory means every such file in it.
\b
Per file and estimator: inclination RMSE and yaw-change RMSE (deg; the heading offset at
the first evaluated sample removed, so a 6-axis filter's relative yaw can be compared),
the yaw drift (deg/min, the slope of the unwrapped heading error: it still ranks filters
once a heading error has wrapped and its RMSE saturates near 104 deg), and the largest
|bias| on each axis (deg/s) with the time it happened. With --out: a
CSV, a JSON and, with --plot, a figure of yaw change and bias over time per file.
Estimators: dcmimu (Params()), dcmimu-smooth, dcmimu-smooth-rts, dcmimu-paper, and when
installed (pip install 'dcmimu[compare]') vqf, vqf-offline, imufusion.
"""


def _recording_benchmark(cases, estimators, out, plot, stem):
    from dcmimu.experiments import recordings as rb

    names = [n.strip() for n in estimators.split(",") if n.strip()]
    ests = rb.estimators(names)
    missing = [n for n in names if n not in ests]
    if missing:
        click.echo(f"note: not installed, left out: {', '.join(missing)} (pip install 'dcmimu[compare]')", err=True)
    if plot and not out:
        raise InputError("--plot needs --out DIR (the figures are written there)")
    if out:
        _writable_dir(out)
    from tqdm import tqdm

    keep = {} if plot else None
    with tqdm(total=len(cases) * len(ests), desc="benchmark", unit="run", file=sys.stderr) as bar:
        tab = rb.evaluate(cases, ests, progress=lambda c, e: bar.update(1), keep=keep)
    click.echo(rb.format_table(tab))
    if out:
        paths = rb.save(tab, out, stem=stem)
        if plot:
            for c in cases:
                png = pathlib.Path(out) / f"{stem}-{pathlib.Path(c.name).stem}.png"
                rb.plot_case(c, keep[c.name], png)
                paths.append(png)
        click.echo("wrote " + ", ".join(str(p) for p in paths), err=True)


def _writable_dir(out) -> None:
    d = pathlib.Path(out)
    if d.exists() and not d.is_dir():
        raise InputError(f"--out {d}: exists and is not a directory")
    if not d.exists() and not d.parent.exists():
        raise InputError(f"--out {d}: the parent directory {d.parent} does not exist")


@benchmark.command(epilog=EXAMPLES_FILES)
@click.argument("paths", nargs=-1, required=True, type=click.Path())
@click.option("--estimators", default="dcmimu,dcmimu-smooth,dcmimu-paper,vqf,imufusion", show_default=True,
              help="Comma-separated names (peers that are not installed are left out).")
@click.option("--topic", help="ULog message or ROS topic of the IMU, when a file has several.")
@click.option("--out", "out", type=click.Path(file_okay=False), help="Write recordings.csv and recordings.json here.")
@click.option("--plot", is_flag=True, help="With --out: one figure per file (yaw change and bias over time).")
def files(paths, estimators, topic, out, plot) -> None:
    """Errors of each estimator on your own recordings with a reference (PATHS: files or directories)."""
    from dcmimu.experiments import recordings as rb

    with _user_errors():
        cases = rb.load_cases(paths, topic=topic)
        _recording_benchmark(cases, estimators, out, plot, "recordings")


EXAMPLES_PLATFORMS = """
\b
Examples:
  dcmimu benchmark platforms
  dcmimu benchmark platforms --platforms vehicle --rates 30,50 --grades consumer --plot --out sim/
  dcmimu benchmark platforms --platforms handheld --start 3   # logged once already moving
  dcmimu benchmark platforms --platforms multirotor --vibration 3   # an undamped flight controller
\b
Simulated platforms (dcmimu.simulate.platforms) with exact truth: a ground vehicle moving
from t = 0 (loops and figure-eights at 2-5 m/s2 lateral acceleration, braking, one stop,
engine and road vibration), a multirotor (hover with motor vibration, then aggressive
flight), a handheld sensor (turned in every direction while walking) and a walker (a phone
held in front while its carrier walks, turns and stops: the gait, not a moving gravity,
is what its accelerometer sees). Sensor grades:
consumer (MPU-6050-like, zero-rate offsets up to 5 deg/s) and industrial. Besides the
errors, the bias error after the first 10 s of motion and beyond the true offset's size.
--start S cuts the first S seconds of every trajectory: a log that begins in motion (the
handheld and the walker are past their 2 s rest and their start at 3 s). --vibration K multiplies each
platform's vibration by K (3: a multirotor whose accelerometer sees 4-5 m/s2 RMS from
its motors alone).
"""


@benchmark.command(epilog=EXAMPLES_PLATFORMS)
@click.option("--platforms", default="vehicle,multirotor,handheld,walker", show_default=True)
@click.option("--rates", default="30,50,100,200,1000", show_default=True, help="Sampling rates, Hz.")
@click.option("--grades", default="consumer,industrial", show_default=True)
@click.option("--seeds", default="0", show_default=True, help="Comma-separated seeds (trajectory and sensor draw).")
@click.option("--estimators", default="dcmimu,dcmimu-paper,vqf", show_default=True)
@click.option("--out", "out", type=click.Path(file_okay=False), help="Write platforms.csv and platforms.json here.")
@click.option("--plot", is_flag=True, help="With --out: one figure per case.")
@click.option("--start", "start", type=float, default=0.0, show_default=True,
              help="Seconds of each trajectory before the log begins (3: a handheld already moving).")
@click.option("--vibration", "vibration", type=float, default=1.0, show_default=True,
              help="Factor on each platform's vibration (0 = none).")
def platforms(platforms, rates, grades, seeds, estimators, out, plot, start, vibration) -> None:
    """Errors of each estimator on simulated vehicles, multirotors, handheld sensors and walkers."""
    import math

    from dcmimu.experiments import recordings as rb

    with _user_errors():
        try:
            rs = [float(r) for r in rates.split(",") if r.strip()]
            ss = [int(s) for s in seeds.split(",") if s.strip()]
        except ValueError:
            raise InputError("--rates takes numbers and --seeds integers, comma-separated") from None
        if not (start >= 0 and math.isfinite(start)):
            raise InputError("--start must be a non-negative number of seconds")
        if not (vibration >= 0 and math.isfinite(vibration)):
            raise InputError("--vibration must be a non-negative number (1 = the platform's own vibration)")
        cases = rb.platform_cases([p.strip() for p in platforms.split(",") if p.strip()], rs,
                                  [g.strip() for g in grades.split(",") if g.strip()], ss, start_s=start,
                                  vibration_scale=vibration)
        _recording_benchmark(cases, estimators, out, plot, "platforms")


EXAMPLES_SIM = """
\b
Examples:
  dcmimu simulate rotation -o rot.csv --device B
  dcmimu run rot.csv                         # prints the error against the true orientation
  dcmimu simulate acceleration -o acc.hdf5 --device A --bias 2
  dcmimu simulate warmup -o warm.csv --device B --rate 20
  dcmimu simulate random -o r.csv --duration 120 --jitter 0.2 --drop 0.01
  dcmimu simulate poses -o poses.csv --device B        # six static poses, for calibrate accel
  dcmimu simulate turntable -o table.csv --device B    # known rates, for calibrate gyro
  dcmimu simulate vehicle -o car.csv --rate 50 --grade consumer   # a platform, see below
  dcmimu benchmark files car.csv                       # every estimator against its truth
\b
Tests: rotation (one 6-D path driven at full, 1/2, 1/4 and 1/8 speed), acceleration (back
and forth along x, then y, then z at halving speeds, almost no rotation), warmup (static,
15 -> 35 C), random (smooth random rotation and translation), poses (each axis up and
down, still), turntable (known rates about each axis). Devices: A (industrial,
like a MicroStrain Inertia-Link), B (hobby board, like ITG-3200 + ADXL345), ideal (no
errors).
\b
Platforms (with --grade instead of --device; dcmimu.simulate.platforms): vehicle (drives
from the first sample: loops and figure-eights at 2-5 m/s^2, braking, a 6 s stop, engine
and road vibration; 150 s), multirotor (hover with motor vibration, then aggressive
manoeuvres; 120 s), handheld (2 s at rest, then turned every way while carried at a walk;
120 s), walker (a phone held in front while walking: 2 s still, gait, corridor turns, two
stops; 150 s); --start S logs from S s on (handheld --start 3: a sensor already moving);
--vibration K multiplies the platform's vibration by K. Grades:
consumer (MPU-6050-like, zero-rate offsets up to 5 deg/s, scale errors up to 2 %),
industrial (factory-calibrated, offsets up to 0.2 deg/s).
\b
CSV columns, with their units in the header: t (s), gx..gz (rad/s), ax..az (m/s2), temp
(C), ref_qw..ref_qz (true orientation, sensor to navigation, z up), movement, true_bias_x..z
(rad/s; `dcmimu benchmark files` then gives the bias error). The true gyro bias is printed.
"""


@main.command(epilog=EXAMPLES_SIM)
@click.argument("test", type=click.Choice(["rotation", "acceleration", "warmup", "random", "poses", "turntable",
                                           "vehicle", "multirotor", "handheld", "walker"]))
@click.option("-o", "--output", type=OutFile(), required=True, help="CSV or HDF5 (.h5/.hdf5).")
@click.option("--device", type=click.Choice(["A", "B", "ideal"]), help="For the tests (default B).")
@click.option("--grade", type=click.Choice(["consumer", "industrial"]),
              help="For the platforms: the sensor grade (default consumer).")
@click.option("--rate", type=float, default=150.0, show_default=True, help="Sampling rate, Hz.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--bias", "bias", type=float, default=0.0, show_default=True,
              help="Extra constant gyro bias on every axis, deg/s.")
@click.option("--jitter", type=float, default=0.0, show_default=True, help="Relative sample-time jitter (0..1).")
@click.option("--drop", type=float, default=0.0, show_default=True, help="Fraction of samples dropped (0..1).")
@click.option("--duration", type=float, help="Length in s (random: 60, warmup: 2400).")
@click.option("--temperature", type=float, default=25.0, show_default=True, help="C, for poses and turntable.")
@click.option("--pose", help="warmup: roll,pitch of the static sensor in degrees (e.g. 0,-90 for x up).")
@click.option("--start", "start", type=float, default=0.0, show_default=True,
              help="Platforms: seconds of the trajectory before the log begins (handheld 3: already moving).")
@click.option("--vibration", "vibration", type=float, default=None,
              help="Platforms: factor on the platform's vibration (default 1; 0 = none).")
def simulate(test, output, device, grade, rate, seed, bias, jitter, drop, duration, temperature, pose, start,
             vibration) -> None:
    """Write a simulated recording with its exact truth."""
    import math

    from dcmimu import simulate as sim

    with _user_errors():
        if not (rate > 0 and math.isfinite(rate)):
            raise InputError("--rate must be a positive number of Hz")
        if not 0 <= jitter < 1:
            raise InputError("--jitter must be in [0, 1)")
        if duration is not None and not duration > 0:
            raise InputError("--duration must be positive")
        platform = test in sim.PLATFORMS
        if platform and (device or jitter or drop):
            raise InputError(f"{test} is a platform: it takes --grade (consumer or industrial), not --device, "
                             "--jitter or --drop")
        if not platform and grade:
            raise InputError(f"--grade is for the platforms ({', '.join(sim.PLATFORMS)}); {test} takes --device")
        if not (start >= 0 and math.isfinite(start)):
            raise InputError("--start must be a non-negative number of seconds")
        if start and not platform:
            raise InputError(f"--start is for the platforms ({', '.join(sim.PLATFORMS)})")
        if vibration is not None and not platform:
            raise InputError(f"--vibration is for the platforms ({', '.join(sim.PLATFORMS)})")
        if vibration is not None and not (vibration >= 0 and math.isfinite(vibration)):
            raise InputError("--vibration must be a non-negative number (1 = the platform's own vibration)")
        if platform:
            s = sim.platform_recording(test, rate, grade or "consumer", seed=seed, duration_s=duration, start_s=start,
                                       vibration_scale=1.0 if vibration is None else vibration)
            _write_simulation(s, output, bias)
            return
        if test == "rotation":
            truth = sim.rotation_test(rate, seed=seed, jitter=jitter)
        elif test == "acceleration":
            truth = sim.acceleration_test(rate, seed=seed, jitter=jitter)
        elif test == "warmup":
            truth = sim.warmup(rate, duration_s=duration or 2400.0, jitter=jitter, seed=seed,
                               tilt_deg=_pose(pose))
        elif test == "poses":
            truth = sim.static_poses(rate, temperature_c=temperature)
        elif test == "turntable":
            truth = sim.turntable(rate, temperature_c=temperature)
        else:
            truth = sim.random_motion(duration or 60.0, rate, seed=seed, jitter=jitter)
        truth = sim.drop_samples(truth, drop, seed=seed)
        dev = sim.DEVICES.get(device or "B", sim.Device())
        s = sim.measure(truth, dev, seed=seed, rate=rate)
        if output.lower().endswith((".h5", ".hdf5", ".hdf")) and (jitter or drop):
            raise InputError("HDF5 output keeps only a sampling rate; use CSV (with timestamps) for --jitter/--drop")
        _write_simulation(s, output, bias)


def _write_simulation(s, output: str, bias_deg_s: float) -> None:
    """Write a Simulation (with ``bias_deg_s`` added to every gyro axis) as HDF5 or CSV, and say
    what it holds and its true gyro bias."""
    import math

    from dcmimu.io import write_recording_csv

    if bias_deg_s:
        s = s.with_gyr_bias(math.radians(bias_deg_s))
    if output.lower().endswith((".h5", ".hdf5", ".hdf")):
        s.write_hdf5(output)
    else:
        write_recording_csv(output, s.t, s.gyr, s.acc, s.temperature, s.quat, s.movement, s.gyr_bias_true)
    click.echo(f"wrote {output}: {len(s.t)} samples, {s.t[-1]:.1f} s, device {s.device.name}", err=True)
    b = np.degrees(np.atleast_2d(s.gyr_bias_true))
    click.echo("true gyro bias [deg/s, x y z]: " + ", ".join(f"{v:+.3f}" for v in b[0])
               + ("" if len(b) == 1 or np.allclose(b[0], b[-1], atol=5e-4) else
                  " at the start, " + ", ".join(f"{v:+.3f}" for v in b[-1]) + " at the end"), err=True)


@main.command()
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Folder for report.md and figures.")
@click.option("--quick", is_flag=True, help="One seed and three bias levels (under a minute).")
@click.option("--broad", "broad_dir", type=click.Path(file_okay=False),
              help="BROAD trials to run the protocol on too (default: ../shared/data/broad if it exists).")
@click.option("--no-broad", is_flag=True, help="Simulation only.")
def reproduce(out, quick, broad_dir, no_broad) -> None:
    """Reproduce the paper's experiments: report.md with Table 2/3 analogues and figures.

    Rotation and acceleration tests on simulated devices A and B (DCM-IMU as published,
    Madgwick beta = 0.1, Mahony Kp = 0.5, and dcmimu's default), RMSE against added gyro
    bias, the bias estimates converging, the temperature warm-up; and the same on BROAD
    rotation and translation trials.
    """
    import pathlib

    from tqdm import tqdm

    from dcmimu.experiments import reproduce as rp

    with _user_errors():
        if broad_dir is None and not no_broad:
            cand = pathlib.Path.cwd().parent / "shared" / "data" / "broad"
            broad_dir = str(cand) if cand.is_dir() else None
        if no_broad:
            broad_dir = None
        steps = 2 * 2 + 2 + 3 + (2 if broad_dir else 0)
        with tqdm(total=steps, desc="reproduce", unit="step", file=sys.stderr) as bar:
            def tick(msg):
                bar.set_postfix_str(msg)
                bar.update(1)
            rep = rp.run(quick=quick, broad_dir=broad_dir, progress=tick)
        path = rp.write_report(rep, out)
        held = sum(ok for _, ok, _ in rep.claims)
        click.echo(f"wrote {path} ({held} of {len(rep.claims)} claims hold"
                   + ("" if broad_dir else "; no BROAD directory, simulation only") + ")")


EXAMPLES_CAL = """
\b
Examples:
  dcmimu calibrate accel poses.csv -o cal.json          # one file with six static poses
  dcmimu calibrate accel up_x.csv down_x.csv ... -o cal.json
  dcmimu calibrate gyro table.csv --base cal.json -o cal.json   # needs ref_q* columns
  dcmimu calibrate gyro still.csv --static --base cal.json -o cal.json
  dcmimu calibrate temperature cold.json warm.json -o cal.json  # strategy (a)
  dcmimu calibrate temperature warmup_*.csv --base cal.json -o cal.json  # strategy (b)
  dcmimu calibrate mag turning.csv --base cal.json -o cal.json --plot mag.png
  dcmimu run log.csv --calibration cal.json
\b
Recording the data: accel - hold the IMU still for ~10 s with each axis up and down (six
poses), in one file or several; gyro - turn it about each axis both ways on a rate table
or robot that logs its orientation (ref_qw..ref_qz columns), or keep it still (--static,
bias only); temperature - calibrate at two temperatures, or cool the IMU and log it
while it warms up (static; one warm-up per pose for the accelerometer). Units: the same
--gyr-unit/--acc-unit/--time-unit options as `dcmimu run`; the file stores SI.
"""


def _read_many(inputs, units):
    from dcmimu.io import read

    if not inputs:
        raise InputError("give at least one input file")
    return [(str(p), read(p, **units)) for p in inputs]


def _units_options(f):
    f = _reading_options(f)
    for opt in reversed([
            click.option("--rate", type=float, help="Sampling rate, Hz (files without a time column)."),
            click.option("--base", type=click.Path(dir_okay=False),
                         help="Start from this calibration file: the parts not fitted are kept."),
            click.option("-o", "--output", type=OutFile(), required=True,
                         help="Calibration file (JSON) to write.")]):
        f = opt(f)
    return f


@main.group(epilog=EXAMPLES_CAL)
def calibrate() -> None:
    """Calibrate the accelerometer and gyroscope (the paper's 24-parameter model) and the
    magnetometer (hard and soft iron)."""


def _base(path):
    from dcmimu import calibration

    return calibration.load(path) if path else calibration.Calibration()


@calibrate.command("accel", epilog=EXAMPLES_CAL)
@click.argument("inputs", nargs=-1, type=click.Path(dir_okay=False))
@_units_options
@click.option("--g0", type=float, default=9.8189, show_default=True, help="Local gravity, m/s^2.")
@click.option("--min-static", type=float, default=3.0, show_default=True, help="Shortest static pose, s.")
def calibrate_accel(inputs, gyr_unit, acc_unit, time_unit, delimiter, skip_rows, rate, base, output, g0, min_static) -> None:
    """Six-position accelerometer calibration from static poses in INPUTS."""
    from dcmimu import calibration
    from dcmimu.calibration import workflows

    with _user_errors():
        recs = _read_many(inputs, dict(gyr_unit=gyr_unit, acc_unit=acc_unit, time_unit=time_unit, rate=rate,
                                        delimiter=delimiter, skip_rows=skip_rows))
        rep = workflows.accel_six_position(recs, g0, min_static_s=min_static, base=_base(base))
        calibration.save(rep.calibration, output)
        fit, temps = rep.fit, rep.temperatures
        click.echo(f"{len(rep.poses)} static poses, {fit.iterations} iterations")
        click.echo(f"  {'file':<24}{'pose':>6}{'samples':>9}  {'mean reading [m/s^2]':<28}{'|a|-g0 after':>14}")
        for (name, a, b, m), r in zip(rep.poses, fit.residuals):
            i = int(np.argmax(np.abs(m)))
            label = ("+" if m[i] > 0 else "-") + "xyz"[i] + " up"
            click.echo(f"  {pathlib.Path(name).name[:23]:<24}{label:>6}{b - a:>9}  "
                       f"{np.array2string(m, precision=3):<28}{r:>+14.4f}")
        click.echo("  bias [m/s^2]: " + ", ".join(f"{v:+.4f}" for v in fit.bias)
                   + "   gain: " + ", ".join(f"{v:.5f}" for v in fit.gain))
        if temps:
            click.echo(f"  at {np.mean(temps):.1f} C (pose temperatures {min(temps):.1f} .. {max(temps):.1f} C)")
        click.echo(f"wrote {output}", err=True)

@calibrate.command("gyro", epilog=EXAMPLES_CAL)
@click.argument("inputs", nargs=-1, type=click.Path(dir_okay=False))
@_units_options
@click.option("--static", "static", is_flag=True, help="Bias only, from the static parts (gain 1).")
def calibrate_gyro(inputs, gyr_unit, acc_unit, time_unit, delimiter, skip_rows, rate, base, output, static) -> None:
    """Gyroscope gain and bias against a reference rate (or bias only with --static)."""
    import math

    from dcmimu import calibration
    from dcmimu.calibration import workflows

    with _user_errors():
        recs = _read_many(inputs, dict(gyr_unit=gyr_unit, acc_unit=acc_unit, time_unit=time_unit, rate=rate,
                                        delimiter=delimiter, skip_rows=skip_rows))
        rep = workflows.gyro(recs, static=static, base=_base(base))
        if rep.fit is None:
            click.echo("static bias [deg/s]: " + ", ".join(f"{math.degrees(v):+.4f}" for v in rep.static_bias))
        else:
            fit = rep.fit
            click.echo(f"  {'axis':<6}{'gain':>10}{'bias [deg/s]':>14}{'rms [deg/s]':>13}{'samples':>9}")
            for i, ax in enumerate("xyz"):
                click.echo(f"  {ax:<6}{fit.gain[i]:>10.5f}{math.degrees(fit.bias[i]):>+14.4f}"
                           f"{math.degrees(fit.rms[i]):>13.4f}{fit.used[i]:>9}")
        calibration.save(rep.calibration, output)
        click.echo(f"wrote {output}", err=True)

@calibrate.command("mag", epilog=EXAMPLES_CAL)
@click.argument("inputs", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--mag-unit", type=click.Choice(["uT", "gauss", "mG", "nT", "mT", "T"]), default=None,
              help="Unit of the magnetometer columns (default: the header's, else uT).")
@click.option("--topic", help="ULog message or ROS topic of the IMU (the magnetometer is found beside it).")
@click.option("--rate", type=float, help="Sampling rate, Hz (files without a time column).")
@click.option("--base", type=click.Path(dir_okay=False),
              help="Start from this calibration file: the parts not fitted are kept.")
@click.option("-o", "--output", type=OutFile(), required=True, help="Calibration file (JSON) to write.")
@click.option("--plot", type=OutFile(plot=True), help="Draw the samples before and after the fit here.")
def calibrate_mag(inputs, mag_unit, topic, rate, base, output, plot) -> None:
    """Magnetometer hard and soft iron (ellipsoid fit) from INPUTS that turn the sensor
    slowly through every orientation, away from iron and magnets.

    `dcmimu run --calibration FILE` then applies it before the heading filter.
    """
    from dcmimu import calibration
    from dcmimu.calibration import workflows

    with _user_errors():
        recs = _read_many(inputs, dict(mag_unit=mag_unit, topic=topic, rate=rate))
        rep = workflows.magnetometer(recs, base=_base(base))
        fit, mc = rep.fit, rep.fit.calibration
        calibration.save(rep.calibration, output)
        click.echo(f"{fit.samples} magnetometer samples; direction coverage {fit.coverage:.3f} "
                   f"(1/3 = every direction alike)" + ("; too little for soft iron: hard iron only" if fit.hard_iron_only
                                                       else ""))
        click.echo("  hard iron [uT]: " + ", ".join(f"{v:+.2f}" for v in mc.hard_iron))
        click.echo("  soft iron:      " + "  ".join("[" + ", ".join(f"{v:.4f}" for v in row) + "]" for row in mc.soft_iron))
        click.echo(f"  field {mc.field_uT:.2f} uT; spread of |B| {100 * fit.spread_before:.2f} % before, "
                   f"{100 * fit.spread_after:.2f} % after")
        if plot:
            from dcmimu.experiments.plots import plot_mag_fit

            plot_mag_fit(rep.samples, mc, plot)
            click.echo(f"wrote {plot}", err=True)
        click.echo(f"wrote {output}", err=True)


@calibrate.command("temperature", epilog=EXAMPLES_CAL)
@click.argument("inputs", nargs=-1, type=click.Path(dir_okay=False))
@_units_options
@click.option("--window", type=int, default=501, show_default=True, help="Temperature moving average, samples.")
@click.option("--g0", type=float, default=9.8189, show_default=True)
def calibrate_temperature(inputs, gyr_unit, acc_unit, time_unit, delimiter, skip_rows, rate, base, output, window, g0) -> None:
    """Temperature dependence: two calibration files (cold, warm) or static warm-up recordings."""
    import math

    from dcmimu import calibration
    from dcmimu.calibration import workflows

    with _user_errors():
        if inputs and all(str(p).lower().endswith(".json") for p in inputs):
            rep = workflows.temperature_from_two([(p, calibration.load(p)) for p in inputs], base=_base(base))
            ta, tb = rep.info["temperatures"]
            click.echo(f"line through the calibrations at {ta:.1f} C and {tb:.1f} C")
        else:
            recs = _read_many(inputs, dict(gyr_unit=gyr_unit, acc_unit=acc_unit, time_unit=time_unit, rate=rate,
                                            delimiter=delimiter, skip_rows=skip_rows))
            rep = workflows.temperature_from_warmups(recs, g0, window=window, base=_base(base))
            lo, hi = rep.info["temperature_range"]
            click.echo(f"warm-up over {lo:.1f} .. {hi:.1f} C; {rep.note}")
        cal = rep.calibration
        click.echo("  gyro bias slope [deg/s/C]: " + ", ".join(f"{math.degrees(v):+.5f}" for v in cal.gyr.bias_slope))
        click.echo("  accel bias slope [m/s^2/C]: " + ", ".join(f"{v:+.5f}" for v in cal.acc.bias_slope))
        calibration.save(cal, output)
        click.echo(f"wrote {output}", err=True)

EXAMPLES_BATCH = """
\b
Examples:
  dcmimu batch 'logs/**/*.ulg' --out results/ --jobs 2
  dcmimu batch logs/*.csv --out results/ --calibration cal.json --smooth
  dcmimu batch logs/*.csv --out results/ --dask tcp://scheduler:8786
\b
One output per input (named after it; clashing names get their folder prefixed) and
results/summary.csv: per file the samples, duration, rate and jitter found, skipped or
missing samples, the gyro bias at the end (deg/s, --frame's body axes), warnings, the error
against a reference when the file has one, or the error that stopped it. A rerun skips
outputs that are up to date (same input, same options); --force redoes them. Results are
identical to `dcmimu run` file by file.
"""


@main.command(epilog=EXAMPLES_BATCH)
@click.argument("inputs", nargs=-1, required=True)
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Output folder.")
@click.option("--jobs", type=int, default=1, show_default=True, help="Local worker processes.")
@click.option("--dask", "dask_address", help="Address of a running Dask scheduler (tcp://host:8786).")
@click.option("--force", is_flag=True, help="Redo files whose output is up to date.")
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default="csv", show_default=True,
              help="Output format of each result.")
@click.option("--columns", help="CSV columns, as for `dcmimu run` (same for every file).")
@_reading_options
@click.option("--rate", type=float, help="Sampling rate, Hz, for files without time.")
@click.option("--topic", help="ULog message or ROS topic.")
@_filter_options
@_output_options
@_mag_options
def batch(inputs, out, jobs, dask_address, force, fmt, columns, gyr_unit, acc_unit, time_unit, delimiter, skip_rows,
          rate, topic, g0,
          paper, params_file, init, cal_file, smooth, frame, quat_order, mag, mag_unit, declination_deg,
          mag_axes) -> None:
    """Run the estimator over many recordings (globs accepted), locally or on Dask."""
    from tqdm import tqdm

    from dcmimu import batch as bt

    with _user_errors():
        if jobs < 1:
            raise InputError("--jobs must be at least 1")
        opts = _options(columns, gyr_unit, acc_unit, time_unit, rate, topic, g0, paper, params_file, init, cal_file,
                        smooth, frame, quat_order, delimiter, skip_rows, mag, mag_unit, declination_deg, mag_axes)
        paths = bt.expand(inputs)
        client = _dask_client(dask_address) if dask_address else None
        try:
            with tqdm(total=len(paths), desc="batch", unit="file", file=sys.stderr) as bar:
                rows = bt.run(paths, out, opts, jobs=jobs, client=client, force=force, suffix="." + fmt,
                              progress=lambda row: bar.update(1))
        except KeyboardInterrupt:
            click.echo(f"interrupted; the summary of what finished is in {pathlib.Path(out) / 'summary.csv'}",
                       err=True)
            sys.exit(130)
        finally:
            if client is not None:
                client.close()
        n_ok = sum(r["status"] == "ok" for r in rows)
        n_skip = sum(r["status"] == "skipped" for r in rows)
        bad = [r for r in rows if r["status"] == "error"]
        click.echo(f"{n_ok} processed, {n_skip} up to date, {len(bad)} failed; summary: {pathlib.Path(out) / 'summary.csv'}")
        for r in bad:
            click.echo(f"  failed: {r['file']}: {r['message']}")
        if bad:
            sys.exit(1)  # some files failed (the summary says which)


EXAMPLES_TUNE = """
\b
Examples:
  dcmimu tune ../shared/data/broad --out my_params.json
  dcmimu run my_log.csv --params my_params.json
  dcmimu tune DIR --fit q_dcm2,r_acc2 --folds 0 --max-evals 60
\b
Each fold is held out once while the other trials are fitted; the held-out errors say
what to expect on new recordings. The parameters written are fitted on all trials.
Objective: mean inclination RMSE + heading weight x mean heading RMSE (deg).
"""


@main.command(epilog=EXAMPLES_TUNE)
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--fit", "fit_names", default=",".join(("q_dcm2", "q_bias2", "r_acc2", "lowpass.tau_s", "rest.bias_r2")),
              show_default=True, help="Comma-separated Params fields to fit (positive numbers; a group's field as group.field).")
@click.option("--folds", type=int, default=3, show_default=True, help="Cross-validation folds (0 = none).")
@click.option("--heading-weight", type=float, default=0.02, show_default=True)
@click.option("--max-evals", type=int, default=150, show_default=True, help="Filter runs over the trials per fit.")
@click.option("--start", type=click.Choice(["default", "paper"]), default="default", show_default=True,
              help="Starting parameters.")
@click.option("--trials", help="Comma-separated trial name prefixes (default: every .hdf5 file).")
@click.option("--out", "out", type=click.Path(dir_okay=False), help="Write the fitted parameters (JSON) here.")
@click.option("--random-starts", type=int, default=32, show_default=True,
              help="Random candidates evaluated in one parallel sweep before Nelder-Mead.")
@click.option("--dask", "dask_address", help="Send the sweeps to a running Dask scheduler (tcp://host:8786).")
def tune(directory, fit_names, folds, heading_weight, max_evals, start, trials, out, random_starts,
         dask_address) -> None:
    """Fit filter parameters to the recordings with a reference in DIRECTORY (BROAD HDF5)."""

    from dcmimu.experiments import benchmark as bm
    from dcmimu.experiments import tune as tn
    from dcmimu.params import Params

    with _user_errors():
        if max_evals < 1:
            raise InputError("--max-evals must be at least 1")
        names = tuple(n.strip() for n in fit_names.split(",") if n.strip())
        tr = bm.load_trials(directory, [t.strip() for t in trials.split(",")] if trials else None)
        p0 = Params.paper() if start == "paper" else Params()
        from tqdm import tqdm

        total = (folds + 1 if folds >= 2 else 1) * max_evals
        client = _dask_client(dask_address) if dask_address else None
        try:
            with tqdm(total=total, desc="tuning", unit="eval", file=sys.stderr) as bar:
                res = tn.tune(tr, p0, names, folds=folds, heading_weight=heading_weight, max_evals=max_evals,
                              progress=lambda: bar.update(1), n_random=max(0, random_starts), client=client)
        finally:
            if client is not None:
                client.close()
        click.echo(f"{len(tr)} trials; fitted: {', '.join(names)}")
        click.echo(f"{'parameter':<18}{'start':>14}{'fitted':>14}")
        for n in names:
            click.echo(f"{n:<18}{p0.value(n):>14.4g}{res.params.value(n):>14.4g}")
        click.echo(f"in-sample mean RMSE: inclination {res.start_inclination:.3f} -> {res.inclination:.3f} deg, "
                   f"heading {res.start_heading:.2f} -> {res.heading:.2f} deg")
        for f in res.folds:
            click.echo(f"  held out {', '.join(h[:12] for h in f.held_out)}: inclination {f.inclination:.3f}, "
                       f"heading {f.heading:.2f}")
        if res.folds:
            click.echo(f"cross-validated (held-out) mean RMSE: inclination {res.cv_inclination:.3f} deg, "
                       f"heading {res.cv_heading:.2f} deg")
        if out:
            res.params.save(out, fitted=list(names), trials=[t.name for t in tr],
                            in_sample=dict(inclination=res.inclination, heading=res.heading),
                            cross_validated=dict(inclination=res.cv_inclination, heading=res.cv_heading)
                            if res.folds else None)
            click.echo(f"wrote {out}  (use: dcmimu run LOG --params {out})", err=True)


if __name__ == "__main__":
    main()
