"""Write tests/data/golden.npz: the filter's outputs frozen, for behaviour-preserving refactors.

Run this only when a change is meant to alter the filter's numbers, and say so in the
commit message; ``tests/test_golden.py`` compares every run against this file to 1e-12.

Three recordings:

- ``excerpt``: the shipped BROAD excerpt (55 s, 286 Hz, real sensor);
- ``sim``: a simulated one made here and stored whole, so that a later change of the
  simulator cannot move it (a rerun takes the stored inputs of every simulated case from the
  existing snapshot; delete it to make them anew): rest, mixed motion with a gyroscope bias, a rest, the same motion
  played backwards, jittered sample periods, a few missing gyroscope and accelerometer
  samples. It passes through every stage of the default filter (rest detection, motion
  resuming with the motion-bias memory, the coupled low-pass, the scale states);
- ``veh``: a simulated ground vehicle (40 s at 50 Hz, industrial part, stored whole) driving
  from its first sample through sustained turns: the bias hold and the sustained-acceleration
  variance at work.

For each case the snapshot holds every ``STRIDE``-th row of every output (a wrong number
anywhere propagates into the rows that follow), every ``COV_STRIDE``-th covariance and the
final kernel state of the streaming filter (the 9-state covariance included).

The heading filter (with a magnetometer) on the excerpt's real magnetometer and on a
simulated handheld recording at 50 Hz (stored whole) with a magnet passed, a magnet attached
for a while and a gap in the magnetometer: online, smoothed and streamed.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "data" / "golden.npz"
STRIDE = 25
COV_STRIDE = 100
FIELDS = ("quat", "roll", "pitch", "yaw", "bias", "bias_std", "acc_ng", "dcm", "status")


def sim_recording() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gyr, acc, dt of the simulated golden recording (about 56 s at 100 Hz)."""
    from dcmimu.simulate import simulate

    rate = 100.0
    bias = np.radians([1.5, -0.8, 2.0])
    sim = simulate(25.0, rate, motion="mixed", seed=7, rest_s=4.0, gyr_bias=bias, jitter=0.2,
                   max_rate_deg_s=120.0, max_acc=3.0)
    g1, a1 = sim.gyr, sim.acc
    dt1 = np.diff(sim.t, prepend=sim.t[0] - 1.0 / rate)
    rng = np.random.default_rng(11)
    n_rest = int(6.0 * rate)
    g2 = bias + 0.002 * rng.standard_normal((n_rest, 3))
    a2 = sim.truth.f_body[-1] + 0.03 * rng.standard_normal((n_rest, 3))
    dt2 = np.full(n_rest, 1.0 / rate)
    # the motion backwards: the rate changes sign, the specific force does not
    g3 = -(g1[::-1] - bias) + bias
    a3 = a1[::-1].copy()
    dt3 = dt1[::-1].copy()
    gyr = np.concatenate([g1, g2, g3])
    acc = np.concatenate([a1, a2, a3])
    dt = np.concatenate([dt1, dt2, dt3])
    gyr[[900, 3001, 3002]] = np.nan
    acc[[1200, 4000]] = np.nan
    return gyr, acc, dt


def vehicle_recording() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gyr, acc, dt of the simulated vehicle (40 s at 50 Hz)."""
    from dcmimu.simulate import platform_recording

    sim = platform_recording("vehicle", 50.0, "industrial", seed=5, duration_s=40.0)
    return sim.gyr, sim.acc, sim.dt


def excerpt_recording() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from dcmimu.experiments.demo import load_sample

    rec = load_sample()
    h = np.diff(rec.t, prepend=rec.t[0] - 1.0 / rec.rate) if rec.t is not None else np.full(len(rec), 1.0 / rec.rate)
    return rec.gyr, rec.acc, h


def heading_sim_recording() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """gyr, acc, dt, mag of the simulated heading recording (80 s at 50 Hz)."""
    from dcmimu.simulate import platform_recording
    from dcmimu.simulate.magnetic import AttachedMagnet, StationaryMagnet, measure_mag

    sim = platform_recording("handheld", 50.0, "consumer", seed=3, duration_s=80.0)
    mag = measure_mag(sim.truth, disturbances=[StationaryMagnet(15.0, 20.0), AttachedMagnet(45.0, 60.0)],
                      every=2, seed=4).mag
    mag[(sim.t > 65) & (sim.t < 70)] = np.nan
    return sim.gyr, sim.acc, sim.dt, mag


def compute_heading(gyr, acc, dt, mag) -> dict[str, np.ndarray]:
    """The heading filter's snapshot arrays on one recording (keys ``case/field``)."""
    import warnings

    from dcmimu.filter import DCMIMU, estimate

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, smooth in (("mag", False), ("mag_smooth", True)):
            res = estimate(gyr, acc, dt=dt, mag=mag, smooth=smooth)
            for f in ("quat", "yaw", "heading_std", "mag_status"):
                out[f"{name}/{f}"] = np.asarray(getattr(res, f))[::STRIDE]
    f = DCMIMU()
    for k in range(gyr.shape[0]):
        m = mag[k]
        f.update(gyr[k], acc[k], dt[k], None if np.isnan(m[0]) else m)
    from dcmimu._kernels.heading import J_SCR

    out["mag/final_heading_state"] = f.get_state().heading[:J_SCR]  # the filter's state, not its scratch
    out["mag/final_quat"] = f.quat
    return out


