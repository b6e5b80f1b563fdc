"""Large CSV logs in bounded memory: read in chunks, estimate part by part, write as it goes.

:func:`csv_chunks` understands the file from its first lines (the same column names, units in
the header and options as :func:`dcmimu.io.read`), then parses the rest with pyarrow's
streaming CSV reader (extra ``dcmimu[parquet]``) in chunks of ``chunk_rows`` samples.
:func:`run_csv` feeds them through :func:`dcmimu.estimate` with ``state=`` (so the result is
the same as in one call) and appends each part's rows to the output.
"""

from __future__ import annotations

import itertools
import math
import pathlib
import warnings
from typing import Iterator, Optional

import numpy as np

from dcmimu.errors import DcmimuWarning, InputError

HEAD_LINES = 2000


def available() -> bool:
    try:
        import pyarrow.csv  # noqa: F401
    except ImportError:
        return False
    return True


def csv_chunks(path, *, chunk_rows: int = 200_000, columns=None, gyr_unit=None, acc_unit=None, time_unit=None,
               delimiter=None, skip_rows: int = 0, layout: Optional[dict] = None, mag_unit=None) -> Iterator[dict]:
    """Chunks of a CSV recording: dicts with gyr, acc (SI, (n, 3)), t (s) or None, t_ns or None,
    and mag (µT, (n, 3)) or None."""
    import pyarrow as pa
    import pyarrow.csv as pc

    from dcmimu.io.readers import _read_csv

    p = pathlib.Path(path)
    with open(p, encoding="utf-8-sig", errors="replace") as fh:
        head = "".join(itertools.islice(fh, HEAD_LINES + int(skip_rows)))
    lay = {} if layout is None else layout
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DcmimuWarning)  # the head's last line may be cut; the full read says
        _read_csv(p, columns, gyr_unit, acc_unit, time_unit, delimiter, skip_rows,
                  text="\n".join(head.splitlines()[:-1]) or head, layout=lay, mag_unit=mag_unit)
    idx, width = lay["idx"], lay["width"]
    names = [f"c{i}" for i in range(width)]
    want = {r: idx[r] for r in ("t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz") if r in idx}
    types = {names[j]: pa.float64() for j in want.values()}
    if "t" in want and lay["t_int"]:
        types[names[want["t"]]] = pa.int64()
    reader = pc.open_csv(p, read_options=pc.ReadOptions(skip_rows=lay["lines_before_data"], column_names=names,
                                                         block_size=1 << 23),
                         parse_options=pc.ParseOptions(delimiter=lay["delim"]),
                         convert_options=pc.ConvertOptions(column_types=types, include_columns=[names[j] for j in
                                                                                                sorted(set(want.values()))]))
    pending = None  # rows read but not yet handed out
    try:
        for batch in reader:
            tab = pa.Table.from_batches([batch])
            pending = tab if pending is None else pa.concat_tables([pending, tab])
            while pending.num_rows >= chunk_rows:
                yield _chunk(pending.slice(0, chunk_rows), want, names, lay)
                pending = pending.slice(chunk_rows)
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise InputError(f"{p}: unreadable row in the data ({exc})") from None
    if pending is not None and pending.num_rows:
        yield _chunk(pending, want, names, lay)


def _chunk(tab, want, names, lay) -> dict:

    def col(role):
        return tab.column(names[want[role]]).to_numpy(zero_copy_only=False)

    gyr = np.column_stack([col(r) for r in ("gx", "gy", "gz")]).astype(float) * lay["gs"]
    acc = np.column_stack([col(r) for r in ("ax", "ay", "az")]).astype(float) * lay["as_"]
    mag = None
    if "mx" in want:
        mag = np.column_stack([col(r) for r in ("mx", "my", "mz")]).astype(float) * lay["ms"]
    t = t_ns = None
    if "t" in want:
        raw = col("t")
        if lay["t_int"]:
            t_ns = raw.astype(np.int64) * np.int64(round(lay["ts"] * 1e9))
            t = t_ns * 1e-9
        else:
            t = raw.astype(float) * lay["ts"]
    return dict(gyr=gyr, acc=acc, t=t, t_ns=t_ns, mag=mag)


