"""The paper's experiments (docs/equations.md §8) on simulated devices and on BROAD, as data for a report.

:func:`run` computes everything and returns a :class:`Reproduction`; :func:`write_report`
draws the figures and writes ``report.md``. Error conventions (docs/equations.md §8): yaw, pitch and roll
of estimate and truth (ZYX); yaw unwrapped, then the initial yaw offset (at the first
evaluated sample) removed; RMSE in degrees over the evaluated samples.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from dcmimu import baselines
from dcmimu.experiments.benchmark import load_trials
from dcmimu.filter import estimate
from dcmimu.orientation import euler_from_quat
from dcmimu.params import Params
from dcmimu.simulate import CALIBRATED, DEVICES, acceleration_test, measure, rotation_test, warmup

#: The paper's Table 2 (rotation test) and Table 3 (acceleration test): RMSE yaw, pitch,
#: roll in degrees, for device A (MicroStrain Inertia-Link) and B (SparkFun 6DOF).
PAPER_TABLE2 = {"A": {"DCM-IMU": (1.57, 0.56, 0.61), "Madgwick": (2.40, 0.98, 1.52), "Mahony": (2.49, 0.68, 0.82)},
                "B": {"DCM-IMU": (3.91, 1.29, 1.46), "Madgwick": (4.28, 1.46, 1.71), "Mahony": (4.20, 1.22, 1.05)}}
PAPER_TABLE3 = {"A": {"DCM-IMU": (1.19, 0.42, 0.17), "Madgwick": (0.31, 0.93, 0.87), "Mahony": (0.31, 0.40, 0.32)},
                "B": {"DCM-IMU": (2.29, 0.26, 0.70), "Madgwick": (0.14, 0.78, 0.79), "Mahony": (0.16, 0.30, 0.40)}}

Method = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (gyr, acc, t) -> quat


def methods() -> dict[str, Method]:
    """The paper's three filters with its settings, and dcmimu's default."""
    return {
        "DCM-IMU": lambda g, a, t: estimate(g, a, t=t, params=Params.paper()).quat,
        "Madgwick": lambda g, a, t: baselines.madgwick(g, a, t=t, beta=0.1).quat,
        "Mahony": lambda g, a, t: baselines.mahony(g, a, t=t, kp=0.5, ki=0.0).quat,
        "dcmimu default": lambda g, a, t: estimate(g, a, t=t).quat,
    }


def euler_errors(q_est: np.ndarray, q_true: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(M, 3) yaw, pitch, roll errors in degrees over ``mask`` (docs/equations.md §8 conventions)."""
    ok = np.asarray(mask, bool) & np.isfinite(q_true).all(1) & np.isfinite(q_est).all(1)
    e_est = euler_from_quat(q_est[ok])
    e_true = euler_from_quat(q_true[ok])
    yaw = np.unwrap(e_est[:, 2]) - np.unwrap(e_true[:, 2])
    yaw -= yaw[0]
    pitch = e_est[:, 1] - e_true[:, 1]
    roll = np.angle(np.exp(1j * (e_est[:, 0] - e_true[:, 0])))
    return np.degrees(np.column_stack((yaw, pitch, roll)))


def rmse3(err: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.sqrt(np.mean(err ** 2, axis=0)))


@dataclass
class Reproduction:
    """Everything the report shows (degrees, °/s)."""

    quick: bool
    tables: dict = field(default_factory=dict)         # test -> device -> method -> (yaw, pitch, roll) RMSE
    errors: dict = field(default_factory=dict)         # test -> device -> method -> (M, 3) errors (first seed)
    bias_levels: list = field(default_factory=list)    # deg/s
    bias_sweep: dict = field(default_factory=dict)     # source -> test -> method -> (L, 3) RMSE
    bias_track: dict = field(default_factory=dict)     # t, estimate, std, truth (acceleration test, device B)
    warmup: dict = field(default_factory=dict)         # t, temperature, readings, fitted lines, true slopes
    broad: dict = field(default_factory=dict)          # test -> method -> (yaw, pitch, roll) RMSE
    broad_trials: dict = field(default_factory=dict)   # test -> [trial names]
    table4: dict = field(default_factory=dict)         # sensor -> parameter -> (recovered, true) 3-vectors
    claims: list = field(default_factory=list)         # (statement, holds, numbers)


