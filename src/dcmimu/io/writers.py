"""Writers for estimation results (CSV, Parquet) and for recordings (CSV, BROAD-style HDF5).

Results are written one row per input row, with the input's timestamps unchanged: integer
nanoseconds (``time_ns``) when the source had integer time, else seconds (``time_s``, 17
significant digits, so they read back bit for bit). Orientation can be re-expressed in
another output frame (:data:`dcmimu.orientation.FRAMES`) and the quaternion written
scalar-first (wxyz) or scalar-last (xyzw); Euler angles follow the output frame.
"""

from __future__ import annotations

import io
import pathlib
from typing import Optional, Union

import numpy as np

from dcmimu.errors import InputError
from dcmimu.filter import Result
from dcmimu.orientation import FRAMES, body_matrix, euler_from_quat, to_frame

#: Columns after the time column (wxyz order shown).
RESULT_COLUMNS = ("roll_deg", "pitch_deg", "yaw_deg", "qw", "qx", "qy", "qz",
                  "bias_x_dps", "bias_y_dps", "bias_z_dps", "bias_std_x_dps", "bias_std_y_dps", "bias_std_z_dps",
                  "status")
CSV_COLUMNS = ("time_s",) + RESULT_COLUMNS


def result_columns(res: Result, t: Optional[np.ndarray] = None, t_ns: Optional[np.ndarray] = None,
                   frame: str = "enu", quat_order: str = "wxyz") -> dict:
    """Ordered name -> (N,) array of the result table (the time column first)."""
    if frame not in FRAMES:
        raise InputError(f"frame must be one of {', '.join(FRAMES)} (CLI: --frame), got {frame!r}")
    if quat_order not in ("wxyz", "xyzw"):
        raise InputError(f"quat_order must be wxyz or xyzw (CLI: --quat-order), got {quat_order!r}")
    n = len(res)
    cols: dict = {}
    if t_ns is not None:
        cols["time_ns"] = np.asarray(t_ns, dtype=np.int64)
    else:
        cols["time_s"] = np.asarray(t, dtype=float) if t is not None else np.cumsum(res.dt) - res.dt[0]
    for v in cols.values():
        if v.shape != (n,):
            raise InputError(f"timestamps ({v.shape[0]}) and results ({n}) differ in length")
    if frame == "enu":
        q = res.quat
        eul = np.column_stack((res.roll, res.pitch, res.yaw))
    else:
        q = to_frame(res.quat, frame)
        eul = euler_from_quat(q)
    eul = np.degrees(eul)
    cols["roll_deg"], cols["pitch_deg"], cols["yaw_deg"] = eul.T
    names = ("qw", "qx", "qy", "qz") if quat_order == "wxyz" else ("qx", "qy", "qz", "qw")
    order = (0, 1, 2, 3) if quat_order == "wxyz" else (1, 2, 3, 0)
    for name, k in zip(names, order):
        cols[name] = q[:, k]
    # the biases in the output frame's body axes (FRD for ned)
    B = body_matrix(frame)
    bias = np.degrees(res.bias @ B.T)
    bias_std = np.degrees(res.bias_std @ np.abs(B).T)
    for i, ax in enumerate("xyz"):
        cols[f"bias_{ax}_dps"] = bias[:, i]
    for i, ax in enumerate("xyz"):
        cols[f"bias_std_{ax}_dps"] = bias_std[:, i]
    if res.heading_std is not None:
        cols["heading_std_deg"] = np.degrees(res.heading_std)
        cols["mag_status"] = res.mag_status.astype(np.int8)
    cols["status"] = res.status.astype(np.int8)
    return cols


def result_table(res: Result, t: Optional[np.ndarray] = None) -> np.ndarray:
    """(N, 15) float table of :data:`CSV_COLUMNS` (ENU, wxyz)."""
    return np.column_stack(list(result_columns(res, t).values())).astype(float)


def _csv_text(cols: dict) -> str:
    names = list(cols)
    tcol = cols[names[0]]
    rest = np.column_stack([cols[k] for k in names[1:-1]])
    buf = io.StringIO()
    np.savetxt(buf, rest, delimiter=",", fmt="%.10g")
    body = buf.getvalue().splitlines()
    times = tcol.astype(str) if tcol.dtype.kind == "i" else [repr(float(v)) for v in tcol]
    status = cols["status"].astype(str)
    lines = [",".join(names)] + [f"{a},{b},{c}" for a, b, c in zip(times, body, status)]
    return "\n".join(lines) + "\n"


