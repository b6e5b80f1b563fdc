"""Would a full gyroscope gain matrix pay? An oracle on BROAD.

    python benchmarks/gyro_matrix.py [DIR]

Per trial, the 3x3 matrix M with reference rate ≈ M·gyro + offset is fitted against the
optical reference (:func:`dcmimu.experiments.timing.gyro_matrix`, at the lag it measures).
Its diagonal is the scale error the default filter already learns; its off-diagonal part
(cross-axis sensitivity and misalignment of the gyroscope against the reference) is what
no state of the filter models. Printed: the off-diagonal terms (×1e-3, M01 M02 M10 M12 M20
M21) and the inclination RMSE of the default filter fed the gyroscope as recorded, with
the off-diagonal part applied (g' = (I + offdiag(M)) g), and with only its antisymmetric
(a rotation) or symmetric half. The fit uses the reference, which no estimator has, so
this bounds what states for these terms could gain. Recordings that hardly rotate
(the translation trials 10, 14, 15, 27) determine M poorly: read the rotation trials.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from dcmimu import estimate
from dcmimu.experiments.benchmark import load_trials
from dcmimu.experiments.metrics import rmse
from dcmimu.experiments.timing import gyro_matrix

OFF = ([0, 0, 1, 1, 2, 2], [1, 2, 0, 2, 0, 1])


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    trials = load_trials(d)
    print(f"{'trial':<8}{'off-diagonal of M (x1e-3)':>42}{'as recorded':>13}{'off-diag':>10}{'antisym':>9}{'sym':>7}")
    rows = []
    for t in trials:
        M, _ = gyro_matrix(t.gyr, t.ref, t.rate, t.movement)
        off = M - np.diag(np.diag(M))
        variants = (np.zeros((3, 3)), off, 0.5 * (off - off.T), 0.5 * (off + off.T))
        errs = []
        for E in variants:
            g = np.ascontiguousarray(t.gyr @ (np.eye(3) + E).T)
            errs.append(rmse(estimate(g, t.acc, rate=t.rate).quat, t.ref, t.movement).inclination)
        rows.append(errs)
        terms = " ".join(f"{1e3 * v:5.1f}" for v in off[OFF])
        print(f"{t.name[:6]:<8}{terms:>42}" + "".join(f"{e:>{w}.3f}" for e, w in zip(errs, (13, 10, 9, 7))))
    m = np.mean(rows, axis=0)
    print(f"{'mean':<8}{'':>42}" + "".join(f"{e:>{w}.3f}" for e, w in zip(m, (13, 10, 9, 7))))


if __name__ == "__main__":
    main()
