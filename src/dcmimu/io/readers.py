"""Readers: CSV (header names or explicit columns) and BROAD-style HDF5."""

from __future__ import annotations

import csv
import io
import os
import math
import pathlib
import re
import warnings
import dataclasses
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from dcmimu.errors import DcmimuWarning, InputError, UnitsWarning

GYR_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
ACC_UNITS = {"m/s2": 1.0, "g": 9.80665}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
MAG_UNITS = {"uT": 1.0, "gauss": 100.0, "mG": 0.1, "nT": 1e-3, "mT": 1e3, "T": 1e6}
HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")
CSV_SUFFIXES = (".csv", ".txt", ".tsv", ".dat", "")

_ROLE_PATTERNS = {
    "t": r"(t|time|times|timestamp|timestamps|ts|sec|seconds)(s|ms|us|ns)?",
    "gx": r"(g|gyr|gyro|gyroscope|w|omega|angvel|rate)x", "gy": r"(g|gyr|gyro|gyroscope|w|omega|angvel|rate)y",
    "gz": r"(g|gyr|gyro|gyroscope|w|omega|angvel|rate)z",
    "ax": r"(a|acc|accel|accelerometer|imuacc)x", "ay": r"(a|acc|accel|accelerometer|imuacc)y",
    "az": r"(a|acc|accel|accelerometer|imuacc)z",
    "temp": r"(temp|temperature|t_?c|tempc)",
    # optional reference orientation (w, x, y, z; sensor -> navigation) and evaluation mask
    "rw": r"(ref|reference|true|truth)_?q(uat)?_?w", "rx": r"(ref|reference|true|truth)_?q(uat)?_?x",
    "ry": r"(ref|reference|true|truth)_?q(uat)?_?y", "rz": r"(ref|reference|true|truth)_?q(uat)?_?z",
    "movement": r"(movement|moving|evaluate)",
    "mx": r"(m|mag|magn|magnetometer|compass)x", "my": r"(m|mag|magn|magnetometer|compass)y",
    "mz": r"(m|mag|magn|magnetometer|compass)z",
    # optional true gyroscope bias (simulations: dcmimu simulate writes true_bias_x..z)
    "bx": r"(true|truth)(gyr|gyro)?biasx", "by": r"(true|truth)(gyr|gyro)?biasy", "bz": r"(true|truth)(gyr|gyro)?biasz",
}
ROLES = ("t", "gx", "gy", "gz", "ax", "ay", "az")


@dataclass(frozen=True)
class Recording:
    """An IMU recording in SI units.

    Attributes
    ----------
    gyr, acc : (N, 3) ndarray
        rad/s and m/s², sensor frame.
    t : (N,) ndarray or None
        Timestamps, s (None when the file gives only a rate).
    rate : float or None
        Sampling rate, Hz (None when timestamps are given).
    temperature : (N,) ndarray or None
        °C, if the file has it.
    ref_quat : (N, 4) ndarray or None
        Reference orientation (w, x, y, z), sensor → ENU, NaN where missing.
    movement : (N,) bool ndarray or None
        Samples over which errors are evaluated (BROAD).
    source : str
        Where it came from (and any axis conversion made on reading).
    t_ns : (N,) int64 ndarray or None
        The timestamps exactly, in integer nanoseconds, when the file has integer time
        (ULog, ROS, CSV time in ms/us/ns); writers output these unchanged.
    mag : (N, 3) ndarray or None
        Magnetometer, µT, sensor frame; one row per IMU sample, NaN where the magnetometer
        (often slower) has no sample: each of its samples sits at the first IMU sample at or
        after its timestamp (:func:`align_to_imu`).
    gyr_bias_true : (N, 3) ndarray or None
        The true gyroscope bias, rad/s, when the file has it (a simulation: CSV columns
        true_bias_x, true_bias_y, true_bias_z, as ``dcmimu simulate`` writes them).
    """

    gyr: np.ndarray
    acc: np.ndarray
    t: Optional[np.ndarray] = None
    rate: Optional[float] = None
    temperature: Optional[np.ndarray] = None
    ref_quat: Optional[np.ndarray] = None
    movement: Optional[np.ndarray] = None
    source: str = ""
    t_ns: Optional[np.ndarray] = None
    mag: Optional[np.ndarray] = None
    gyr_bias_true: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return self.gyr.shape[0]

    def timing(self) -> dict:
        """The keyword (``t=`` or ``rate=``) to pass to :func:`dcmimu.estimate`."""
        return {"t": self.t} if self.t is not None else {"rate": self.rate}

    def duration(self) -> float:
        """Length of the recording, s."""
        if self.t is not None:
            return float(self.t[-1] - self.t[0])
        return (len(self) - 1) / float(self.rate)


