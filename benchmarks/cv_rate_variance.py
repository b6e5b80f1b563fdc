"""Does the rate-dependent accelerometer variance hold up on trials it was not chosen on?

    python benchmarks/cv_rate_variance.py [DIR]

Three folds over the nine BROAD trials. In each, (r_acc2, slow_turn.r_acc2, slow_turn.rate) is
chosen from a grid (60 sets, slow_turn=None being a constant R) by the mean inclination
RMSE on six trials, and measured on the other three. Printed: what each fold chose, its
held-out error next to the default's on the same three, and the held-out mean over all
nine against the best constant R's mean. If the cross-validated mean beats the constant R,
the gain comes from the structure, not from fitting the nine.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from dcmimu import Params
from dcmimu.params import SlowTurn
from dcmimu.experiments.benchmark import load_trials
from dcmimu.experiments.tune import evaluate_many

FOLDS = ([0, 3, 6], [1, 4, 7], [2, 5, 8])


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    trials = load_trials(d)
    if len(trials) != 9:
        sys.exit(f"{d}: expected the nine shared BROAD trials, found {len(trials)}")
    D = Params()
    grid = [D.replace(r_acc2=r0, slow_turn=SlowTurn(r_acc2=a, rate=w) if a > 0 else None)
            for r0 in (0.03, 0.06, 0.09, 0.125) for a in (0.0, 0.125, 0.25, 0.5, 1.0) for w in (0.7, 1.5, 3.0)]
    grid.append(D)
    E = evaluate_many(grid, trials)[:, :, 0]
    held = np.zeros(len(trials))
    print(f"{'held-out trials':<18}{'chosen r_acc2, slow_turn.r_acc2, .rate':>44}{'held-out':>10}{'default':>9}")
    for f in FOLDS:
        train = [i for i in range(len(trials)) if i not in f]
        best = int(np.argmin(E[:-1, train].mean(axis=1)))
        p = grid[best]
        held[f] = E[best, f]
        names = ", ".join(trials[i].name[:2] for i in f)
        chosen = (f"{p.r_acc2:.3f}, {p.slow_turn.r_acc2:.3f}, {p.slow_turn.rate:.1f} rad/s" if p.slow_turn
                  else f"{p.r_acc2:.3f}, constant")
        print(f"{names:<18}{chosen:>44}{E[best, f].mean():>10.3f}{E[-1, f].mean():>9.3f}")
    constant = [i for i, g in enumerate(grid[:-1]) if g.slow_turn is None]
    best_const = min(constant, key=lambda i: E[i].mean())
    print(f"cross-validated mean {held.mean():.4f}; default {E[-1].mean():.4f}; best constant R "
          f"(r_acc2 {grid[best_const].r_acc2}) {E[best_const].mean():.4f}, fitted on all nine")


if __name__ == "__main__":
    main()
