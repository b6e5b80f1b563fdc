"""A still start that tilts: the walker of ``dcmimu.simulate.platforms`` with its hand's slow
wander on from the first sample (``walker(still_start=False)``: the phone tilts by a degree
or two a second while its carrier stands for 2 s, then walks), against the default with
``rest.start_tilt`` off (before: such a start passed for a quiet rest and its rate was
learnt as bias).

    python benchmarks/tilting_start.py        # a few seconds

Per case (both grades, 30 / 100 / 1000 Hz, seeds 0-2): inclination RMSE (deg) and the
largest bias error after 10 s (deg/s), and the bias error at 3 s, just after the start.
"""

from __future__ import annotations

import numpy as np

from dcmimu import Params, estimate
from dcmimu.experiments.metrics import rmse
from dcmimu.simulate.platforms import GRADES, walker
from dcmimu.simulate.sensor import measure


def main() -> None:
    variants = [("default", Params()), ("start_tilt 0", Params().with_values({"rest.start_tilt": 0.0}))]
    print(f"{'case':<28}" + "".join(f"{n:>30}" for n, _ in variants))
    print(f"{'':<28}" + "".join(f"{'incl  b err  b at 3 s':>30}" for _ in variants))
    incl = {n: [] for n, _ in variants}
    for grade in ("consumer", "industrial"):
        for rate in (30.0, 100.0, 1000.0):
            for seed in (0, 1, 2):
                sim = measure(walker(rate, seed=seed, still_start=False), GRADES[grade].device(seed + 101),
                              seed=seed + 202, rate=rate)
                cells = []
                for name, p in variants:
                    r = estimate(sim.gyr, sim.acc, t=sim.t, params=p)
                    e = np.degrees(np.linalg.norm(r.bias - sim.gyr_bias_true, axis=1))
                    i = rmse(r.quat, sim.quat).inclination
                    incl[name].append(i)
                    cells.append(f"{i:8.2f} {e[sim.t >= 10.0].max():6.2f} {e[int(3 * rate)]:9.2f}")
                print(f"{f'{grade}-{rate:g}Hz-s{seed}':<28}" + "".join(f"{c:>30}" for c in cells), flush=True)
    a, b = (np.array(incl[n]) for n, _ in variants)
    print(f"\nmean inclination: default {a.mean():.3f}, start_tilt 0 {b.mean():.3f}; "
          f"default at least as good on {int((a <= b + 1e-9).sum())} of {a.size}")


if __name__ == "__main__":
    main()