#: Units written as a suffix of a column name ("ax_g", "gx_dps", "mx_uT", "t_ms"), per kind.
_SUFFIX_UNITS = {
    "gyr": {"dps": "deg/s", "degs": "deg/s", "degps": "deg/s", "rads": "rad/s", "radps": "rad/s"},
    "acc": {"g": "g", "ms2": "m/s2", "mps2": "m/s2"},
    "mag": {"ut": "uT", "gauss": "gauss", "ga": "gauss", "mg": "mG", "nt": "nT"},
    "t": {"s": "s", "ms": "ms", "us": "us", "ns": "ns"},
}
_ALL_SUFFIXES = sorted({u for table in _SUFFIX_UNITS.values() for u in table}, key=len, reverse=True)


def _unit_suffix(name: str) -> tuple[str, Optional[str]]:
    """(name without a unit suffix, the suffix) for names like "ax_g" or "gyro_x_dps"."""
    m = re.fullmatch(r"(.*[a-z0-9])[_ ](" + "|".join(_ALL_SUFFIXES) + r")", name.strip().lower())
    return (m.group(1), m.group(2)) if m else (name, None)


def _norm(name: str) -> str:
    name = re.sub(r"[\[(].*?[\])]", "", name.strip().lower())
    name = _unit_suffix(name)[0]
    return re.sub(r"[^a-z0-9]", "", name)


def _check_unit(kind: str, unit: str, table: dict) -> float:
    if unit not in table:
        raise InputError(f"unknown {kind} unit {unit!r}; choose one of {', '.join(table)}")
    return table[unit]


