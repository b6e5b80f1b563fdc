"""Gaps in the log: a stretch of samples missing in the middle of a recording.

    python benchmarks/gaps.py [--rates 30,100,1000] [--seed 3]

Each simulated platform of ``dcmimu.simulate.platforms`` (seed 3, consumer and industrial
grade) has 0.3, 0.5, 2 or 5 s cut out 40 s into the recording; the timestamps keep the gap.
Per case: inclination RMSE (deg) over the 10 s after the gap and over the rest of the
recording, and the largest bias error beyond those 10 s (deg/s), for the default
(``Params.gap_s`` 0.25 s), the same without gap handling (``gap_s=0``, before: the sample after
the gap is integrated over the whole gap) and VQF (fixed sample period: the gap becomes one
jump of the orientation; when installed). The row "no gap" is the same recording whole.
"""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from dcmimu import Params, estimate
from dcmimu.experiments.metrics import error_angles
from dcmimu.experiments.recordings import _installed, vqf_run
from dcmimu.simulate.platforms import platform_recording


def scores(q, truth, t, b_est, b_true, t_gap):
    inc = np.degrees(error_angles(q, truth, None)["inclination"])
    soon, late = (t >= t_gap) & (t < t_gap + 10.0), t >= t_gap + 10.0
    be = math.nan if b_est is None else float(np.degrees(np.abs(b_est[late] - b_true[late])).max())
    return math.sqrt(np.mean(inc[soon] ** 2)), math.sqrt(np.mean(inc[late] ** 2)), be


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", default="30,100,1000", help="rates, Hz (default 30,100,1000)")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    rates = [float(v) for v in args.rates.split(",")]
    ests = {"default": Params(), "gap_s 0 (before)": Params(gap_s=0.0)}
    vqf = _installed("vqf")
    names = list(ests) + (["vqf"] if vqf else [])
    print(f"{'case':<34}{'gap s':>6}" + "".join(f"{n[:18]:>24}" for n in names))
    print(f"{'':<40}" + "".join(f"{'10 s / later / bias':>24}" for _ in names))
    worst = {n: [0.0, 0.0, 0.0] for n in names}
    for platform in ("handheld", "vehicle", "multirotor"):
        for grade in ("consumer", "industrial"):
            for rate in rates:
                s = platform_recording(platform, rate, grade, seed=args.seed)
                t = np.arange(len(s.gyr)) / rate
                at = int(40.0 * rate)
                for gap in (0.0, 0.3, 0.5, 2.0, 5.0):
                    b = at + int(round(gap * rate))
                    keep = np.r_[0:at, b:len(t)]
                    tk = t[keep]
                    cells = []
                    for n in names:
                        if n == "vqf":
                            out = vqf_run(s.gyr[keep], s.acc[keep], rate)
                            q, bias = out["quat6D"], out.get("bias")
                        else:
                            with warnings.catch_warnings():
                                warnings.simplefilter("ignore")
                                r = estimate(s.gyr[keep], s.acc[keep], t=tk, params=ests[n])
                            q, bias = r.quat, r.bias
                        sc = scores(q, s.quat[keep], tk, bias, s.gyr_bias_true[keep], t[b])
                        if gap > 0.0:
                            worst[n] = [max(a, v) if math.isfinite(v) else a for a, v in zip(worst[n], sc)]
                        cells.append(f"{sc[0]:7.2f} {sc[1]:6.2f} {sc[2]:5.2f}")
                    label = f"{platform}-{grade}-{rate:g}Hz" if gap == 0.0 else ""
                    print(f"{label:<34}{('no gap' if gap == 0.0 else f'{gap:g}'):>6}"
                          + "".join(f"{c:>24}" for c in cells), flush=True)
    print()
    print("worst over the cases with a gap (10 s after / later / bias error):")
    for n in names:
        print(f"  {n:<20} {worst[n][0]:6.2f} {worst[n][1]:6.2f} {worst[n][2]:5.2f}")


if __name__ == "__main__":
    main()
