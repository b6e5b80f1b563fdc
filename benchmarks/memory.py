"""Memory and time of `dcmimu run` on a large CSV: streamed in chunks against read whole.

    python benchmarks/memory.py [ROWS]        # default 10_000_000 rows (about 0.7 GB of CSV)

Writes a synthetic 7-column CSV (t, gyro, accelerometer at 1 kHz) into a temporary folder
once, then runs `dcmimu run FILE -o OUT.csv` in a fresh process twice: as it is (a CSV over
256 MB streams in chunks of 2e5 rows when pyarrow is installed) and with streaming switched
off (DCMIMU_STREAM_BYTES set beyond the file's size), and prints the wall time and the peak
resident memory of each. Needs pyarrow (pip install 'dcmimu[parquet]').
"""

from __future__ import annotations

import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np


def make_csv(path: pathlib.Path, rows: int) -> None:
    import pyarrow as pa
    import pyarrow.csv as pc

    rng = np.random.default_rng(0)
    with pc.CSVWriter(str(path), pa.schema([(n, pa.float64()) for n in ("t", "gx", "gy", "gz", "ax", "ay", "az")]),
                      write_options=pc.WriteOptions(quoting_style="none")) as w:
        for start in range(0, rows, 1_000_000):
            k = min(1_000_000, rows - start)
            g = rng.normal(0, 0.2, (k, 3))
            a = rng.normal(0, 0.3, (k, 3)) + [0, 0, 9.81]
            t = (start + np.arange(k)) * 1e-3
            w.write_table(pa.table(dict(t=t, gx=g[:, 0], gy=g[:, 1], gz=g[:, 2], ax=a[:, 0], ay=a[:, 1], az=a[:, 2])))


def measure(args: list[str], env: dict) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MB) of one child process."""
    t0 = time.perf_counter()
    p = subprocess.run(args, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"failed: {' '.join(args)}\n{p.stderr[-2000:]}")
    return wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def main() -> None:
    rows = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000_000
    d = pathlib.Path(tempfile.gettempdir()) / "dcmimu-memory-bench"
    d.mkdir(exist_ok=True)
    src = d / f"log_{rows}.csv"
    if not src.exists():
        t0 = time.perf_counter()
        make_csv(src, rows)
        print(f"wrote {src} ({src.stat().st_size / 2**20:.0f} MB) in {time.perf_counter() - t0:.0f} s")
    exe = ["dcmimu"]
    base = dict(os.environ)
    # each measurement in its own child: RUSAGE_CHILDREN's maximum only grows, so streamed first
    wall_s, rss_s = measure(exe + ["run", str(src), "-o", str(d / "out_stream.csv")], base)
    print(f"{'streamed in chunks':<22} {wall_s:7.1f} s  peak RSS {rss_s:7.0f} MB")
    whole = dict(base, DCMIMU_STREAM_BYTES=str(src.stat().st_size + 1))
    wall_w, rss_w = measure(exe + ["run", str(src), "-o", str(d / "out_whole.csv")], whole)
    print(f"{'read whole':<22} {wall_w:7.1f} s  peak RSS {max(rss_w, rss_s):7.0f} MB (max of both runs)")
    print(f"speed-up {wall_w / wall_s:.1f}x")


if __name__ == "__main__":
    main()
