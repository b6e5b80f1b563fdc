"""How far a gyroscope's bias in motion differs from its bias at the rest before: the physics
behind ``MotionBias.std``, measured on BROAD's optical reference.

    python benchmarks/motion_bias.py [DIR]      # default ../shared/data/broad; a few seconds

Per trial, the gyroscope minus the reference's body rate (each over 0.5 s windows: the
rotation between the window's first and last reference orientation over its length) is a
bias measurement; its per-axis median over each rest and each motion segment (BROAD's
movement mask) is that segment's bias. Printed: each motion segment's bias minus the rest
before it, the last rest's bias minus the first's (the bias's own stability over the trial),
and the RMS and largest of the changes at motion. A motion whose mean rate on an axis
exceeds 20 deg/s (a persistent rotation) or whose RMS rate exceeds 150 deg/s is listed but
left out of the summary: there the difference also holds the scale-factor error times the
mean rate and the reference's own timing error, which the filter's scale states and the
time alignment take, not the bias.
"""

from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

from dcmimu.experiments.benchmark import load_trials
from dcmimu.orientation import body_rates

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
WINDOW_S = 0.5
PERSISTENT_DEG_S = 20.0
FAST_DEG_S = 150.0


def segment_biases(trial) -> list[tuple[bool, float, np.ndarray, np.ndarray, float]]:
    """(moving, start s, bias deg/s (3,), mean rate deg/s (3,), RMS rate deg/s) per segment of
    at least 3 s."""
    k = int(round(WINDOW_S * trial.rate))
    idx = np.arange(0, len(trial.gyr), k)
    # the reference's body rate over each window [idx[j-1], idx[j]] (row j), and the gyroscope's
    # mean over the same samples (each gyroscope sample covers the interval before it)
    ref_rate = body_rates(trial.ref[idx], idx / trial.rate)[1:]
    gyr = np.stack([trial.gyr[a + 1:b + 1].mean(0) for a, b in zip(idx[:-1], idx[1:])])
    ok = np.isfinite(ref_rate).all(1)
    diff = np.degrees(gyr - ref_rate)[ok]
    mov = trial.movement[idx[:-1]][ok]
    first = idx[:-1][ok]
    out, start = [], 0
    for j in range(1, len(mov) + 1):
        if j == len(mov) or mov[j] != mov[start]:
            if j - start >= 6:  # at least 3 s
                g = np.degrees(trial.gyr[first[start]:first[j - 1] + k])  # the samples themselves
                out.append((bool(mov[start]), first[start] / trial.rate, np.median(diff[start:j], 0), g.mean(0),
                            float(np.sqrt((g ** 2).mean()))))
            start = j
    return out


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else SHARED
    if not d.is_dir():
        sys.exit(f"{d}: not found (BROAD trials; give the folder)")
    kept, rests = [], []
    print(f"{'trial':<16}{'motion at':>10}   bias change from the rest before, deg/s (x, y, z)   mean rate, deg/s")
    for t in load_trials(d):
        rest = None
        segs = segment_biases(t)
        still = [(t0, b) for moving, t0, b, _, _ in segs if not moving]
        if len(still) >= 2:  # the bias's own stability: the last rest against the first
            rests.append((t.name, still[-1][0] - still[0][0], still[-1][1] - still[0][1]))
        for moving, t0, b, mean_rate, rms in segs:
            if not moving:
                rest = b
                continue
            if rest is None:
                continue
            ch = b - rest
            left = np.abs(mean_rate).max() > PERSISTENT_DEG_S or rms > FAST_DEG_S
            print(f"{t.name[:15]:<16}{t0:>8.0f} s   {ch[0]:+6.2f} {ch[1]:+6.2f} {ch[2]:+6.2f}"
                  f"{'':<28}{' '.join(f'{v:+6.1f}' for v in mean_rate)}" + ("   (left out)" if left else ""))
            if not left:
                kept.append(ch)
    if rests:
        print("\nthe last rest against the first (the bias's own stability):")
        for name, dt, ch in rests:
            print(f"{name[:15]:<16}{dt:>8.0f} s   {ch[0]:+6.3f} {ch[1]:+6.3f} {ch[2]:+6.3f}   "
                  f"random walk {np.abs(ch).max() / math.sqrt(dt):.4f} deg/s/sqrt(s) (largest axis)")
    if kept:
        c = np.array(kept)
        print(f"\n{len(c)} motion segments: change RMS {math.sqrt(np.mean(c ** 2)):.3f} deg/s per axis, "
              f"largest {np.abs(c).max():.3f}; per axis RMS " + ", ".join(f"{v:.3f}" for v in np.sqrt(np.mean(c ** 2, 0))))


if __name__ == "__main__":
    main()