def cases() -> dict:
    """name -> (Params, smooth: False, True or a smoother method)."""
    from dcmimu.params import Params

    return {
        "default": (Params(), False),
        "default6": (Params().replace(gyr_scale=None), False),
        "paper": (Params.paper(), False),
        "cpp": (Params.cpp(), False),
        "smooth": (Params(), True),
        "smooth6": (Params().replace(gyr_scale=None), True),
        "smooth_rts": (Params(), "rts"),
        "smooth6_rts": (Params().replace(gyr_scale=None), "rts"),
    }


def compute(gyr: np.ndarray, acc: np.ndarray, dt: np.ndarray) -> dict[str, np.ndarray]:
    """The snapshot arrays of every case on one recording (keys ``case/field``)."""
    import warnings

    from dcmimu.filter import DCMIMU, _full_cov, estimate

    out = {}
    for name, (params, smooth) in cases().items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = estimate(gyr, acc, dt=dt, params=params, smooth=smooth, cov=True)
        for f in FIELDS:
            out[f"{name}/{f}"] = np.asarray(getattr(res, f))[::STRIDE]
        out[f"{name}/cov"] = res.cov[::COV_STRIDE, :6, :6]
        if res.gyr_scale is not None:
            out[f"{name}/gyr_scale"] = res.gyr_scale
        if not smooth:
            f = DCMIMU(params)
            for k in range(gyr.shape[0]):
                f.update(gyr[k], acc[k], dt[k])
            st = f.get_state()
            out[f"{name}/final_x"] = st.x[:6]
            out[f"{name}/final_P"] = st.P[:6, :6]
            out[f"{name}/final_yaw"] = np.array(st.yaw)
            if f.gyr_scale is not None:
                out[f"{name}/final_gyr_scale"] = f.gyr_scale
                out[f"{name}/final_P9"] = _full_cov(f._st, f._cfg)
    return out


def _stored(case: str, fields: tuple[str, ...], make) -> tuple[np.ndarray, ...]:
    """The inputs of a simulated case as the existing snapshot stores them (so that a change of
    the simulator cannot move the snapshot), else made by ``make``."""
    if OUT.exists():
        with np.load(OUT) as old:
            if all(f"{case}/{f}" in old.files for f in fields):
                return tuple(old[f"{case}/{f}"] for f in fields)
    return make()


def snapshot() -> dict[str, np.ndarray]:
    gs, as_, ds = _stored("sim_in", ("gyr", "acc", "dt"), sim_recording)
    ge, ae, de = excerpt_recording()
    gv, av, dv = _stored("veh_in", ("gyr", "acc", "dt"), vehicle_recording)
    snap = {"sim_in/gyr": gs, "sim_in/acc": as_, "sim_in/dt": ds, "veh_in/gyr": gv, "veh_in/acc": av, "veh_in/dt": dv}
    for rec, (g, a, d) in (("sim", (gs, as_, ds)), ("excerpt", (ge, ae, de)), ("veh", (gv, av, dv))):
        for k, v in compute(g, a, d).items():
            snap[f"{rec}/{k}"] = v
    gh, ah, dh, mh = _stored("hsim_in", ("gyr", "acc", "dt", "mag"), heading_sim_recording)
    snap.update({"hsim_in/gyr": gh, "hsim_in/acc": ah, "hsim_in/dt": dh, "hsim_in/mag": mh})
    for rec, data in (("hsim", (gh, ah, dh, mh)), ("hexcerpt", excerpt_recording() + (excerpt_mag(),))):
        for k, v in compute_heading(*data).items():
            snap[f"{rec}/{k}"] = v
    return snap


def excerpt_mag() -> np.ndarray:
    from dcmimu.experiments.demo import load_sample

    return load_sample().mag


def main() -> int:
    sys.path.insert(0, str(ROOT / "src"))
    snap = snapshot()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **snap)
    print(f"wrote {OUT.relative_to(ROOT)}: {len(snap)} arrays, {OUT.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
