"""How much of the BROAD error do different estimators share?

    python benchmarks/common_error.py [DIR] [--shift-ms MS]

For every trial, the tilt error of each estimator is taken as a 2-D vector in the
navigation frame (the horizontal rotation axis of q_est ⊗ q_ref⁻¹ after removing its
heading part, times the inclination angle), over the movement phase. For a pair of
estimators A and B, the error splits into a common part (e_A + e_B)/2 and a half-difference
(e_A − e_B)/2. If the common part is close to both errors and the half-difference is small,
the two algorithms make the same error at the same time: it is in the data (reference
alignment and noise, the IMU/reference time offset, sensor errors that neither models),
and no change to either algorithm can remove it. Printed: RMS in degrees per trial and
the means, for dcmimu vs VQF (online) and the dcmimu smoother vs offlineVQF; then, per
trial, the angle between the accelerometer's mean direction and the reference's
vertical over the rests before and after the movement phase (what any estimator that
trusts the accelerometer at rest starts from), and the inclination RMSE of dcmimu and VQF
when the offset seen at the first rest is subtracted from the accelerometer as if it were
a constant bias.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from dcmimu.experiments.benchmark import advance, estimators, load_trials
from dcmimu.orientation import dcm_from_quat, quat_conj, quat_mul


def tilt_error(q: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(M, 2) horizontal tilt-error vectors, degrees, over ``mask`` (and where ref is finite)."""
    ok = mask & np.isfinite(ref).all(1)
    e = quat_mul(q[ok], quat_conj(ref[ok]))
    e *= np.sign(e[:, :1])
    w, x, y, z = e.T
    n = np.sqrt(w * w + z * z)
    # e = e_heading(about z) ⊗ e_tilt with e_tilt = (n, (w x + z y)/n, (w y − z x)/n, 0)
    tx = (w * x + z * y) / n
    ty = (w * y - z * x) / n
    s = np.sqrt(tx * tx + ty * ty)
    ang = 2.0 * np.arcsin(np.clip(s, 0.0, 1.0))
    scale = np.divide(ang, s, out=np.full_like(s, 2.0), where=s > 0)
    return np.degrees(np.column_stack((tx * scale, ty * scale)))


def first_rest_acc_offset(t, seconds: float = 10.0) -> np.ndarray:
    """Mean of acc − |acc|·(reference vertical) over the rest before the movement, x and y (m/s²)."""
    r = int(round(t.rate))
    m0 = int(np.argmax(t.movement))
    sl = slice(max(0, m0 - int(seconds * r)), max(0, m0 - r))
    ok = np.isfinite(t.ref[sl]).all(1)
    a = t.acc[sl][ok]
    d = np.mean(a - np.linalg.norm(a, axis=1, keepdims=True) * dcm_from_quat(t.ref[sl][ok]), axis=0)
    d[2] = 0.0
    return d


def rest_offset(t, seconds: float = 10.0) -> tuple[float, float]:
    """Angle (deg) between mean accelerometer direction and reference vertical (sensor frame),
    over the ``seconds`` before the first and after the last moving sample (1 s margin)."""
    r = int(round(t.rate))
    mv = np.flatnonzero(t.movement)
    out = []
    for sl in (slice(max(0, mv[0] - int(seconds * r)), max(0, mv[0] - r)),
               slice(mv[-1] + r, min(len(t.acc), mv[-1] + int(seconds * r)))):
        ref = t.ref[sl]
        ok = np.isfinite(ref).all(1)
        if ok.sum() < r:
            out.append(float("nan"))
            continue
        up = dcm_from_quat(ref[ok])  # the reference's vertical in the sensor frame
        a = t.acc[sl][ok] / np.linalg.norm(t.acc[sl][ok], axis=1, keepdims=True)
        d = np.mean(a, 0) - np.mean(up, 0)
        out.append(float(np.degrees(np.linalg.norm(d))))
    return out[0], out[1]


def rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(v * v, axis=1))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", nargs="?",
                    default=str(pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"))
    ap.add_argument("--shift-ms", type=float, default=0.0,
                    help="compare each estimate predicted this far ahead (as `dcmimu benchmark broad --shift-ms`)")
    args = ap.parse_args()
    pairs = [("dcmimu", "vqf"), ("dcmimu-smooth", "vqf-offline")]
    ests = estimators([n for p in pairs for n in p])
    missing = [n for p in pairs for n in p if n not in ests]
    if missing:
        raise SystemExit(f"needs vqf (pip install 'dcmimu[compare]'); missing: {', '.join(missing)}")
    trials = load_trials(args.directory)
    head = "".join(f"{a:>14}{b:>12}{'common':>8}{'half-diff':>10}" for a, b in pairs)
    widths = [14, 12, 8, 10] * len(pairs)
    print(f"tilt error RMS, deg (shift {args.shift_ms:g} ms)")
    print(f"{'trial':<16}{head}")
    rows = []
    for t in trials:
        E = {n: tilt_error(advance(e(t.gyr, t.acc, t.rate), t.gyr, args.shift_ms / 1000.0), t.ref, t.movement)
             for n, e in ests.items()}
        row = []
        for a, b in pairs:
            row += [rms(E[a]), rms(E[b]), rms(0.5 * (E[a] + E[b])), rms(0.5 * (E[a] - E[b]))]
        rows.append(row)
        print(f"{t.name[:15]:<16}" + "".join(f"{v:>{w}.3f}" for v, w in zip(row, widths)))
    m = np.mean(rows, axis=0)
    print(f"{'mean':<16}" + "".join(f"{v:>{w}.3f}" for v, w in zip(m, widths)))
    print("\naccelerometer direction vs reference vertical at rest, deg")
    print("(then the inclination RMSE of dcmimu and vqf without -> with the first rest's offset")
    print(" subtracted from the accelerometer as a constant bias)")
    print(f"{'trial':<16}{'before':>8}{'after':>8}{'dcmimu':>18}{'vqf':>18}")
    for t in trials:
        b, a = rest_offset(t)
        d = first_rest_acc_offset(t)
        cells = []
        for n in ("dcmimu", "vqf"):
            e0 = rms(tilt_error(ests[n](t.gyr, t.acc, t.rate), t.ref, t.movement))
            e1 = rms(tilt_error(ests[n](t.gyr, t.acc - d, t.rate), t.ref, t.movement))
            cells.append(f"{e0:.3f} -> {e1:.3f}")
        print(f"{t.name[:15]:<16}{b:>8.2f}{a:>8.2f}" + "".join(f"{c:>18}" for c in cells))


if __name__ == "__main__":
    main()
