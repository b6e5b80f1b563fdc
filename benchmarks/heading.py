"""The heading filter (dcmimu.heading): what each of its options contributes, on BROAD 9D and
on simulated magnetic disturbances, beside VQF 9D.

    python benchmarks/heading.py [DIR]      # DIR defaults to ../shared/data/broad (skipped if absent)

Columns:

- BROAD (nine trials, cold start, BROAD's definitions, no heading offset removed): mean total
  error online and with the smoother (deg);
- simulated, ``dcmimu.simulate`` (handheld industrial and consumer grade, multirotor
  industrial; 100 Hz; the room turned so that the sensor does not start facing east):
  mean heading RMSE on a clean field after 10 s; a magnet passed for 30 s (40 µT peak,
  :class:`~dcmimu.simulate.magnetic.StationaryMagnet`): the largest heading error during the
  pass for the industrial handheld and for all cases, and from 10 s after it (all cases);
  a magnetometer never calibrated (30 µT of hard iron): the mean heading RMSE after 30 s; a
  start beside a magnet the sensor then leaves: the mean heading RMSE after 60 s; a magnet attached to the sensor for 30 s: the largest heading
  error from 5 s after it was attached to the end.

Each row changes one option of ``HeadingParams()``; the last row is VQF 2.1.2 9D (online).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys

import numpy as np

from dcmimu import estimate
from dcmimu.experiments.metrics import error_angles, rmse
from dcmimu.heading import HeadingParams
from dcmimu.orientation import quat_about_z, quat_mul
from dcmimu.simulate import platform_recording
from dcmimu.simulate.magnetic import AttachedMagnet, StationaryMagnet, measure_mag

VARIANTS = {
    "HeadingParams() (default)": {},
    "no innovation gate (gate 0)": dict(gate=0.0),
    "norm and dip tests loose (20 %, 20 deg)": dict(norm_tol=0.2, dip_tol=math.radians(20)),
    "norm and dip tests tight (3 %, 3 deg)": dict(norm_tol=0.03, dip_tol=math.radians(3)),
    "no hard-iron takeover (candidate_turn 0)": dict(candidate_turn=0.0),
    "no recovery after a drift": dict(recover=False),
    "no rollback before a disturbance (rollback_s 0)": dict(rollback_s=0.0),
    "no settling after a disturbance (settle_s 0)": dict(settle_s=0.0),
    "no self-calibration (self_cal_s 0)": dict(self_cal_s=0.0),
    "no re-homing (rehome False)": dict(rehome=False),
    "no finding again after a gap (gap_s 0)": dict(gap_s=0.0),
    "hard iron learnt all the time": dict(hard_iron_std_rel=0.02, hard_iron_noise_rel=1e-3),
    "drift-rate state (rate_std 0.01 rad/s)": dict(rate_std=0.01),
    "new-field takeover after 20 s": dict(new_field_s=20.0),
    "reference field fixed (ref_tau_s 0)": dict(ref_tau_s=0.0),
    "faster heading (heading_noise x4)": dict(heading_noise=0.002),
    "slower heading (heading_noise / 2)": dict(heading_noise=0.00025),
}
CASES = (("handheld", "industrial"), ("handheld", "consumer"), ("multirotor", "industrial"))


def _turned(sim, yaw=0.9):
    truth = dataclasses.replace(sim.truth, quat=quat_mul(quat_about_z(yaw), sim.truth.quat))
    return dataclasses.replace(sim, truth=truth)


def _vqf(g, a, m, rate):
    import vqf

    g, a, m = (np.ascontiguousarray(x, dtype=np.float64) for x in (g, a, m))
    return vqf.VQF(1.0 / rate).updateBatch(g, a, np.nan_to_num(m))["quat9D"]


def sim_columns(run) -> list[float]:
    """``run(gyr, acc, mag, t, rate) -> quat``: the seven simulated columns."""
    clean, during, after, attached, uncal, boot = [], [], [], [], [], []
    for plat, grade in CASES:
        sim = _turned(platform_recording(plat, 100.0, grade, seed=1))
        t = sim.t
        s = t[-1] / 3
        for kind in ("clean", "pass", "attached", "uncalibrated", "boot"):
            dist = {"clean": [], "pass": [StationaryMagnet(s, 30.0)], "attached": [AttachedMagnet(s, s + 30)],
                    "uncalibrated": [], "boot": [StationaryMagnet(-12.5, 25.0, 40.0)]}[kind]
            hard = (30.0, -20.0, 25.0) if kind == "uncalibrated" else (0.0, 0.0, 0.0)
            mag = measure_mag(sim.truth, disturbances=dist, hard_iron=hard, seed=2).mag
            e = np.degrees(error_angles(run(sim.gyr, sim.acc, mag, t, 100.0), sim.quat, None, "none")["heading"])
            if kind == "clean":
                clean.append(np.sqrt(np.mean(e[t > 10] ** 2)))
            elif kind == "pass":
                during.append(e[(t >= s) & (t <= s + 30)].max())
                after.append(e[t >= s + 40].max())
            elif kind == "attached":
                attached.append(e[(t > s + 5)].max())
            elif kind == "uncalibrated":
                uncal.append(np.sqrt(np.mean(e[t > 30] ** 2)))
            else:
                boot.append(np.sqrt(np.mean(e[t > 60] ** 2)))
    # CASES[0] is the industrial handheld: its pass on its own, then the largest of all cases
    return [float(np.mean(clean)), float(during[0]), float(np.max(during)), float(np.max(after)),
            float(np.max(attached)), float(np.mean(uncal)), float(np.mean(boot))]


def broad_columns(trials, hp) -> list[float]:
    on, sm = [], []
    for t in trials:
        for smooth, acc in ((False, on), (True, sm)):
            q = estimate(t.gyr, t.acc, rate=t.rate, mag=t.mag, heading=hp, smooth=smooth).quat
            acc.append(rmse(q, t.ref, t.movement, remove_heading="none").total)
    return [float(np.mean(on)), float(np.mean(sm))]


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    trials = []
    if d.is_dir():
        from dcmimu.experiments.benchmark import load_trials

        trials = load_trials(d)
    head = (f"{'variant':<50}{'BROAD online':>13}{'smoother':>9}{'clean':>8}{'pass (ind.)':>12}{'pass max':>9}"
            f"{'after':>7}{'attached':>9}{'uncal.':>8}{'boot':>7}")
    print("BROAD: mean total error, deg; simulated: heading error, deg (see the docstring)")
    print(head)
    for name, kw in VARIANTS.items():
        hp = HeadingParams(**kw)
        b = broad_columns(trials, hp) if trials else [math.nan, math.nan]
        sc = sim_columns(lambda g, a, m, t, r: estimate(g, a, t=t, mag=m, heading=hp).quat)
        print(f"{name:<50}{b[0]:>13.2f}{b[1]:>9.2f}{sc[0]:>8.2f}{sc[1]:>12.1f}{sc[2]:>9.1f}{sc[3]:>7.1f}{sc[4]:>9.1f}"
              f"{sc[5]:>8.1f}{sc[6]:>7.1f}", flush=True)
    try:
        import vqf  # noqa: F401
    except ImportError:
        print("(VQF not installed: pip install 'dcmimu[compare]')")
        return
    vb = [math.nan, math.nan]
    if trials:
        vb = [float(np.mean([rmse(_vqf(t.gyr, t.acc, t.mag, t.rate), t.ref, t.movement, remove_heading="none").total
                             for t in trials])), math.nan]
    sc = sim_columns(lambda g, a, m, t, r: _vqf(g, a, m, r))
    print(f"{'VQF 2.1.2 9D online':<50}{vb[0]:>13.2f}{'':>9}{sc[0]:>8.2f}{sc[1]:>12.1f}{sc[2]:>9.1f}{sc[3]:>7.1f}"
          f"{sc[4]:>9.1f}{sc[5]:>8.1f}{sc[6]:>7.1f}")


if __name__ == "__main__":
    main()