def read(path: Union[str, pathlib.Path], *, columns: Optional[Sequence[Union[str, int]]] = None,
         gyr_unit: Optional[str] = None, acc_unit: Optional[str] = None, time_unit: Optional[str] = None,
         rate: Optional[float] = None, topic: Optional[str] = None, delimiter: Optional[str] = None,
         skip_rows: int = 0, mag_unit: Optional[str] = None) -> Recording:
    """Read an IMU recording into SI units and dcmimu's sensor axes (FLU, +g up at rest).

    Parameters
    ----------
    path : str or Path
        ``.csv``/``.txt`` (comma, semicolon or tab separated); ``.h5``/``.hdf5`` or ``.mat``
        (BROAD layout); ``.ulg`` (PX4 ULog, needs pyulog); ``.bag`` (ROS 1) or a ROS 2 bag
        folder / ``.db3`` / ``.mcap`` (needs rosbags).
    columns : sequence of 6 or 7 names or 0-based indices, optional
        CSV columns for gx, gy, gz, ax, ay, az, optionally preceded by the time column.
        Without it, columns are found by header name (gx, gyr_x, gyro_x, ax, acc_x, t, time, ...).
    gyr_unit : {"rad/s", "deg/s"}, optional
    acc_unit : {"m/s2", "g"}, optional
    time_unit : {"s", "ms", "us", "ns"}, optional
        Units of a CSV's columns. Not given: the unit written in the header (``gx (deg/s)``,
        ``ax [g]``, ``#timestamp [ns]``, ``t_ms``), else SI (rad/s, m/s², s). A given unit that
        contradicts the header is an error.
    delimiter : str, optional
        CSV field separator (one character, or "tab"/"space"); found from the data if not given.
    skip_rows : int
        Lines to skip at the top of a CSV before its header (e.g. a second header row).
    mag_unit : {"uT", "gauss", "mG", "nT", "mT", "T"}, optional
        Unit of a CSV's magnetometer columns (mx, my, mz; or ``mag_x`` …), or of a BROAD
        file's ``imu_mag``; not given: the header's (``mx (gauss)``), else µT. ULog (gauss)
        and ROS (tesla) files carry their own and are converted to µT.
    rate : float, optional
        Sampling rate in Hz, for a CSV without a time column (overrides it otherwise).
    topic : str, optional
        ULog message (default sensor_combined, else vehicle_imu) or ROS topic (default:
        the only sensor_msgs/Imu topic).

    Raises
    ------
    InputError
        Missing, empty, truncated or ambiguous files, with a one-line reason.
    """
    p = pathlib.Path(path)
    for kind, unit, table in (("gyroscope", gyr_unit, GYR_UNITS), ("accelerometer", acc_unit, ACC_UNITS),
                              ("time", time_unit, TIME_UNITS), ("magnetometer", mag_unit, MAG_UNITS)):
        if unit is not None:
            _check_unit(kind, unit, table)
    gs = GYR_UNITS[gyr_unit or "rad/s"]
    as_ = ACC_UNITS[acc_unit or "m/s2"]
    if not (isinstance(skip_rows, (int, np.integer)) and skip_rows >= 0):
        raise InputError(f"skip_rows must be a whole number >= 0, got {skip_rows!r}")
    from dcmimu.io import rosbag, ulog

    if not p.exists():
        raise InputError(f"{p}: no such file")
    if p.is_dir() and not rosbag.is_rosbag(p):
        raise InputError(f"{p}: is a directory, expected a file (or a ROS 2 bag folder with metadata.yaml)")
    if p.is_file() and p.stat().st_size == 0:
        raise InputError(f"{p}: the file is empty")
    suffix = p.suffix.lower()
    if topic is not None and suffix != ".ulg" and not rosbag.is_rosbag(p):
        raise InputError("topic applies to ULog and ROS bag files only (CLI: --topic)")
    csv_like = not (suffix == ".ulg" or rosbag.is_rosbag(p) or suffix == ".mat" or suffix in HDF5_SUFFIXES)
    if csv_like and suffix not in CSV_SUFFIXES:
        raise InputError(f"{p}: unknown kind of file ({suffix}); dcmimu reads CSV/text ({', '.join(CSV_SUFFIXES[:-1])}), "
                         "HDF5 and MAT (BROAD layout), PX4 ULog (.ulg) and ROS bags (.bag, .db3, .mcap, a bag folder)")
    if not csv_like:
        given = [o for o, v in (("columns", columns), ("delimiter", delimiter), ("skip_rows", skip_rows or None),
                                ("time_unit", time_unit)) if v is not None]
        if given:
            raise InputError(f"{p}: {', '.join(given)} apply to CSV files only (this format names its own fields; "
                             f"CLI: {', '.join('--' + o.replace('_', '-') for o in given)})")
    if suffix == ".ulg" or rosbag.is_rosbag(p):
        rec = ulog.read_ulog(p, topic) if suffix == ".ulg" else rosbag.read_rosbag(p, topic)
        if gyr_unit not in (None, "rad/s") or acc_unit not in (None, "m/s2") or mag_unit is not None:
            raise InputError(f"{p}: this format stores its own units (rad/s, m/s², and a magnetometer in gauss or "
                             "tesla, read as µT); drop --gyr-unit/--acc-unit/--mag-unit")
    elif suffix == ".mat" or suffix in HDF5_SUFFIXES:
        rec = _read_mat(p) if suffix == ".mat" else _read_hdf5(p)
        if gs != 1.0 or as_ != 1.0:
            rec = dataclasses.replace(rec, gyr=rec.gyr * gs, acc=rec.acc * as_)
        if rec.mag is not None and mag_unit not in (None, "uT"):
            rec = dataclasses.replace(rec, mag=rec.mag * MAG_UNITS[mag_unit])
    else:
        rec = _read_csv(p, columns, gyr_unit, acc_unit, time_unit, delimiter, skip_rows, mag_unit=mag_unit)
    if rate is not None:
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise InputError(f"rate must be a positive number of Hz, got {rate!r}")
        rec = dataclasses.replace(rec, t=None, rate=float(rate), t_ns=None)
    if rec.t is None and rec.rate is None:
        raise InputError(f"{p}: no time column found; give the sampling rate (CLI: --rate HZ) "
                         "or name the time column (--columns)")
    if len(rec) == 0:
        raise InputError(f"{p}: no samples")
    return rec


