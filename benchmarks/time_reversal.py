"""The default filter on BROAD run forward and on the time-reversed recording.

    python benchmarks/time_reversal.py [DIR]

A time-reversed recording (samples in reverse order, gyroscope negated, each rate moved
to the interval it now covers) is as valid an input as the original. Printed, per trial
and as means: the inclination RMSE over the movement phase of the filter run forward and
run backward (its estimate mapped back to forward time), and the RMSE in each eighth of
the movement phase; then the forward filter fed the bias of the RTS smoother (bias
learning off) and fed a constant bias (the mean gyroscope over the rest before the
movement). Degrees; the error is the angle between estimated and reference vertical.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from dcmimu import Params, estimate
from dcmimu.experiments.benchmark import load_trials
from dcmimu.orientation import dcm_from_quat


def reversed_rates(gyr: np.ndarray) -> np.ndarray:
    """Gyroscope rows for the reversed recording: row j covers the step from t[n-j] back to t[n-1-j]."""
    g = -gyr[::-1]
    out = np.empty_like(g)
    out[0] = g[0]
    out[1:] = g[:-1]
    return out


def vertical_error(c: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Angle (deg) between estimated and reference vertical, over mask where ref is finite."""
    cr = dcm_from_quat(ref)
    ok = mask & np.isfinite(cr).all(1)
    return np.degrees(np.arccos(np.clip(np.sum(c[ok] * cr[ok], axis=1), -1.0, 1.0)))


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e)))


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    trials = load_trials(d)
    fixed = Params(p_bias2_init=1e-14, q_bias2=1e-16, rest=None, motion_bias=None)  # bias given, not learnt
    print(f"{'trial':<16}{'forward':>9}{'reversed':>9}{'fwd, smoothed bias':>20}{'fwd, rest bias':>16}")
    rows, octs = [], []
    for t in trials:
        f = estimate(t.gyr, t.acc, rate=t.rate)
        b = estimate(reversed_rates(t.gyr), np.ascontiguousarray(t.acc[::-1]), rate=t.rate)
        s = estimate(t.gyr, t.acc, rate=t.rate, smooth=True)
        m0 = int(np.argmax(t.movement))
        r = int(round(t.rate))
        rest_bias = t.gyr[max(0, m0 - 20 * r):max(1, m0 - r)].mean(0)
        ef = vertical_error(f.dcm, t.ref, t.movement)
        eb = vertical_error(b.dcm[::-1], t.ref, t.movement)
        es = vertical_error(estimate(t.gyr - s.bias, t.acc, rate=t.rate, params=fixed).dcm, t.ref, t.movement)
        er = vertical_error(estimate(t.gyr - rest_bias, t.acc, rate=t.rate, params=fixed).dcm, t.ref, t.movement)
        row = [rms(ef), rms(eb), rms(es), rms(er)]
        rows.append(row)
        parts = np.array_split(np.arange(ef.size), 8)
        octs.append([[rms(ef[p]) for p in parts], [rms(eb[p]) for p in parts]])
        print(f"{t.name[:15]:<16}{row[0]:>9.3f}{row[1]:>9.3f}{row[2]:>20.3f}{row[3]:>16.3f}")
    m = np.mean(rows, axis=0)
    print(f"{'mean':<16}{m[0]:>9.3f}{m[1]:>9.3f}{m[2]:>20.3f}{m[3]:>16.3f}")
    o = np.mean(octs, axis=0)
    print("\nmean RMSE in each eighth of the movement phase (forward time)")
    print("forward  " + " ".join(f"{v:.3f}" for v in o[0]))
    print("reversed " + " ".join(f"{v:.3f}" for v in o[1]))


if __name__ == "__main__":
    main()
