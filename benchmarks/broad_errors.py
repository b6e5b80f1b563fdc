"""Inclination / heading RMSE of dcmimu on the BROAD trials in a folder (BROAD definitions).

    python benchmarks/broad_errors.py [DIR]      # DIR defaults to ../shared/data/broad

Cold start, gyroscope and accelerometer only, errors over the movement phase, heading after
removing the constant offset at the first movement sample. Prints one row per trial for
Params() and Params.paper(), and the means.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

import dcmimu
from dcmimu.experiments.metrics import rmse
from dcmimu.io import read


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    files = sorted(d.glob("*.hdf5"))
    if not files:
        sys.exit(f"no BROAD .hdf5 files in {d}")
    presets = {"default": dcmimu.Params(), "paper": dcmimu.Params.paper()}
    rows = []
    print(f"{'trial':<48}" + "".join(f"{p + ' incl':>14}{p + ' head':>14}" for p in presets))
    for f in files:
        rec = read(f)
        errs = []
        for p in presets.values():
            res = dcmimu.estimate(rec.gyr, rec.acc, params=p, **rec.timing())
            e = rmse(res.quat, rec.ref_quat, rec.movement)
            errs += [e.inclination, e.heading]
        rows.append(errs)
        print(f"{f.stem:<48}" + "".join(f"{v:>14.2f}" for v in errs))
    m = np.mean(rows, axis=0)
    print(f"{'mean':<48}" + "".join(f"{v:>14.2f}" for v in m))


if __name__ == "__main__":
    main()