def _read_mat(p: pathlib.Path) -> Recording:
    """BROAD's MATLAB files: the HDF5 dataset names as variables (v5 via scipy, v7.3 via h5py)."""
    import scipy.io

    try:
        m = scipy.io.loadmat(p, squeeze_me=False)
    except NotImplementedError:  # MATLAB v7.3 files are HDF5, stored column-major
        rec = _read_hdf5(p, transpose=True)
        return rec
    except Exception as exc:
        raise InputError(f"{p}: not a readable MAT file ({exc})") from None
    missing = [k for k in ("imu_gyr", "imu_acc") if k not in m]
    if missing:
        raise InputError(f"{p}: MAT file lacks variable(s) {', '.join(missing)} (BROAD layout expected)")
    gyr = np.asarray(m["imu_gyr"], dtype=float)
    acc = np.asarray(m["imu_acc"], dtype=float)
    if gyr.ndim != 2 or gyr.shape[1] != 3 or acc.shape != gyr.shape:
        raise InputError(f"{p}: imu_gyr and imu_acc must both be N×3, got {gyr.shape} and {acc.shape}")
    rate = float(np.asarray(m["sampling_rate"]).ravel()[0]) if "sampling_rate" in m else None
    ref = np.asarray(m["opt_quat"], dtype=float) if "opt_quat" in m else None
    mov = np.asarray(m["movement"]).ravel().astype(bool) if "movement" in m else None
    mag = np.asarray(m["imu_mag"], dtype=float) if "imu_mag" in m else None
    if mag is not None and mag.shape != gyr.shape:
        raise InputError(f"{p}: imu_mag must be N×3 like imu_gyr, got {mag.shape}")
    return Recording(gyr, acc, None, rate, None, ref, mov, str(p), mag=mag)


