"""Ablation of the default filter on BROAD: what each option of Params() contributes.

    python benchmarks/ablation.py [DIR]      # DIR defaults to ../shared/data/broad

(The same options on robots, drones and simulated platforms: benchmarks/platforms.py.)

Each row switches one option of ``Params()`` back to the published behaviour (or, for the
noise scaling, runs the trials decimated to a third of their rate with unchanged values).
Columns: mean and worst-trial inclination RMSE and mean heading RMSE (deg, BROAD
definitions), cold start; mean inclination with +4 deg/s bias started at the first
moving sample; and, on the simulated rotation and acceleration tests of the paper
(device B calibrated, +2 deg/s added; ``dcmimu.simulate``), the inclination RMSE.
"""

from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

from dcmimu import Params
from dcmimu.experiments.benchmark import dcmimu_estimator, load_trials, run_benchmark
from dcmimu.experiments.metrics import rmse
from dcmimu.filter import estimate
from dcmimu.simulate import CALIBRATED, acceleration_test, measure, rotation_test


def main() -> None:
    d = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
    trials = load_trials(d)
    D = Params()
    h = 1.0 / trials[0].rate  # the per-sample values equal to the defaults at the recorded rate
    per_sample = D.replace(rate_independent=False, q_dcm2=D.q_dcm2 / h, q_bias2=D.q_bias2 / h,
                           r_acc2=D.r_acc2 / h, r_a2=D.r_a2 / h, rest=D.rest.replace(bias_r2=D.rest.bias_r2 / h), q_scale2=D.q_scale2 / h)
    rows = [
        ("Params() (recommended default)", D, 1),
        ("  first-order prediction (paper)", D.replace(prediction="first_order"), 1),
        ("  no scale-error states (gyr_scale=None)", D.replace(gyr_scale=None), 1),
        ("  scale prior 0.5 % (before)", D.with_values({"gyr_scale.std": 0.005}), 1),
        ("  the same at 1/3 of the rate", D.with_values({"gyr_scale.std": 0.005}), 3),
        ("  quiet rest as any (rest.quiet_gyr 0, before)", D.with_values({"rest.quiet_gyr": 0.0}), 1),
        ("  quiet rest to 1 % of bias_r2 (quiet_min)", D.with_values({"rest.quiet_min": 0.01}), 1),
        ("  scale prior 1 % (gyr_scale.std = 0.01)", D.with_values({"gyr_scale.std": 0.01}), 1),
        ("  scale prior 0.3 % (gyr_scale.std = 0.003)", D.with_values({"gyr_scale.std": 0.003}), 1),
        ("  low-pass not coupled to the bias", D.with_values({"lowpass.bias_coupling": False}), 1),
        ("  bias prior 5.7 deg/s (paper's 0.1 rad/s)", D.replace(p_bias2_init=0.1**2), 1),
        ("  bias prior 20 deg/s (before)", D.replace(p_bias2_init=math.radians(20.0)**2), 1),
        ("  no gap handling (gap_s 0, before)", D.replace(gap_s=0.0), 1),
        ("  no glitch test (gyr_jump 0, before)", D.replace(gyr_jump=0.0), 1),
        ("  no start window (start=None)", D.replace(start=None), 1),
        ("  start window 0.25 s (before)", D.replace(start=D.start.replace(window_s=0.25)), 1),
        ("  no start extension (extend_s=0)", D.replace(start=D.start.replace(extend_s=0.0)), 1),
        ("  R/W while the low-pass fills (before)", D.with_values({"lowpass.fill_follow": False}), 1),
        ("  kappa as estimated (noise_z 0, before)", D.with_values({"bias_hold.noise_z": 0.0}), 1),
        ("  no slow-innovation R (slow_innovation=None)", D.replace(slow_innovation=None), 1),
        ("  no bias hold (nor slow-innovation R)", D.replace(bias_hold=None, slow_innovation=None), 1),
        ("  hold without the bias-std fade", D.with_values({"bias_hold.bias_std": 0.0}), 1),
        ("  hold fades at every sustained accel. (hold_std 0)", D.with_values({"slow_innovation.hold_std": 0.0}), 1),
        ("  horizontal bias held in full", D.with_values({"bias_hold.horizontal": 1.0}), 1),
        ("  horizontal share kept after a rest",
         D.with_values({"bias_hold.horizontal_fade": False}), 1),
        ("  horizontal bias held at 0.9 (before)", D.with_values({"bias_hold.horizontal": 0.9}), 1),
        ("  hold 1 - w throughout (open_above = 0, before)", D.with_values({"bias_hold.open_above": 0.0}), 1),
        ("  hold without the rate condition", D.with_values({"bias_hold.tilt_rate": 0.0}), 1),
        ("  previous default (prior 20, no hold)", D.replace(p_bias2_init=math.radians(20.0)**2, bias_hold=None, slow_innovation=None,
                                                             sustained=None, start=None), 1),
        ("  neither (coupling off, prior 5.7 deg/s)", D.with_values({"lowpass.bias_coupling": False, "p_bias2_init": 0.1**2}), 1),
        ("  rest gate without the 6 deg/s cap", D.with_values({"rest.gate_bias_max": 0.0}), 1),
        ("  rest gate tolerance 2 deg/s (rest.rate_tol)", D.with_values({"rest.rate_tol": math.radians(2.0)}), 1),
        ("  scale-error random walk (gyr_scale.q2 1e-6)", D.with_values({"gyr_scale.q2": 1e-6}), 1),
        ("  no motion bias (motion_bias=None)", D.replace(motion_bias=None), 1),
        ("  motion-bias std 0.3 deg/s (before)", D.with_values({"motion_bias.std": math.radians(0.3)}), 1),
        ("  no motion-bias memory across rests", D.with_values({"motion_bias.memory_s": 0.0}), 1),
        ("  memory kept whole (memory_follow off)", D.with_values({"motion_bias.memory_follow": False}), 1),
        ("  constant R 0.125 (before; slow_turn=None)", D.replace(slow_turn=None, r_acc2=0.125), 1),
        ("  constant R 0.06 (slow_turn=None)", D.replace(slow_turn=None), 1),
        ("  no sustained-acceleration variance (sustained=None)", D.replace(sustained=None), 1),
        ("  still-R not faded by bias uncertainty", D.with_values({"slow_turn.bias_std": 0.0}), 1),
        ("  no accelerometer low-pass (nor start window)", D.replace(lowpass=None, start=None), 1),
        ("  no rest detection (rest=None)", D.replace(rest=None, motion_bias=None), 1),
        ("  no scale-error noise (q_scale2 = 0)", D.replace(q_scale2=0.0), 1),
        ("  published yaw", D.replace(yaw_method="published"), 1),
        ("  + adaptive R term (r_a2 = 0.1 m/s2 s)", D.replace(r_a2=0.1), 1),
        ("  + paper's adaptive R term (r_a2 = 100 h)", D.replace(r_a2=100.0 * h), 1),
        ("  weaker zero-rate update (rest_bias_r2 9e-4)", D.with_values({"rest.bias_r2": 9e-4}), 1),
        ("  rest without the accelerometer drift check", D.with_values({"rest.acc_drift": 0.0}), 1),
        ("  drift test without its noise (drift_noise 0)", D.with_values({"rest.drift_noise": 0.0}), 1),
        ("  the same at 1/3 of the rate", D.with_values({"rest.drift_noise": 0.0}), 3),
        ("  no accelerometer update at rest", D.with_values({"rest.acc_r2": 0.0}), 1),
        ("  rest as before (acc 0.2, no vibration drift)",
         D.with_values({"rest.acc_thresh": 0.2, "rest.drift_per_vibration": 0.0}), 1),
        ("  rest: vertical at once (vertical_s 0)", D.with_values({"rest.vertical_s": 0.0}), 1),
        ("  rest: a still start's tilt ends it (start_tilt 0, before)", D.with_values({"rest.start_tilt": 0.0}), 1),
        ("  DCM process noise 7.5e-5 (before)", D.replace(q_dcm2=7.5e-5), 1),
        ("  P0 = 1 after accelerometer initialisation", D.replace(p_dcm2_accel_init=0.0), 1),
        ("  rest without the drift check and the gate", D.with_values({"rest.acc_drift": 0.0, "rest.gate": 0.0}), 1),
        ("  Joseph-form update", D.replace(joseph=True), 1),
        ("Params() at 1/3 of the rate", D, 3),
        ("  per-sample noise values, 1/3 of the rate", per_sample, 3),
        ("Params.paper()", Params.paper(), 1),
        ("  + exact prediction", Params.paper().replace(prediction="exact"), 1),
    ]
    sims = [measure(f(150.0), CALIBRATED["B"], seed=1, rate=150.0).with_gyr_bias(math.radians(2.0))
            for f in (rotation_test, acceleration_test)]
    print(f"{'variant':<46}{'incl mean':>10}{'worst':>7}{'heading':>9}{'+4/s moving':>12}{'sim rot':>9}{'sim acc':>9}")
    for name, p, k in rows:
        tr = [t.decimated(k) for t in trials]
        est = {"x": dcmimu_estimator(p)}
        a = run_benchmark(tr, est)
        b = run_benchmark(tr, est, bias_deg_s=4.0, from_motion=True)
        inc = [e.inclination for e in a.errors["x"].values()]
        sim = [rmse(estimate(s.gyr, s.acc, t=s.t, params=p).quat, s.quat, s.movement).inclination for s in sims]
        print(f"{name:<46}{np.mean(inc):>10.3f}{np.max(inc):>7.2f}{a.mean('x', 'heading'):>9.2f}{b.mean('x'):>12.3f}"
              f"{sim[0]:>9.2f}{sim[1]:>9.2f}", flush=True)


if __name__ == "__main__":
    main()
