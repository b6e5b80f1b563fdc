"""Speed of dcmimu against VQF (batch) and imufusion (streaming), measured side by side.

    python benchmarks/speed.py [--repeat 7]

Prints µs per sample (best of --repeat runs; the smoothers and offline VQF best of half as
many) on a BROAD trial when ../shared is present,
else on the shipped sample tiled to the same length, through the kernels the package uses
(the ahead-of-time build when it is current, else numba's JIT); and the time a new process
takes to its first result: as installed with an empty numba cache, through the JIT with an
empty cache (a full compile), and through the JIT with its cache filled.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve()
BROAD = HERE.parents[2] / "shared" / "data" / "broad" / "07_undisturbed_fast_rotation_B.hdf5"


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _read_all(res) -> None:
    res.yaw, res.quat, res.roll, res.pitch, res.bias_std


def load():
    import dcmimu.experiments.demo as demo
    from dcmimu.io import read

    if BROAD.exists():
        rec = read(BROAD)
        return rec.gyr, rec.acc, rec.mag, rec.rate, BROAD.name
    rec = demo.load_sample()
    k = 4
    return (np.tile(rec.gyr, (k, 1)), np.tile(rec.acc, (k, 1)), np.tile(rec.mag, (k, 1)), rec.rate,
            f"shipped sample x{k}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--stream-samples", type=int, default=20000)
    args = ap.parse_args()

    # a new process, kernels cached: time to first result
    code = ("import time; t=time.perf_counter(); import numpy as np, dcmimu; "
            "dcmimu.estimate(np.zeros((10,3)), np.tile([0,0,9.81],(10,1)), rate=100.0); "
            "f=dcmimu.DCMIMU(); f.update(np.zeros(3), np.array([0,0,9.81]), 0.01); "
            "print(time.perf_counter()-t)")
    import os
    import tempfile

    def first_result(**env) -> float:
        return float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                    env=dict(os.environ, **env)).stdout)

    from dcmimu._kernels import aot

    with tempfile.TemporaryDirectory() as tmp:  # an empty numba cache
        fresh = first_result(NUMBA_CACHE_DIR=tmp)  # with the ahead-of-time build if it is current
    with tempfile.TemporaryDirectory() as tmp:  # an empty numba cache and numba's JIT: a full compile
        compile_s = first_result(NUMBA_CACHE_DIR=tmp, DCMIMU_JIT="1")
    first_result(DCMIMU_JIT="1")  # make sure the cache exists
    cached = first_result(DCMIMU_JIT="1")

    import dcmimu
    from dcmimu.filter import _initial_state  # noqa: F401  (import cost outside the timings)

    gyr, acc, mag, rate, name = load()
    gyr = np.ascontiguousarray(gyr)
    acc = np.ascontiguousarray(acc)
    mag = np.ascontiguousarray(mag)
    n = len(gyr)
    print(f"data: {name}, {n} samples at {rate:.1f} Hz")
    print(f"kernels: {'ahead-of-time build ' + aot.active() if aot.active() else 'numba JIT (no current ahead-of-time build)'}")
    print(f"new process to first result, empty numba cache, as installed: {fresh:.2f} s")
    print(f"new process to first result, empty numba cache, JIT (DCMIMU_JIT=1, import + compile): {compile_s:.2f} s")
    print(f"new process to first result, JIT with cached kernels: {cached:.2f} s")

    rows = []
    for label, params in (("dcmimu.estimate, Params()", dcmimu.Params()),
                          ("dcmimu.estimate, six states (gyr_scale=None)", dcmimu.Params(gyr_scale=None)),
                          ("dcmimu.estimate, Params.paper()", dcmimu.Params.paper())):
        t = best(lambda: dcmimu.estimate(gyr, acc, rate=rate, params=params), args.repeat)
        rows.append((label, t / n * 1e6))
        # yaw, quat, roll, pitch and bias_std are made when first read: the same with all read
        t = best(lambda: _read_all(dcmimu.estimate(gyr, acc, rate=rate, params=params)), args.repeat)
        rows.append(("  the same, every derived output read", t / n * 1e6))
    # the compiled loop alone, outputs allocated once (what estimate adds is input checks,
    # allocation of the result arrays and the unit plausibility check)
    from dcmimu._kernels import dcm as _k
    from dcmimu.filter import _config

    params, cfg = _config(dcmimu.Params(), "accel")
    outs = (np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 2)), np.empty((n, 3)), np.empty((0, 6, 6)),
            np.empty(n, np.int8))
    h = np.full(n, 1.0 / rate)
    run_batch = aot.native(_k.run_batch)
    t = best(lambda: run_batch(_initial_state(params), cfg, gyr, acc, h, *outs), args.repeat)
    rows.append(("  kernel loop only, Params(), outputs preallocated", t / n * 1e6))
    if aot.active():
        _k.run_batch(_initial_state(params), cfg, gyr, acc, h, *outs)  # compile outside the timing
        t = best(lambda: _k.run_batch(_initial_state(params), cfg, gyr, acc, h, *outs), args.repeat)
        rows.append(("  the same through numba's JIT dispatcher", t / n * 1e6))
    try:
        from vqf import VQF

        t = best(lambda: VQF(1.0 / rate).updateBatch(gyr, acc), args.repeat)
        rows.append(("vqf.VQF(Ts).updateBatch", t / n * 1e6))
    except ImportError:
        VQF = None
        rows.append(("vqf (pip install vqf) not installed", float("nan")))
    # offline: the smoother (two-filter, and its RTS pass alone) against offline VQF
    for label, method in (("dcmimu.estimate, smooth=True (two-filter)", True),
                          ("dcmimu.estimate, smooth=\"rts\" (the RTS pass alone)", "rts")):
        t = best(lambda: dcmimu.estimate(gyr, acc, rate=rate, smooth=method), max(1, args.repeat // 2))
        rows.append((label, t / n * 1e6))
    try:
        from vqf import offlineVQF

        g64, a64 = np.ascontiguousarray(gyr, dtype=np.float64), np.ascontiguousarray(acc, dtype=np.float64)
        t = best(lambda: offlineVQF(g64, a64, None, 1.0 / rate), max(1, args.repeat // 2))
        rows.append(("vqf.offlineVQF", t / n * 1e6))
    except ImportError:
        pass
    t = best(lambda: dcmimu.estimate(gyr, acc, rate=rate, mag=mag), args.repeat)
    rows.append(("dcmimu.estimate, Params(), with mag (9D)", t / n * 1e6))
    if VQF is not None:
        t = best(lambda: VQF(1.0 / rate).updateBatch(gyr, acc, mag), args.repeat)
        rows.append(("vqf.VQF(Ts).updateBatch with mag (9D)", t / n * 1e6))

    m = min(args.stream_samples, n)
    g1, a1 = gyr[:m], acc[:m]
    dt = 1.0 / rate

    def stream():
        f = dcmimu.DCMIMU()
        up = f.update
        for g, a in zip(g1, a1):
            up(g, a, dt)

    rows.append(("DCMIMU.update (Python loop)", best(stream, args.repeat) / m * 1e6))
    m1 = mag[:m]

    def stream9():
        f = dcmimu.DCMIMU()
        up = f.update
        for g, a, mm in zip(g1, a1, m1):
            up(g, a, dt, mm)

    rows.append(("DCMIMU.update with mag (Python loop)", best(stream9, args.repeat) / m * 1e6))
    try:
        import imufusion

        def fusion():
            ahrs = imufusion.Ahrs()
            ahrs.set_sample_period(dt) if hasattr(ahrs, "set_sample_period") else None
            up = ahrs.update_no_magnetometer
            try:
                for g, a in zip(g1, a1):
                    up(g, a)
            except TypeError:
                for g, a in zip(g1, a1):
                    up(g, a, dt)

        rows.append(("imufusion.Ahrs.update_no_magnetometer (Python loop)", best(fusion, args.repeat) / m * 1e6))

        def fusion9():
            ahrs = imufusion.Ahrs()
            up = ahrs.update
            for g, a, mm in zip(g1, a1, m1):
                up(g, a, mm)

        rows.append(("imufusion.Ahrs.update with mag (Python loop)", best(fusion9, args.repeat) / m * 1e6))
    except ImportError:
        rows.append(("imufusion (pip install imufusion) not installed", float("nan")))

    def loop_only():
        for g, a in zip(g1, a1):
            pass

    rows.append(("empty Python loop over the same rows", best(loop_only, args.repeat) / m * 1e6))
    print(f"\n{'what':<55}{'µs/sample':>10}")
    for label, v in rows:
        print(f"{label:<55}{v:>10.3f}")
    d = dict(rows)
    if "vqf.VQF(Ts).updateBatch" in d:
        vq = d['vqf.VQF(Ts).updateBatch']
        print(f"\nbatch ratio dcmimu/VQF: {d['dcmimu.estimate, Params()'] / vq:.2f} "
              f"(paper(): {d['dcmimu.estimate, Params.paper()'] / vq:.2f})")
        print(f"batch ratio dcmimu/VQF with mag: {d['dcmimu.estimate, Params(), with mag (9D)'] / d['vqf.VQF(Ts).updateBatch with mag (9D)']:.2f}")
    k = "imufusion.Ahrs.update_no_magnetometer (Python loop)"
    if k in d:
        print(f"streaming ratio dcmimu/imufusion: {d['DCMIMU.update (Python loop)'] / d[k]:.2f}")


if __name__ == "__main__":
    main()