def _memory_limit() -> int:
    """Bytes one input array may take: half the machine's memory (16 GB if unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):
        return 16 * 2**30


def _h5_numbers(f, name: str, p: pathlib.Path) -> np.ndarray:
    """A numeric dataset, checked (kind, size) before it is read."""
    import h5py

    obj = f[name]
    if not isinstance(obj, h5py.Dataset):
        raise InputError(f"{p}: {name} is a group, expected a dataset of numbers")
    if obj.dtype.kind not in "fiub":
        raise InputError(f"{p}: {name} holds {obj.dtype} values, expected numbers")
    nbytes = int(np.prod(obj.shape, dtype=np.float64) * 8)
    if nbytes > _memory_limit():
        raise InputError(f"{p}: {name} declares shape {obj.shape} ({nbytes / 2**30:.0f} GiB as float64), more than "
                         "this machine can hold; split the recording")
    return np.asarray(obj[()], dtype=float)


def _h5_rate(f, p: pathlib.Path) -> Optional[float]:
    v = f.attrs["sampling_rate"] if "sampling_rate" in f.attrs else None
    if v is None and "sampling_rate" in f:
        v = _h5_numbers(f, "sampling_rate", p).ravel()
        v = v[0] if v.size else None
    if v is None:
        return None
    try:
        rate = float(np.asarray(v).ravel()[0])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{p}: sampling_rate must be a number in Hz, got {v!r}") from None
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"{p}: sampling_rate must be a positive number in Hz, got {rate!r}")
    return rate


def _read_hdf5(p: pathlib.Path, transpose: bool = False) -> Recording:
    import h5py

    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(f"{p}: not a readable HDF5 file ({exc})") from None
    try:
        with f:
            return _hdf5_recording(f, p, transpose)
    except InputError:
        raise
    except (OSError, RuntimeError, KeyError, TypeError, ValueError) as exc:  # damaged structure or data
        raise InputError(f"{p}: damaged HDF5 file ({type(exc).__name__}: {exc})") from None


def _hdf5_recording(f, p: pathlib.Path, transpose: bool) -> Recording:
    missing = [k for k in ("imu_gyr", "imu_acc") if k not in f]
    if missing:
        raise InputError(f"{p}: HDF5 file lacks dataset(s) {', '.join(missing)} "
                         f"(BROAD layout expected: imu_gyr, imu_acc, attribute sampling_rate); has "
                         f"{', '.join(f.keys()) or 'nothing'}")
    gyr = _h5_numbers(f, "imu_gyr", p)
    acc = _h5_numbers(f, "imu_acc", p)
    if transpose:
        gyr, acc = gyr.T, acc.T
    if gyr.ndim != 2 or gyr.shape[1] != 3 or acc.shape != gyr.shape:
        raise InputError(f"{p}: imu_gyr and imu_acc must both be N×3, got {gyr.shape} and {acc.shape}")
    rate = _h5_rate(f, p)
    t = _h5_numbers(f, "t", p).ravel() if "t" in f else None
    ref = _h5_numbers(f, "opt_quat", p) if "opt_quat" in f else None
    mov = _h5_numbers(f, "movement", p).ravel().astype(bool) if "movement" in f else None
    if transpose and ref is not None:
        ref = ref.T
    temp = _h5_numbers(f, "imu_temp", p).ravel() if "imu_temp" in f else None
    mag = None
    if "imu_mag" in f:
        mag = _h5_numbers(f, "imu_mag", p)
        if transpose:
            mag = mag.T
        if mag.shape != gyr.shape:
            raise InputError(f"{p}: imu_mag must be N×3 like imu_gyr, got {mag.shape}")
    return Recording(gyr, acc, t, rate if t is None else None, temp, ref, mov, str(p), mag=mag)


#: Units written in a header, e.g. "gx (deg/s)", "ax [g]", "#timestamp [ns]", "w_x [rad s^-1]".
_HEADER_UNITS = {
    "gyr": {"rad/s": "rad/s", "rads-1": "rad/s", "rad/sec": "rad/s", "deg/s": "deg/s", "dps": "deg/s",
            "°/s": "deg/s", "degs-1": "deg/s", "deg/sec": "deg/s"},
    "acc": {"m/s2": "m/s2", "m/s^2": "m/s2", "ms-2": "m/s2", "m/s²": "m/s2", "g": "g"},
    "t": {"s": "s", "sec": "s", "ms": "ms", "us": "us", "µs": "us", "ns": "ns"},
    "mag": {"ut": "uT", "µt": "uT", "microtesla": "uT", "gauss": "gauss", "g": "gauss", "ga": "gauss",
            "mg": "mG", "milligauss": "mG", "nt": "nT", "mt": "mT", "t": "T", "tesla": "T"},
}


def _header_unit(name: str, kind: str) -> Optional[str]:
    m = re.search(r"[\[(]\s*([^\])]+?)\s*[\])]", name)
    if not m:
        suffix = _unit_suffix(name)[1]
        return _SUFFIX_UNITS[kind].get(suffix) if suffix else None
    u = m.group(1).strip().lower().replace(" ", "").replace("^-1", "-1").replace("^-2", "-2")
    return _HEADER_UNITS[kind].get(u)


def _resolve_unit(p, kind: str, given: Optional[str], header: Optional[list], cols: list, option: str,
                  default: str) -> tuple[str, bool]:
    """The unit of a group of columns: the one given, else the header's, else SI. A header and
    an option that disagree are an error. Returns (unit, taken from the header)."""
    found = {u for u in (_header_unit(header[c], kind) for c in cols) if u} if header else set()
    if len(found) > 1:
        raise InputError(f"{p}: the header gives different units for the {kind} columns: {', '.join(sorted(found))}")
    h = found.pop() if found else None
    if given is not None and h is not None and given != h:
        raise InputError(f"{p}: the header says the {kind} columns are in {h}, but {option.lstrip('-').replace('-', '_')}="
                         f"{given!r} was given (CLI: {option} {given}); drop it or correct the header")
    return (given or h or default), (given is None and h is not None)


def _read_csv(p, columns, gyr_unit, acc_unit, time_unit, delimiter=None, skip_rows=0, text=None, layout=None,
              mag_unit=None):
    """A CSV file (or, with ``text``, its first lines) as a Recording; with ``layout`` (a dict)
    also how its columns were understood, for reading the rest in chunks (:mod:`.stream`)."""
    raw_lines, lines, delim = _csv_lines(p, text, delimiter, skip_rows)
    header, first = _csv_header(raw_lines, lines, delim)
    body_lines = lines[1:] if header is not None and not _numeric(first) else lines
    if not body_lines:
        raise InputError(f"{p}: a header but no data rows")
    width = len(header) if header is not None else len(first)
    data, body, body_lines = _csv_numbers(p, body_lines, delim, width)

    idx = _map_columns(p, header, width, columns)
    gu, g_hdr = _resolve_unit(p, "gyr", gyr_unit, header, [idx["gx"], idx["gy"], idx["gz"]], "--gyr-unit", "rad/s")
    au, a_hdr = _resolve_unit(p, "acc", acc_unit, header, [idx["ax"], idx["ay"], idx["az"]], "--acc-unit", "m/s2")
    tu, t_hdr = _resolve_unit(p, "t", time_unit, header, [idx["t"]] if "t" in idx else [], "--time-unit", "s")
    gs, as_, ts = GYR_UNITS[gu], ACC_UNITS[au], TIME_UNITS[tu]
    if "t" in idx and header is not None and time_unit is None and not t_hdr:
        # a unit in the time column's name (t_ms, time_us, timestamp_ns) when --time-unit is not given
        m = re.fullmatch(r"(?:t|time|timestamp|ts)_?(ms|us|ns)", header[idx["t"]].strip().lower())
        if m:
            ts = TIME_UNITS[m.group(1)]
            t_hdr = True
    from_header = [u for u, f in ((gu, g_hdr), (au, a_hdr)) if f] + ([f"time in {tu}"] if t_hdr and ts != 1.0 else [])
    gyr = data[:, [idx["gx"], idx["gy"], idx["gz"]]] * gs
    acc = data[:, [idx["ax"], idx["ay"], idx["az"]]] * as_
    t, t_ns = _csv_time(p, data, body, body_lines, delim, idx, ts)
    temp = data[:, idx["temp"]] if "temp" in idx else None
    mag = mu = None
    if all(k in idx for k in ("mx", "my", "mz")):
        mu, m_hdr = _resolve_unit(p, "mag", mag_unit, header, [idx["mx"], idx["my"], idx["mz"]], "--mag-unit", "uT")
        mag = data[:, [idx["mx"], idx["my"], idx["mz"]]] * MAG_UNITS[mu]
        if m_hdr:
            from_header.append(f"magnetometer in {mu}")
    elif mag_unit is not None:
        raise InputError(f"{p}: mag_unit given (CLI: --mag-unit) but no magnetometer columns (mx, my, mz) found")
    btrue = None
    if all(k in idx for k in ("bx", "by", "bz")):  # in the header's unit, else the gyroscope's
        bu, _ = _resolve_unit(p, "gyr", None, header, [idx["bx"], idx["by"], idx["bz"]], "--gyr-unit", gu)
        btrue = data[:, [idx["bx"], idx["by"], idx["bz"]]] * GYR_UNITS[bu]
    ref = mov = None
    if all(k in idx for k in ("rw", "rx", "ry", "rz")):
        ref = data[:, [idx["rw"], idx["rx"], idx["ry"], idx["rz"]]]
        mov = np.nan_to_num(data[:, idx["movement"]]) != 0 if "movement" in idx else np.ones(len(data), bool)
    keep = _repeated_times(p, t)
    if keep is not None:
        gyr, acc, t = gyr[keep], acc[keep], t[keep]
        t_ns, temp, ref, mov, mag, btrue = (None if a is None else a[keep] for a in (t_ns, temp, ref, mov, mag, btrue))
    # units that neither an option nor the header gave: the SI defaults, said so (the reader's
    # plausibility checks warn when the data do not look like them)
    assumed = ([f"gyroscope {gu}"] if gyr_unit is None and not g_hdr else []) \
        + ([f"accelerometer {au}"] if acc_unit is None and not a_hdr else []) \
        + ([f"time in {tu}"] if "t" in idx and time_unit is None and not t_hdr else []) \
        + ([f"magnetometer in {mu}"] if mag is not None and mag_unit is None and not m_hdr else [])
    notes = ([f"units from its header: {', '.join(from_header)}"] if from_header else []) \
        + ([f"no units given, assumed: {', '.join(assumed)}"] if assumed else [])
    src = str(p) + (f" ({'; '.join(notes)})" if notes else "")
    if layout is not None:
        first_data = next(i for i, ln in enumerate(raw_lines) if ln.strip() and not ln.lstrip().startswith("#")
                          and (header is None or _numeric(next(csv.reader([ln], delimiter=delim,
                                                                           skipinitialspace=True)))))
        layout.update(delim=delim, idx=idx, width=width, gs=gs, as_=as_, ts=ts, t_int=t_ns is not None,
                      ms=MAG_UNITS[mu] if mag is not None else None,
                      lines_before_data=int(skip_rows) + first_data, source=src)
    return Recording(gyr, acc, t, None, temp, ref, mov, src, t_ns, mag, btrue)


def _numeric(row) -> bool:
    """Whether every non-empty field of a CSV row is a number."""
    try:
        [float(v) for v in row if v.strip() != ""]
        return True
    except ValueError:
        return False


def _csv_lines(p, text, delimiter, skip_rows):
    """The file's lines after ``skip_rows``, its data and header lines (no blanks or comments),
    and the delimiter (given, or found from the first lines)."""
    if text is None:
        try:
            text = p.read_text(encoding="utf-8-sig", errors="strict")
        except UnicodeDecodeError:
            raise InputError(f"{p}: not a text file (expected CSV)") from None
    raw_lines = text.splitlines()[int(skip_rows):]
    lines = [ln for ln in raw_lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{p}: no data lines" + (f" after skipping {skip_rows} rows" if skip_rows else ""))
    if delimiter is not None:
        delim = {"tab": "\t", "\\t": "\t", "space": " "}.get(delimiter, delimiter)
        if len(delim) != 1:
            raise InputError(f"delimiter must be one character (or tab, space; CLI: --delimiter), got {delimiter!r}")
    else:
        try:
            delim = csv.Sniffer().sniff("\n".join(lines[:20]), delimiters=",;\t ").delimiter
        except csv.Error:
            delim = ","
    return raw_lines, lines, delim


def _csv_header(raw_lines, lines, delim):
    """The column names (None without a header) and the first line's fields. A header may
    also be written as a comment: "#timestamp [ns],w_RS_S_x [rad s^-1],..." (EuRoC)."""
    first = next(csv.reader([lines[0]], delimiter=delim, skipinitialspace=True))
    header = None if _numeric(first) else [c.strip() for c in first]
    if header is None:
        hashed = [ln for ln in raw_lines if ln.lstrip().startswith("#") and delim in ln]
        if hashed:
            cand = next(csv.reader([hashed[-1].lstrip()[1:]], delimiter=delim, skipinitialspace=True))
            if len(cand) == len(first) and not _numeric(cand):
                header = [c.strip() for c in cand]
    return header, first


def _csv_numbers(p, body_lines, delim, width):
    """The data rows as an (N, width) float array (empty fields NaN): numpy's C parser when
    the rows are regular, else a checking parser that drops a truncated last line (with a
    warning) and names the first bad row. Also returns the parsed rows (None from the fast
    path) and the lines kept."""
    if delim != " ":
        try:
            data = np.loadtxt(io.StringIO("\n".join(body_lines)), delimiter=delim, ndmin=2, dtype=float)
            if data.shape[1] == width:
                return data, None, body_lines
        except ValueError:
            pass
    body = list(csv.reader(io.StringIO("\n".join(body_lines)), delimiter=delim, skipinitialspace=True))
    if len(body) == 1 and len(body[0]) < width:
        raise InputError(f"{p}: no complete data rows: the only data line has {len(body[0])} of {width} fields "
                         "(truncated file)")
    if body and len(body[-1]) < width and all(len(r) == width for r in body[:-1]):
        warnings.warn(f"{p}: the last line has {len(body[-1])} of {width} fields (a truncated file?); "
                      "it was dropped", DcmimuWarning, stacklevel=4)
        body = body[:-1]
        body_lines = body_lines[:-1]
    for i, r in enumerate(body):
        if len(r) != width:
            raise InputError(f"{p}: data row {i + 1} has {len(r)} fields, expected {width} "
                             "(truncated or malformed file)")
    try:
        data = np.array([[float(v) if v.strip() != "" else np.nan for v in r] for r in body])
    except ValueError as exc:
        bad = next((i for i, r in enumerate(body) if not _numeric(r)), None)
        hint = (f"; data row {bad + 1} is not numbers: if the lines above the header are not data, skip them "
                "with --skip-rows (Python: skip_rows=)" if bad is not None and bad < 5 else "")
        raise InputError(f"{p}: non-numeric value in the data ({exc}){hint}") from None
    if data.size == 0:
        raise InputError(f"{p}: no complete data rows")
    return data, body, body_lines


def _csv_time(p, data, body, body_lines, delim, idx, ts):
    """The time column in s (None without one), and integer ms/us/ns kept exactly as ns
    (float64 cannot hold epoch ns); a missing value is an error, a step over 0.5 s a warning."""
    if "t" not in idx:
        return None, None
    t = data[:, idx["t"]] * ts
    t_ns = None
    if ts < 1.0:
        try:
            if body is not None:
                raw = [int(r[idx["t"]].strip()) for r in body]
            else:
                raw = np.loadtxt(io.StringIO("\n".join(body_lines)), delimiter=delim, usecols=idx["t"],
                                 dtype=np.int64, ndmin=1)
        except (ValueError, OverflowError):
            raw = None
        if raw is not None:
            t_ns = np.asarray(raw, dtype=np.int64) * np.int64(round(ts * 1e9))
            t = t_ns * 1e-9
    if not np.isfinite(t).all():
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(f"{p}: time value missing in data row {i + 1}")
    if t.size > 1:
        step = float(np.median(np.diff(t)))
        if step > 0.5:
            warnings.warn(f"{p}: timestamps step by {step:g} s (median), i.e. under 2 Hz; if the time "
                          "column is in ms, us or ns say so (CLI: --time-unit)", UnitsWarning, stacklevel=4)
    return t, t_ns


def _repeated_times(p, t):
    """The rows to keep when some timestamps repeat (with a warning), else None."""
    if t is None or t.size < 2:
        return None
    dup = np.flatnonzero(np.diff(t) == 0) + 1
    if not dup.size:
        return None
    warnings.warn(f"{p}: {dup.size} repeated timestamp(s), the first in data row {int(dup[0]) + 1}; "
                  "the repeated rows were dropped", DcmimuWarning, stacklevel=4)
    keep = np.ones(t.size, dtype=bool)
    keep[dup] = False
    return keep


def align_to_imu(t_imu: np.ndarray, t_mag: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """Magnetometer samples on the IMU's time base: each one at the first IMU sample at or
    after its time (used once; later ones overwrite earlier ones landing on the same IMU
    sample), NaN rows elsewhere and outside the IMU's time span. Times in any one unit."""
    out = np.full((len(t_imu), 3), np.nan)
    t_mag = np.asarray(t_mag)
    k = np.searchsorted(np.asarray(t_imu), t_mag, side="left")
    ok = (k < len(t_imu)) & (t_mag >= t_imu[0])
    out[k[ok]] = np.asarray(mag, dtype=float)[ok]
    return out


