"""The smoother's ablation: the two-filter smoother (the default of ``smooth=True``), its parts,
the RTS pass alone (``smooth="rts"``) and offline VQF.

    python benchmarks/smoother.py [--seeds 0,1,2] [--rates 30,100,1000]

Rows (inclination RMSE, deg):
  two-filter (default)   forward and backward passes with the RTS bias, combined by covariance
  forward pass only      the forward pass with the RTS bias (fuse_two replaced by its first input)
  backward pass only     the same on the time-reversed recording
  plain mean of the two  the two passes averaged, covariances ignored
  RTS pass alone         smooth="rts", the smoother before 2026-12-18
  offline VQF            vqf.offlineVQF 6D, when vqf is installed
Columns: BROAD (the nine shared trials, when ../shared/data/broad is there; cold start, the
movement phase as in ``dcmimu benchmark broad``), BROAD at a third of the rate, the two shared
robot bags (reference: the IMU's own orientation), and the mean over each simulated platform
(veh vehicle, mr multirotor, hand handheld; cons consumer and ind industrial grade; the given
rates and seeds).
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib

import numpy as np

import dcmimu.filter as F
from dcmimu import Params
from dcmimu.experiments import recordings as rb
from platforms import _numbers  # benchmarks/ is on the path when this file runs

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"


@contextlib.contextmanager
def fused_by(fn):
    """Run the two-filter smoother with ``fn`` in place of :func:`dcmimu.filter.fuse_two`."""
    orig = F.fuse_two
    F.fuse_two = fn
    try:
        yield
    finally:
        F.fuse_two = orig


def _mean(c1, P1, c2, P2):
    m = c1 + c2
    return m / np.linalg.norm(m, axis=1)[:, None]


ROWS = (
    ("two-filter (default)", True, None),
    ("forward pass only", True, lambda c1, P1, c2, P2: c1),
    ("backward pass only", True, lambda c1, P1, c2, P2: c2),
    ("plain mean of the two", True, _mean),
    ("RTS pass alone (before)", "rts", None),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=_numbers, default=(0, 1, 2), help="simulated draws (default 0,1,2)")
    ap.add_argument("--rates", type=_numbers, default=(30.0, 100.0, 1000.0), help="rates, Hz (default 30,100,1000)")
    args = ap.parse_args()
    seeds = tuple(int(s) for s in args.seeds)
    from dcmimu.experiments.benchmark import dcmimu_estimator, estimators, load_trials, run_benchmark

    broad = load_trials(SHARED / "broad") if (SHARED / "broad").is_dir() else []
    broad3 = [t.decimated(3) for t in broad]
    bags = rb.load_cases([SHARED / "vehicles"]) if (SHARED / "vehicles").is_dir() else []
    sims = rb.platform_cases(["vehicle", "multirotor", "handheld"], tuple(args.rates), ("consumer", "industrial"),
                             seeds=seeds)
    groups: dict[str, list] = {}
    for c in sims:
        groups.setdefault("-".join(c.name.split("-")[:2]), []).append(c)

    def scores(est_broad, est_case) -> list[str]:
        out = []
        for tr in (broad, broad3):
            out.append(f"{run_benchmark(tr, {'x': est_broad}).mean('x'):.4f}" if tr and est_broad else "-")
        for c in bags:
            out.append(f"{rb.score(c, est_case(c)).inclination:.2f}" if est_case else "-")
        for cs in groups.values():
            out.append(f"{np.mean([rb.score(c, est_case(c)).inclination for c in cs]):.3f}" if est_case else "-")
        return out

    short = {"vehicle": "veh", "multirotor": "mr", "handheld": "hand", "consumer": "cons", "industrial": "ind"}
    head = ["BROAD", "BROAD/3"] + [c.name.split("_")[0][:8] for c in bags] + [
        "-".join(short.get(p, p) for p in g.split("-")) for g in groups]
    print(f"inclination RMSE, deg (simulations: mean over rates {','.join(f'{r:g}' for r in args.rates)} "
          f"and seeds {','.join(map(str, seeds))})")
    print(f"{'':<26}" + "".join(f"{h[:9]:>10}" for h in head))
    for name, smooth, fuse in ROWS:
        with fused_by(fuse) if fuse is not None else contextlib.nullcontext():
            row = scores(dcmimu_estimator(Params(), smooth=smooth), rb.dcmimu_estimator(Params(), smooth=smooth))
        print(f"{name:<26}" + "".join(f"{v:>10}" for v in row), flush=True)
    vb = estimators(["vqf-offline"]).get("vqf-offline")
    vc = rb.estimators(["vqf-offline"]).get("vqf-offline")
    if vb is not None:
        print(f"{'offline VQF':<26}" + "".join(f"{v:>10}" for v in scores(vb, vc)))


if __name__ == "__main__":
    main()