TESTS = {"rotation": rotation_test, "acceleration": acceleration_test}
BROAD_GROUPS = {"rotation": ("02_", "05_", "07_"), "acceleration": ("10_", "14_", "15_")}


def _sim(test: str, device: str, seed: int, rate: float):
    """A test on a device after calibration (as the paper's Tables 2 and 3)."""
    return measure(TESTS[test](rate, seed=seed), CALIBRATED[device], seed=seed + 100, rate=rate)


def run(quick: bool = False, broad_dir: Optional[str] = None, rate: float = 150.0,
        progress: Optional[Callable[[str], None]] = None) -> Reproduction:
    """Compute the experiments. ``quick``: one seed and three bias levels (0, 3.5, 7 °/s);
    else five seeds and 0 … 7 °/s in steps of 1. ``broad_dir``: also on BROAD trials."""
    tick = progress or (lambda msg: None)
    rep = Reproduction(quick=quick)
    meth = methods()
    seeds = [0] if quick else [0, 1, 2, 3, 4]
    rep.bias_levels = [0.0, 3.5, 7.0] if quick else [float(b) for b in range(8)]

    # 1-2: rotation and acceleration tests, both devices (Tables 2 and 3, Figures 4 and 6)
    for test in TESTS:
        rep.tables[test] = {}
        rep.errors[test] = {}
        for dev in DEVICES:
            acc_err = {m: [] for m in meth}
            for seed in seeds:
                s = _sim(test, dev, seed, rate)
                for m, f in meth.items():
                    acc_err[m].append(euler_errors(f(s.gyr, s.acc, s.t), s.quat, s.movement))
            rep.tables[test][dev] = {m: rmse3(np.vstack(v)) for m, v in acc_err.items()}
            rep.errors[test][dev] = {m: v[0] for m, v in acc_err.items()}
            tick(f"{test} test, device {dev}")

    # 3: bias tolerance (Figures 8 and 9), device A (calibrated), cold start every run
    rep.bias_sweep["simulation"] = {}
    for test in TESTS:
        s0 = _sim(test, "A", 0, rate)
        out = {m: np.empty((len(rep.bias_levels), 3)) for m in meth}
        for i, b in enumerate(rep.bias_levels):
            s = s0.with_gyr_bias(math.radians(b))
            for m, f in meth.items():
                out[m][i] = rmse3(euler_errors(f(s.gyr, s.acc, s.t), s.quat, s.movement))
        rep.bias_sweep["simulation"][test] = out
        tick(f"bias sweep, {test} test")

    # Figure 10: bias estimates converging in the acceleration test (device B, +2 °/s added)
    s = _sim("acceleration", "B", 0, rate).with_gyr_bias(math.radians(2.0))
    track = {}
    for name, p in (("DCM-IMU", Params.paper()), ("dcmimu default", Params())):
        r = estimate(s.gyr, s.acc, t=s.t, params=p)
        track[name] = (np.degrees(r.bias), np.degrees(r.bias_std))
    rep.bias_track = dict(t=s.t, truth=np.degrees(s.gyr_bias_true), filters=track, movement=s.movement)
    tick("bias convergence")

    # 4: temperature warm-up (Figures 11 and 12), device B, 40 min at 20 Hz
    w = measure(warmup(20.0, duration_s=600.0 if quick else 2400.0), DEVICES["B"], seed=7, rate=20.0)
    k = 501
    temp_s = np.convolve(w.temperature, np.ones(k) / k, mode="same") if w.t.size > k else w.temperature
    valid = slice(k // 2, w.t.size - k // 2) if w.t.size > k else slice(None)
    fits = {}
    dev = DEVICES["B"]
    for kind, data, true_f in (("gyr", w.gyr, w.truth.rate), ("acc", w.acc, w.truth.f_body)):
        slope = np.array([np.polyfit(temp_s[valid], data[valid, i], 1) for i in range(3)])  # (3, 2)
        expect = np.asarray(getattr(dev, f"{kind}_bias_slope")) + np.asarray(getattr(dev, f"{kind}_gain_slope")) * true_f[0]
        fits[kind] = dict(fit=slope, expected_slope=expect)
    rep.warmup = dict(t=w.t, temperature=temp_s, gyr=w.gyr, acc=w.acc, fits=fits, valid=valid)
    tick("temperature warm-up")

    # Table 4: the 24 parameters recovered from simulated calibration recordings of device B
    # (six static poses and a rate table at 15 and 35 °C: strategy (a)), beside the truth
    rep.table4 = table4(DEVICES["B"].replace(gyr_bias_rw=0.0), rate=100.0)
    tick("calibration (Table 4)")

    # the same protocol on BROAD
    if broad_dir is not None:
        trials = load_trials(broad_dir)
        rep.bias_sweep["BROAD"] = {}
        for test, prefixes in BROAD_GROUPS.items():
            group = [t for t in trials if t.name.startswith(prefixes)]
            if not group:
                continue
            rep.broad_trials[test] = [t.name for t in group]
            errs = {m: [] for m in meth}
            sweep = {m: np.empty((len(rep.bias_levels), 3)) for m in meth}
            for i, b in enumerate(rep.bias_levels):
                e_b = {m: [] for m in meth}
                for tr in group:
                    tp = tr.prepared(b)
                    tt = np.arange(len(tp.gyr)) / tp.rate
                    for m, f in meth.items():
                        e = euler_errors(f(tp.gyr, tp.acc, tt), tp.ref, tp.movement)
                        e_b[m].append(e)
                        if b == 0.0:
                            errs[m].append(e)
                for m in meth:
                    sweep[m][i] = rmse3(np.vstack(e_b[m]))
            rep.broad[test] = {m: rmse3(np.vstack(v)) for m, v in errs.items()}
            rep.bias_sweep["BROAD"][test] = sweep
            tick(f"BROAD {test} trials")

    rep.claims = check_claims(rep)
    return rep


def table4(device, rate: float = 100.0, temperatures=(15.0, 35.0)) -> dict:
    """Recover the 24 parameters of ``device`` from simulated six-position and rate-table
    recordings at two temperatures; returns sensor -> parameter -> (recovered, true)."""
    from dcmimu import calibration as C
    from dcmimu.simulate import static_poses, turntable

    cals = []
    for k, T in enumerate(temperatures):
        s = measure(static_poses(rate, temperature_c=T), device, seed=50 + k, rate=rate)
        segs = C.static_segments(s.gyr, s.acc, rate)
        fa = C.six_position(np.array([s.acc[a:b].mean(0) for a, b in segs]), s.g0)
        g = measure(turntable(rate, temperature_c=T), device, seed=60 + k, rate=rate)
        fg = C.gyro_fit(g.gyr, g.truth.rate)
        cals.append((C.SensorCalibration.at(fg.bias, fg.gain), C.SensorCalibration.at(fa.bias, fa.gain)))
    truth = device.calibration_parameters()
    out = {}
    for j, kind in enumerate(("gyr", "acc")):
        sc = C.two_temperatures(cals[0][j], temperatures[0], cals[1][j], temperatures[1])
        out[kind] = {k: (np.asarray(getattr(sc, k)), np.asarray(truth[kind][k]))
                     for k in ("bias_slope", "bias_offset", "gain_slope", "gain_offset")}
    return out


def check_claims(rep: Reproduction) -> list:
    """The qualitative claims of docs/equations.md §1–5, evaluated on the results."""
    out = []
    t2 = rep.tables["rotation"]
    t3 = rep.tables["acceleration"]
    for dev in t3:
        d, mg, mh = (np.mean(t3[dev][m][1:]) for m in ("DCM-IMU", "Madgwick", "Mahony"))
        out.append((f"acceleration test, device {dev}: DCM-IMU's roll/pitch RMSE below Madgwick's and Mahony's",
                    bool(d < mg and d < mh), f"{d:.2f}° vs {mg:.2f}° and {mh:.2f}°"))
    sw = rep.bias_sweep["simulation"]
    levels = np.asarray(rep.bias_levels)
    for test in sw:
        i = int(np.argmax(levels))
        d, mg, mh = (np.mean(sw[test][m][i, 1:]) for m in ("DCM-IMU", "Madgwick", "Mahony"))
        out.append((f"{test} test, +{levels[i]:g} °/s added bias: DCM-IMU's roll/pitch RMSE below the others'",
                    bool(d < mg and d < mh), f"{d:.2f}° vs {mg:.2f}° and {mh:.2f}°"))
        grow = sw[test]["DCM-IMU"][i, 1:].mean() - sw[test]["DCM-IMU"][0, 1:].mean()
        grow_m = sw[test]["Madgwick"][i, 1:].mean() - sw[test]["Madgwick"][0, 1:].mean()
        out.append((f"{test} test: DCM-IMU's roll/pitch RMSE grows less with bias than Madgwick's",
                    bool(grow < grow_m), f"+{grow:.2f}° vs +{grow_m:.2f}° from 0 to {levels[i]:g} °/s"))
    std = rep.bias_track["filters"]["DCM-IMU"][1][:, 2]
    mov = rep.bias_track["movement"]
    z = std[mov]
    out.append(("acceleration test: the standard deviation of the z bias (unobservable) never exceeds its start",
                bool(z.max() <= z[0] * (1 + 1e-9)), f"σ_z from {z[0]:.3f} to {z[-1]:.3f} °/s, max {z.max():.3f}"))
    for dev in t2:
        d = np.mean(t2[dev]["DCM-IMU"][1:])
        mg = np.mean(t2[dev]["Madgwick"][1:])
        mh = np.mean(t2[dev]["Mahony"][1:])
        out.append((f"rotation test, device {dev}, calibrated, no added bias: the three filters' roll/pitch RMSE "
                    "within a factor 3", bool(max(d, mg, mh) < 3 * min(d, mg, mh)),
                    f"{d:.2f}°, {mg:.2f}°, {mh:.2f}°"))
    return out


# ----------------------------------------------------------------------------- report

def _md_table(rows: list[list[str]], head: list[str]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _fmt3(v) -> str:
    return " / ".join(f"{x:.2f}" for x in v)


def write_report(rep: Reproduction, out_dir: str | pathlib.Path) -> pathlib.Path:
    """Figures (PNG) and ``report.md`` into ``out_dir``; returns the report's path."""
    from dcmimu.experiments import plots

    d = pathlib.Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    figs = plots.reproduction_figures(rep, d)
    L = ["# DCM-IMU: the paper's experiments, reproduced", "",
         "Hyyti & Visala (2015), §4, with the protocol of docs/equations.md §8: simulated devices A (industrial, "
         "like the paper's MicroStrain Inertia-Link) and B (hobby board, like its SparkFun 6DOF), "
         "and the real BROAD recordings. The simulated devices are calibrated at 25 °C (`dcmimu.simulate.CALIBRATED`: "
         "small residual bias and gain errors, noise, bias random walk and quantisation remain), as the paper's "
         "were. Errors: yaw unwrapped and its initial offset removed, RMSE "
         f"in degrees. Mode: {'quick (one seed)' if rep.quick else 'full (five seeds per device)'}. "
         "`DCM-IMU` is `Params.paper()`, `dcmimu default` is `Params()`.", ""]
    for test, paper, title in (("rotation", PAPER_TABLE2, "Table 2 analogue: rotation test"),
                               ("acceleration", PAPER_TABLE3, "Table 3 analogue: acceleration test")):
        L += [f"## {title}", "", "RMSE yaw / pitch / roll (deg); the paper's value beside ours.", ""]
        rows = []
        for dev, per in rep.tables[test].items():
            for m, v in per.items():
                pv = paper[dev].get(m)
                rows.append([dev, m, _fmt3(v), _fmt3(pv) if pv else "—"])
        L += [_md_table(rows, ["device", "method", "ours", "paper"]), "", f"![{test}]({figs[test]})", ""]
    if rep.broad:
        L += ["## The same on BROAD", "",
              "Rotation trials as the rotation test, translation trials as the acceleration test "
              "(BROAD: Laidig et al., Data 6(7), 2021, CC BY 4.0). RMSE yaw / pitch / roll (deg).", ""]
        rows = [[test + " (" + ", ".join(n[:2] for n in rep.broad_trials[test]) + ")", m, _fmt3(v)]
                for test, per in rep.broad.items() for m, v in per.items()]
        L += [_md_table(rows, ["trials", "method", "RMSE"]), ""]
    L += ["## Bias tolerance (Figures 8 and 9)", "",
          "The same constant bias added to every gyro axis, cold start each run; mean of the pitch and "
          "roll RMSE against the added bias.", "", f"![bias]({figs['bias']})", ""]
    L += ["## Bias estimates converging (Figure 10)", "",
          "Acceleration test, device B, +2 °/s added: estimates ±1σ against the bias the simulation "
          "added. The z axis (about gravity) is unobservable while the sensor only translates with z "
          "up: it converges slowly and its σ does not grow.", "", f"![bias track]({figs['track']})", ""]
    w = rep.warmup
    L += ["## Temperature (Figures 11 and 12)", "",
          "Device B static while warming up; readings against the smoothed temperature (501-sample moving "
          "average) with fitted lines. Fitted slope of each reading against what the device model implies "
          "(bias slope + gain slope · true value):", ""]
    rows = []
    for kind, unit in (("gyr", "rad/s/°C"), ("acc", "m/s²/°C")):
        for i, ax in enumerate("xyz"):
            rows.append([f"{kind} {ax}", f"{w['fits'][kind]['fit'][i, 0]:.3e}",
                         f"{w['fits'][kind]['expected_slope'][i]:.3e}", unit])
    L += [_md_table(rows, ["reading", "fitted slope", "model slope", "unit"]), "",
          f"![warm-up]({figs['warmup']})", "",
          ""]
    L += ["## Table 4 analogue: the 24 calibration parameters", "",
          "Device B (random walk off), recovered with `dcmimu.calibration` from simulated six-position and "
          "rate-table recordings at 15 and 35 °C (strategy (a)), beside the simulated truth. Gyroscope biases "
          "in °/s and °/s/°C, accelerometer biases in m/s² and m/s²/°C, gains dimensionless and 1/°C.", ""]
    rows = []
    for kind, per in rep.table4.items():
        scale = 180.0 / math.pi if kind == "gyr" else 1.0
        for name, (got, true) in per.items():
            sc = scale if name.startswith("bias") else 1.0
            rows.append([kind, name, ", ".join(f"{v * sc:.5g}" for v in got), ", ".join(f"{v * sc:.5g}" for v in true)])
    L += [_md_table(rows, ["sensor", "parameter", "recovered (x, y, z)", "truth (x, y, z)"]), ""]
    L += ["## The paper's claims, checked", ""]
    L += [f"- {'✔' if ok else '✘'} {text}: {num}" for text, ok, num in rep.claims]
    L += ["", "Regenerate: `dcmimu reproduce --out DIR" + (" --quick" if rep.quick else "") + "`.", ""]
    path = d / "report.md"
    path.write_text("\n".join(L), encoding="utf-8")
    return path