def run_csv(path, output, *, params, init="accel", rate=None, frame="enu", quat_order="wxyz", chunk_rows=200_000,
            read_kw: Optional[dict] = None, progress=None, mag: Optional[bool] = None, heading=None,
            mag_axes: Optional[str] = None) -> dict:
    """:func:`dcmimu.estimate` over a CSV in chunks, the rows appended to ``output`` (CSV).
    ``mag``: use the magnetometer columns when there are any (None), never (False), or
    require them (True); ``heading``: HeadingParams. Returns a summary: samples, duration_s, dt
    statistics, skipped/predict-only/restarted counts, the final gyro scale, the magnetometer
    counts when it was used, and the warnings (each said once)."""
    import pyarrow as pa
    import pyarrow.csv as pc

    from dcmimu.filter import estimate
    from dcmimu.io.writers import result_columns

    state = None
    writer = None
    tally = _Tally()
    mag_off = False
    layout: dict = {}
    tmp = f"{output}.part"
    try:
        for ch in csv_chunks(path, chunk_rows=chunk_rows, layout=layout, **(read_kw or {})):
            timing = {"rate": rate} if rate is not None else ({"t": ch["t"]} if ch["t"] is not None else None)
            if timing is None:
                raise InputError(f"{path}: no time column found; give the sampling rate (CLI: --rate HZ)")
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", DcmimuWarning)
                m, mag_off = _chunk_magnetometer(path, ch["mag"], mag, mag_off, state is None, mag_axes)
                res = estimate(ch["gyr"], ch["acc"], params=params, init=init, state=state, mag=m,
                               heading=heading if m is not None else None, **timing)
            tally.say(caught)
            state = res.state
            t_out = ch["t"] if rate is None else (tally.n + np.arange(len(res))) / float(rate)
            cols = result_columns(res, t_out, ch["t_ns"] if rate is None else None, frame, quat_order)
            # float32 text for the results (up to 9 significant digits, as the in-memory writer's 10 and
            # far finer than any attitude estimate), float64 for the time; half the formatting time
            table = pa.table({k: (v.astype(np.float32) if v.dtype == np.float64 and not k.startswith("time")
                                  else v) for k, v in cols.items()})
            if writer is None:
                writer = pc.CSVWriter(tmp, table.schema, write_options=pc.WriteOptions(quoting_style="none"))
            writer.write_table(table)
            tally.add(res, t_out)
            if progress is not None:
                progress(tally.n, None)
    finally:
        if writer is not None:
            writer.close()
    if tally.n == 0:
        raise InputError(f"{path}: no samples")
    import os

    os.replace(tmp, output)
    return tally.summary(None if state is None or params.gyr_scale is None else state.x[6:9].copy(),
                         None if state is None else state.x[3:6].copy(),
                         None if state is None else np.sqrt(np.maximum(np.diag(state.P)[3:6], 0.0)))


def _chunk_magnetometer(path, m, mag: Optional[bool], mag_off: bool, first: bool, mag_axes: Optional[str]):
    """The magnetometer rows of one chunk to use (None: none) and whether it is off from now on:
    refused when required and absent; off (with a warning) when the first chunk holds no
    usable sample (a logger writing zeros); turned onto the IMU's axes with ``mag_axes``."""
    m = m if mag is not False and not mag_off else None
    if mag and m is None:
        raise InputError(f"{path}: a magnetometer was required (mag=True; CLI: --mag), but the file has no "
                         "magnetometer columns (mx, my, mz)")
    if m is not None and first and not mag:
        from dcmimu.heading import usable

        if not usable(m):  # a logger without a magnetometer, writing zeros in its columns
            warnings.warn(f"{path}: the magnetometer columns hold no usable sample at the start (all "
                          "zero or empty); the heading stays relative", DcmimuWarning, stacklevel=3)
            return None, True
    if m is not None and mag_axes:
        from dcmimu.heading import parse_axes

        m = m @ parse_axes(mag_axes).T
    return m, mag_off


class _Tally:
    """What :func:`run_csv` reports, summed over the chunks."""

    def __init__(self) -> None:
        self.n = 0
        self.t_first = self.t_last = None
        self.sum_dt = self.sum_dt2 = 0.0
        self.dts: list[float] = []
        self.counts = dict(skipped=0, predict_only=0, restarted=0)
        self.mag_counts: Optional[dict] = None
        self.said: list[str] = []

    def say(self, caught) -> None:
        """Keep each warning's text once."""
        for w in caught:
            m = str(w.message)
            if m not in self.said:
                self.said.append(m)

    def add(self, res, t_out) -> None:
        d = res.dt
        self.sum_dt += float(d.sum())
        self.sum_dt2 += float((d * d).sum())
        self.dts.append(float(np.median(d)))
        self.counts["skipped"] += len(res.skipped)
        self.counts["predict_only"] += len(res.predict_only)
        self.counts["restarted"] += len(res.restarted)
        if res.mag_status is not None:
            from dcmimu import heading as _h

            mc = self.mag_counts = self.mag_counts or dict(mag_samples=0, mag_disturbed=0, mag_hard_iron=0)
            st = res.mag_status
            mc["mag_samples"] += int((st != _h.MAG_MISSING).sum())
            mc["mag_disturbed"] += int((st == _h.MAG_DISTURBED).sum())
            mc["mag_hard_iron"] += int((st == _h.MAG_HARD_IRON).sum())
        self.t_first = float(t_out[0]) if self.t_first is None else self.t_first
        self.t_last = float(t_out[-1])
        self.n += len(res)

    def summary(self, gyr_scale, gyr_bias=None, gyr_bias_std=None) -> dict:
        mean = self.sum_dt / self.n
        std = math.sqrt(max(self.sum_dt2 / self.n - mean * mean, 0.0))
        med = float(np.median(self.dts))
        return dict(samples=self.n, duration_s=self.t_last - self.t_first, rate_hz=1.0 / med, jitter=std / med,
                    gyr_skipped=self.counts["skipped"], acc_missing=self.counts["predict_only"],
                    restarted=self.counts["restarted"], gyr_scale=gyr_scale, gyr_bias=gyr_bias,
                    gyr_bias_std=gyr_bias_std, warnings=self.said,
                    **(self.mag_counts or {}))
