"""Platforms: the default against paper() and VQF on robots, drones and hands, and the ablation
of the bias prior and the bias hold.

    python benchmarks/platforms.py [--quick] [--seeds 1,2,3] [--rates 50,200]
    # --quick: 30, 100 and 1000 Hz only; --seeds: other simulated draws (held out: the
    # defaults were chosen on seed 0); --rates: the rates to simulate

Cases: the two shared robot bags (../shared/data/vehicles, when present; reference = the
IMU's own orientation) and the simulated platforms of ``dcmimu.simulate.platforms`` (vehicle,
multirotor, handheld, walker; consumer and industrial grade; 30-1000 Hz; seed 0). Per case:
inclination RMSE, yaw-change RMSE (deg), yaw drift (deg/min: the slope of the unwrapped
heading error, which keeps telling filters apart where the yaw-change RMSE saturates near
104 deg) and the largest bias error after the first 10 s of motion (deg/s; simulations) or
the largest |bias| (bags). Also the handhelds and walkers logged from 3 s on, already moving
(no rest to learn the bias from; named ...-from3s), and the multirotors logged from 30 s on, in the
middle of their manoeuvres (a log begun, or a filter restarted, in flight: no hover to start
from; ...-from30s), and the multirotors and vehicles with three times their vibration (no
damping: the multirotor's accelerometer sees 4-5 m/s2 RMS from its motors; ...-vib3). Then, per variant of Params(), the same over all cases, summarised: on how
many simulated cases it is at least as good as VQF (inclination, yaw change, yaw drift; the
handhelds and walkers from motion, the multirotors in flight and the vibrating platforms counted apart:
inclination and worst bias error; vibrating also yaw change), the median and worst bias error, and BROAD (shared nine trials):
mean inclination cold, with +7 deg/s cold, and from the first moving sample with +2 and +7
deg/s.
"""

from __future__ import annotations

import argparse
import math
import pathlib

import numpy as np

from dcmimu import Params
from dcmimu.experiments import recordings as rb

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"


def variants() -> list[tuple[str, Params]]:
    D = Params()
    return [
        ("Params() (default)", D),
        ("  no start window (start=None)", D.replace(start=None)),
        ("  start window 0.25 s (before)", D.replace(start=D.start.replace(window_s=0.25))),
        ("  start window 1 s", D.replace(start=D.start.replace(window_s=1.0))),
        ("  no start extension (extend_s=0)", D.replace(start=D.start.replace(extend_s=0.0))),
        ("  R/W while the low-pass fills (before)", D.with_values({"lowpass.fill_follow": False})),
        ("  kappa as estimated (noise_z 0, before)", D.with_values({"bias_hold.noise_z": 0.0})),
        ("  kappa one standard error low (noise_z 1)", D.with_values({"bias_hold.noise_z": 1.0})),
        ("  kappa three standard errors low (noise_z 3)", D.with_values({"bias_hold.noise_z": 3.0})),
        ("  no slow-innov. R (slow_innovation=None)", D.replace(slow_innovation=None)),
        ("  no sustained-accel. R (sustained=None)", D.replace(sustained=None)),
        ("  sustained: r_s 10 s", D.replace(sustained=D.sustained.replace(r_s=10.0))),
        ("  sustained: tolerance 0.1 m/s2", D.replace(sustained=D.sustained.replace(tol=0.1))),
        ("  horizontal bias held in full", D.with_values({"bias_hold.horizontal": 1.0})),
        ("  horizontal share kept after a rest", D.with_values({"bias_hold.horizontal_fade": False})),
        ("  horizontal bias held at 0.9 (before)", D.with_values({"bias_hold.horizontal": 0.9})),
        ("  horizontal bias held at 0.7", D.with_values({"bias_hold.horizontal": 0.7})),
        ("  hold 1 - w throughout (open_above=0)", D.with_values({"bias_hold.open_above": 0.0})),
        ("  no bias hold (nor slow-innovation R)", D.replace(bias_hold=None, slow_innovation=None)),
        ("  hold without the bias-std fade", D.replace(bias_hold=D.bias_hold.replace(bias_std=0.0))),
        ("  hold fades at every sustained accel.", D.with_values({"slow_innovation.hold_std": 0.0})),
        ("  hold fade undone from 0.35 deg", D.with_values({"slow_innovation.hold_std": math.radians(0.35)})),
        ("  hold fade undone from 1.4 deg", D.with_values({"slow_innovation.hold_std": math.radians(1.4)})),
        ("  motion-bias std 0.3 deg/s (before)", D.with_values({"motion_bias.std": math.radians(0.3)})),
        ("  motion-bias std 0.1 deg/s", D.with_values({"motion_bias.std": math.radians(0.1)})),
        ("  memory kept whole (memory_follow off)", D.with_values({"motion_bias.memory_follow": False})),
        ("  no motion-bias memory (memory_s 0)", D.with_values({"motion_bias.memory_s": 0.0})),
        ("  fade and memory as before", D.with_values({"slow_innovation.hold_std": 0.0,
                                                     "motion_bias.memory_follow": False,
                                                     "bias_hold.horizontal_fade": False})),
        ("  hold without the rate condition", D.replace(bias_hold=D.bias_hold.replace(tilt_rate=0.0))),
        ("  hold in full, without the fade", D.with_values({"bias_hold.horizontal": 1.0, "bias_hold.bias_std": 0.0})),
        ("  rest as before (acc 0.2, no vib. drift)", D.with_values({"rest.acc_thresh": 0.2,
                                                                  "rest.drift_per_vibration": 0.0})),
        ("  rest: accelerometer threshold 2 m/s2", D.with_values({"rest.acc_thresh": 2.0})),
        ("  rest: no drift growth with vibration", D.with_values({"rest.drift_per_vibration": 0.0})),
        ("  rest: drift growth 1.0 per m/s2", D.with_values({"rest.drift_per_vibration": 1.0})),
        ("  rest: drift test without its noise", D.with_values({"rest.drift_noise": 0.0})),
        ("  scale prior 0.5 % (before)", D.with_values({"gyr_scale.std": 0.005})),
        ("  rest: quiet rest as any (quiet_gyr 0, before)", D.with_values({"rest.quiet_gyr": 0.0})),
        ("  rest: quiet below 0.25 deg/s", D.with_values({"rest.quiet_gyr": math.radians(0.25)})),
        ("  rest: quiet below 1 deg/s", D.with_values({"rest.quiet_gyr": math.radians(1.0)})),
        ("  rest: quiet rest to 1 % (quiet_min 0.01)", D.with_values({"rest.quiet_min": 0.01})),
        ("  rest: vertical at once (vertical_s 0)", D.with_values({"rest.vertical_s": 0.0})),
        ("  rest: vertical after 4 s", D.with_values({"rest.vertical_s": 4.0})),
        ("  rest: a still start's tilt ends it (before)", D.with_values({"rest.start_tilt": 0.0})),
        ("  rest: quiet_acc 4 (raw accel. vibrating)", D.with_values({"rest.quiet_acc": 4.0})),
        ("  rest: no raw accel. at rest (acc_r2 0)", D.with_values({"rest.acc_r2": 0.0})),
        ("  bias prior 20 deg/s", D.replace(p_bias2_init=math.radians(20.0) ** 2)),
        ("  previous default (prior 20, no hold)", D.replace(p_bias2_init=math.radians(20.0) ** 2, bias_hold=None, slow_innovation=None,
                                                            sustained=None, start=None)),
        ("Params.paper()", Params.paper()),
    ]