def write_csv(path: Union[str, pathlib.Path, None], res: Result, t: Optional[np.ndarray] = None,
              t_ns: Optional[np.ndarray] = None, frame: str = "enu", quat_order: str = "wxyz") -> Optional[str]:
    """Write the result table as CSV (to ``path``, or return the text when ``path`` is None).

    Columns: time (``time_ns`` or ``time_s``), roll/pitch/yaw (deg, ZYX), the quaternion,
    gyro biases and σ (deg/s), status (0 full step, 1 no accelerometer update, 2 skipped).
    """
    text = _csv_text(result_columns(res, t, t_ns, frame, quat_order))
    if path is None:
        return text
    pathlib.Path(path).write_text(text, encoding="utf-8")
    return None


def write_parquet(path: Union[str, pathlib.Path], res: Result, t: Optional[np.ndarray] = None,
                  t_ns: Optional[np.ndarray] = None, frame: str = "enu", quat_order: str = "wxyz") -> None:
    """The same table as Parquet (needs pyarrow: pip install 'dcmimu[parquet]')."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError("writing Parquet needs pyarrow: pip install 'dcmimu[parquet]'") from None
    cols = result_columns(res, t, t_ns, frame, quat_order)
    pq.write_table(pa.table({k: pa.array(v) for k, v in cols.items()}), str(path))


def to_dataframe(res: Result, t: Optional[np.ndarray] = None, t_ns: Optional[np.ndarray] = None,
                 frame: str = "enu", quat_order: str = "wxyz"):
    """The result table as a pandas DataFrame (needs pandas)."""
    try:
        import pandas as pd
    except ImportError:
        raise InputError("to_dataframe needs pandas: pip install pandas") from None
    return pd.DataFrame(result_columns(res, t, t_ns, frame, quat_order))


def write_hdf5(path, gyr, acc, rate: float, ref_quat=None, movement=None, temperature=None, source: str = "") -> None:
    """Write a recording in BROAD's HDF5 layout (imu_gyr, imu_acc, opt_quat, movement,
    attribute sampling_rate; plus imu_temp when given), readable by :func:`dcmimu.io.read`."""
    import h5py

    with h5py.File(path, "w") as f:
        f["imu_gyr"] = np.asarray(gyr, dtype=float)
        f["imu_acc"] = np.asarray(acc, dtype=float)
        if ref_quat is not None:
            f["opt_quat"] = np.asarray(ref_quat, dtype=float)
        if movement is not None:
            f["movement"] = np.asarray(movement).astype(np.uint8)
        if temperature is not None:
            f["imu_temp"] = np.asarray(temperature, dtype=float)
        f.attrs["sampling_rate"] = float(rate)
        if source:
            f.attrs["source"] = source


def write_recording_csv(path, t, gyr, acc, temperature=None, ref_quat=None, movement=None,
                        gyr_bias_true=None) -> None:
    """Write an IMU recording as CSV that :func:`dcmimu.io.read` reads back: t (s), gx..gz
    (rad/s), ax..az (m/s²), each with its unit in the header ("gx (rad/s)"), and optionally
    temp (°C), ref_qw..ref_qz (reference orientation), movement (1 where errors are
    evaluated) and true_bias_x..z (rad/s, the true gyroscope bias of a simulation: (3,) or
    (N, 3))."""
    cols = [np.asarray(t, dtype=float)[:, None], np.asarray(gyr, dtype=float), np.asarray(acc, dtype=float)]
    names = ["t (s)"] + [f"g{a} (rad/s)" for a in "xyz"] + [f"a{a} (m/s2)" for a in "xyz"]
    if temperature is not None:
        cols.append(np.asarray(temperature, dtype=float)[:, None])
        names.append("temp")
    if ref_quat is not None:
        cols.append(np.asarray(ref_quat, dtype=float))
        names += ["ref_qw", "ref_qx", "ref_qy", "ref_qz"]
        if movement is not None:
            cols.append(np.asarray(movement, dtype=float)[:, None])
            names.append("movement")
    if gyr_bias_true is not None:
        cols.append(np.broadcast_to(np.asarray(gyr_bias_true, dtype=float), (len(cols[0]), 3)))
        names += [f"true_bias_{a} (rad/s)" for a in "xyz"]
    np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.10g")