def _map_columns(p, header, width, columns) -> dict:
    if columns is not None:
        cols = list(columns)
        if len(cols) not in (6, 7):
            raise InputError(f"columns needs 6 (gx,gy,gz,ax,ay,az) or 7 (t,gx,...,az) entries (CLI: --columns), "
                             f"got {len(cols)}")
        roles = ROLES if len(cols) == 7 else ROLES[1:]
        out = {}
        for role, c in zip(roles, cols):
            if isinstance(c, int) or (isinstance(c, str) and c.strip().isdigit()):
                j = int(c)
                if not 0 <= j < width:
                    raise InputError(f"{p}: column index {j} out of range (the file has {width} columns)")
            else:
                if header is None:
                    raise InputError(f"{p}: has no header line, so the columns must be 0-based indices (CLI: --columns)")
                names = [h.strip() for h in header]
                if c not in names:
                    raise InputError(f"{p}: no column named {c!r}; columns are: {', '.join(names)}")
                j = names.index(c)
            out[role] = j
        return out
    if header is None:
        if width in (6, 7):
            roles = ROLES if width == 7 else ROLES[1:]
            return {r: i for i, r in enumerate(roles)}
        raise InputError(f"{p}: no header line and {width} columns; name them with columns= (CLI: --columns) "
                         "(t,gx,gy,gz,ax,ay,az as names or 0-based indices)")
    normed = [_norm(h) for h in header]
    out = {}
    for role, pat in _ROLE_PATTERNS.items():
        hits = [i for i, n in enumerate(normed) if re.fullmatch(pat, n)]
        if len(hits) > 1:
            raise InputError(f"{p}: ambiguous columns for {role}: {', '.join(header[i] for i in hits)}; "
                             "choose with --columns")
        if hits:
            out[role] = hits[0]
    missing = [r for r in ROLES[1:] if r not in out]
    if missing:
        raise InputError(f"{p}: cannot find column(s) for {', '.join(missing)} among {', '.join(header)}; "
                         "name them with --columns")
    return out