def broad_means(p: Params) -> str:
    d = SHARED / "broad"
    if not d.is_dir():
        return "BROAD not found"
    from dcmimu.experiments.benchmark import dcmimu_estimator, load_trials, run_benchmark

    tr = load_trials(d)
    est = {"x": dcmimu_estimator(p)}
    m = [run_benchmark(tr, est, bias_deg_s=b, from_motion=fm).mean("x") for b, fm in
         ((0.0, False), (7.0, False), (2.0, True), (7.0, True))]
    return "BROAD incl {:.3f}, +7 cold {:.3f}, +2 moving {:.3f}, +7 moving {:.3f}".format(*m)


def _numbers(text: str) -> tuple[float, ...]:
    """A comma-separated list of numbers (argparse type)."""
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="30, 100 and 1000 Hz only")
    ap.add_argument("--seeds", type=_numbers, default=(0,), help="simulated draws, e.g. 1,2,3 (default 0)")
    ap.add_argument("--rates", type=_numbers, help="rates to simulate, Hz (default 30,50,100,200,1000)")
    args = ap.parse_args()
    rates = args.rates or ((30.0, 100.0, 1000.0) if args.quick else (30.0, 50.0, 100.0, 200.0, 1000.0))
    seeds = tuple(int(v) for v in args.seeds)
    cases = []
    if (SHARED / "vehicles").is_dir():
        try:
            cases += rb.load_cases([SHARED / "vehicles"])
        except Exception as exc:  # the bags need the ros extra
            print(f"(shared bags skipped: {exc})")
    sims = rb.platform_cases(("vehicle", "multirotor", "handheld", "walker"), rates, ("consumer", "industrial"), seeds=seeds)
    moving = rb.platform_cases(("handheld", "walker"), rates, ("consumer", "industrial"), seeds=seeds, start_s=3.0)
    flying = rb.platform_cases(("multirotor",), rates, ("consumer", "industrial"), seeds=seeds, start_s=30.0)
    shaking = rb.platform_cases(("vehicle", "multirotor"), rates, ("consumer", "industrial"), seeds=seeds,
                                vibration_scale=3.0)
    cases += sims + moving + flying + shaking
    vqf = rb.estimators(["vqf"])
    if not vqf:
        print("VQF is not installed (pip install 'dcmimu[compare]'); no comparison column")
    ests = {name: rb.dcmimu_estimator(p) for name, p in variants()}
    ests.update(vqf)
    tab = rb.evaluate(cases, ests)

    def cell(s):
        b = s.bias_error if math.isfinite(s.bias_error) else (max(s.bias_max) if math.isfinite(s.bias_max[0]) else math.nan)
        return f"{s.inclination:6.2f} {s.yaw_change:6.1f} {s.yaw_drift:6.1f} {b:5.2f}"

    show = ["Params() (default)", "Params.paper()"] + list(vqf)
    print(f"{'case':<40}" + "".join(f"{n[:26]:>29}" for n in show))
    print(f"{'':<40}" + "".join(f"{'incl  yaw  drift  bias':>29}" for _ in show))
    for c in tab.cases:
        print(f"{c[:39]:<40}" + "".join(f"{cell(tab.scores[c][n]):>29}" for n in show))
    print()
    sim_names = [c.name for c in sims]
    mov_names = [c.name for c in moving]
    fly_names = [c.name for c in flying]
    vib_names = [c.name for c in shaking]
    apart = set(sim_names) | set(mov_names) | set(fly_names) | set(vib_names)
    print(f"{'variant':<42}{'incl<=VQF':>10}{'yaw<=VQF':>10}{'drift<=VQF':>11}{'b err med':>10}{'worst':>8}"
          f"{'from motion':>14}{'in flight':>12}{'vibrating i/y':>17}   bags incl/yaw/|b|max")
    for name, p in variants():
        if vqf:
            inc = sum(tab.scores[c][name].inclination <= tab.scores[c]["vqf"].inclination for c in sim_names)
            yaw = sum(tab.scores[c][name].yaw_change <= tab.scores[c]["vqf"].yaw_change for c in sim_names)
            dri = sum(tab.scores[c][name].yaw_drift <= tab.scores[c]["vqf"].yaw_drift for c in sim_names)
            mov = sum(tab.scores[c][name].inclination <= tab.scores[c]["vqf"].inclination for c in mov_names)
            fly = sum(tab.scores[c][name].inclination <= tab.scores[c]["vqf"].inclination for c in fly_names)
            vin = sum(tab.scores[c][name].inclination <= tab.scores[c]["vqf"].inclination for c in vib_names)
            vya = sum(tab.scores[c][name].yaw_change <= tab.scores[c]["vqf"].yaw_change for c in vib_names)
        else:
            inc = yaw = dri = mov = fly = vin = vya = -1
        be = [tab.scores[c][name].bias_error for c in sim_names]
        mb = max(tab.scores[c][name].bias_error for c in mov_names)
        fb = max(tab.scores[c][name].bias_error for c in fly_names)
        vb = max(tab.scores[c][name].bias_error for c in vib_names)
        bags = " ".join(f"{tab.scores[c][name].inclination:.2f}/{tab.scores[c][name].yaw_change:.1f}/"
                        f"{max(tab.scores[c][name].bias_max):.2f}" for c in tab.cases if c not in apart)
        print(f"{name:<42}{inc:>7}/{len(sim_names):<2}{yaw:>7}/{len(sim_names):<2}{dri:>8}/{len(sim_names):<2}"
              f"{np.median(be):>10.2f}{max(be):>8.2f}{mov:>6}/{len(mov_names):<2} {mb:>4.2f}"
              f"{fly:>4}/{len(fly_names):<2} {fb:>4.2f}{vin:>4}/{vya}/{len(vib_names):<2} {vb:>4.2f}   {bags}", flush=True)
        print(f"{'':<42}{broad_means(p)}", flush=True)
    if vqf:
        be = [tab.scores[c]["vqf"].bias_error for c in sim_names]
        bags = " ".join(f"{tab.scores[c]['vqf'].inclination:.2f}/{tab.scores[c]['vqf'].yaw_change:.1f}/"
                        f"{max(tab.scores[c]['vqf'].bias_max):.2f}" for c in tab.cases if c not in apart)
        mb = max(tab.scores[c]["vqf"].bias_error for c in mov_names)
        fb = max(tab.scores[c]["vqf"].bias_error for c in fly_names)
        vb = max(tab.scores[c]["vqf"].bias_error for c in vib_names)
        print(f"{'VQF':<42}{'':>31}{np.median(be):>10.2f}{max(be):>8.2f}{'':>9} {mb:>4.2f}{'':>7} {fb:>4.2f}"
              f"{'':>12} {vb:>4.2f}   {bags}")


if __name__ == "__main__":
    main()
