"""Benchmark on recordings with any reference: files (BROAD, ROS bags, ULogs, CSVs) and
simulated platforms.

A :class:`Case` is one recording with a reference orientation (and, when simulated, the
true gyroscope bias). Every estimator gives an orientation and, if it has one, a bias
estimate (:class:`Output`). :func:`score` measures, per case and estimator:

- **inclination** RMSE (deg): the angle between the estimated and the reference vertical;
- **yaw change** RMSE (deg): the heading error after removing the heading offset at the first
  evaluated sample, i.e. the error of the yaw *change* since then (6-axis filters have no
  absolute heading);
- **yaw drift** (deg/min): the slope of the least-squares line through the signed heading
  error, unwrapped (so a drift that has wrapped past ±180° keeps counting). Where the
  heading error wraps, the yaw-change RMSE saturates near 104° (180°/√3, an error spread
  evenly over the circle) and stops telling filters apart; the drift rate does not;
- the largest |bias| per axis (deg/s) and when it happened (s);
- with a known true bias (simulation): the largest bias error after the first 10 s of motion,
  and the largest beyond the true offset's own size (|b̂ − b| − |b|), both deg/s.

Errors are evaluated over the case's mask (BROAD's movement phase, the whole recording
otherwise), where both orientations are finite.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence, Union

import numpy as np

from dcmimu.errors import InputError
from dcmimu.experiments.metrics import error_angles
from dcmimu.filter import estimate
from dcmimu.params import Params


@dataclass(frozen=True)
class Case:
    """One recording with a reference.

    Attributes
    ----------
    name : str
    gyr, acc : (N, 3) ndarray
        rad/s and m/s², sensor frame (FLU, +g up at rest).
    t : (N,) ndarray
        Timestamps, s.
    ref : (N, 4) ndarray
        Reference orientation (w, x, y, z), sensor → navigation (z up); NaN rows where unknown.
    mask : (N,) bool ndarray
        Samples to evaluate.
    bias_true : (N, 3) ndarray or None
        The true gyroscope bias, rad/s (simulations).
    motion_start_s : float
        Time of the first moving sample after t[0], s (the bias-error clock starts 10 s later).
    """

    name: str
    gyr: np.ndarray
    acc: np.ndarray
    t: np.ndarray
    ref: np.ndarray
    mask: np.ndarray
    bias_true: Optional[np.ndarray] = None
    motion_start_s: float = 0.0

    @property
    def rate(self) -> float:
        """The median sampling rate, Hz (for estimators that take a constant period)."""
        return float(1.0 / np.median(np.diff(self.t)))


@dataclass(frozen=True)
class Output:
    """An estimator's result: orientation (N, 4; w x y z) and bias (N, 3, rad/s) or None."""

    quat: np.ndarray
    bias: Optional[np.ndarray] = None


Estimator = Callable[[Case], Output]


@dataclass(frozen=True)
class Score:
    """The measures of one estimator on one case (degrees, deg/s, seconds); NaN when not
    applicable (no bias estimate, no true bias)."""

    inclination: float
    yaw_change: float
    bias_max: tuple[float, float, float]
    bias_max_t: tuple[float, float, float]
    bias_error: float = math.nan
    bias_excess: float = math.nan
    n: int = 0
    yaw_drift: float = math.nan


def case_from_file(path: str | pathlib.Path, *, topic: Optional[str] = None) -> Case:
    """A :class:`Case` from any file :func:`dcmimu.io.read` reads that carries a reference
    orientation: BROAD HDF5/MAT (``opt_quat``, movement phase), ROS bags (the Imu messages'
    orientation), ULogs (``vehicle_attitude``) or CSVs with ref_qw, ref_qx, ref_qy, ref_qz
    (and, from a simulation, the true bias true_bias_x..z: the bias-error columns)."""
    from dcmimu.io import read

    p = pathlib.Path(path)
    rec = read(p, topic=topic)
    if rec.ref_quat is None or not np.isfinite(rec.ref_quat).all(axis=1).any():
        raise InputError(f"{p}: no reference orientation in this file (BROAD opt_quat, the ROS Imu orientation, "
                         "ULog vehicle_attitude, or CSV columns ref_qw, ref_qx, ref_qy, ref_qz)")
    n = len(rec)
    t = rec.t if rec.t is not None else np.arange(n) / float(rec.rate)
    mask = rec.movement if rec.movement is not None else np.ones(n, dtype=bool)
    start = float(t[int(np.argmax(mask))] - t[0]) if mask.any() else 0.0
    return Case(p.name, np.ascontiguousarray(rec.gyr), np.ascontiguousarray(rec.acc), np.asarray(t, dtype=float),
                rec.ref_quat, mask, rec.gyr_bias_true, start)


def case_from_simulation(name: str, sim) -> Case:
    """A :class:`Case` from a :class:`dcmimu.simulate.Simulation` (truth as the reference)."""
    mov = np.asarray(sim.movement, dtype=bool)
    start = float(sim.t[int(np.argmax(mov))] - sim.t[0]) if mov.any() else 0.0
    return Case(name, np.ascontiguousarray(sim.gyr), np.ascontiguousarray(sim.acc), np.asarray(sim.t, dtype=float),
                sim.quat, mov, np.asarray(sim.gyr_bias_true, dtype=float), start)


def load_cases(paths: Sequence[str | pathlib.Path], *, topic: Optional[str] = None) -> list[Case]:
    """Cases from files and directories (every readable file with a reference in a
    directory, not recursing; a ROS 2 bag folder counts as a file)."""
    from dcmimu.io.rosbag import is_rosbag

    files: list[pathlib.Path] = []
    for p in map(pathlib.Path, paths):
        if not p.exists():
            raise InputError(f"{p}: no such file or directory")
        if p.is_dir() and not is_rosbag(p):
            kids = sorted(q for q in p.iterdir() if q.suffix.lower() in SUFFIXES or (q.is_dir() and is_rosbag(q)))
            if not kids:
                raise InputError(f"{p}: no recordings ({', '.join(SUFFIXES)}) in this directory")
            files += kids
        else:
            files.append(p)
    return [case_from_file(f, topic=topic) for f in files]


SUFFIXES = (".hdf5", ".h5", ".mat", ".bag", ".ulg", ".csv", ".mcap", ".db3")


# ---- estimators -------------------------------------------------------------------------

def dcmimu_estimator(params: Params, smooth: Union[bool, str] = False) -> Estimator:
    """:func:`dcmimu.estimate` with ``params`` on the case's own timestamps."""
    def run(c: Case) -> Output:
        r = estimate(c.gyr, c.acc, t=c.t, params=params, smooth=smooth)
        return Output(r.quat, r.bias)
    return run


def vqf_run(gyr: np.ndarray, acc: np.ndarray, rate: float, offline: bool = False, params: Optional[dict] = None) -> dict:
    """VQF's outputs (``quat6D``, ``bias``, ...) for a recording at a constant rate (Hz)."""
    import vqf

    g = np.ascontiguousarray(gyr, dtype=np.float64)
    a = np.ascontiguousarray(acc, dtype=np.float64)
    if offline:
        return vqf.offlineVQF(g, a, None, 1.0 / rate, params or None)
    return vqf.VQF(1.0 / rate, **(params or {})).updateBatch(g, a)


def imufusion_run(gyr: np.ndarray, acc: np.ndarray, rate: float) -> np.ndarray:
    """imufusion's AHRS quaternions (w, x, y, z) for a recording at a constant rate (Hz)."""
    import imufusion

    ahrs = imufusion.Ahrs()
    ahrs.set_sample_period(1.0 / rate)
    q = np.empty((gyr.shape[0], 4))
    gd = np.ascontiguousarray(np.degrees(gyr))
    ag = np.ascontiguousarray(acc / 9.80665)
    for k in range(gd.shape[0]):
        ahrs.update_no_magnetometer(gd[k], ag[k])
        q[k] = ahrs.get_quaternion()
    return q


def _installed(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _vqf(offline: bool) -> Optional[Estimator]:
    if not _installed("vqf"):
        return None

    def run(c: Case) -> Output:
        out = vqf_run(c.gyr, c.acc, c.rate, offline)
        return Output(out["quat6D"], out.get("bias"))
    return run


def _imufusion() -> Optional[Estimator]:
    if not _installed("imufusion"):
        return None
    return lambda c: Output(imufusion_run(c.gyr, c.acc, c.rate))


ESTIMATORS: dict[str, Callable[[], Optional[Estimator]]] = {
    "dcmimu": lambda: dcmimu_estimator(Params()),
    "dcmimu-smooth": lambda: dcmimu_estimator(Params(), smooth=True),
    "dcmimu-smooth-rts": lambda: dcmimu_estimator(Params(), smooth="rts"),
    "dcmimu-paper": lambda: dcmimu_estimator(Params.paper()),
    "vqf": lambda: _vqf(False),
    "vqf-offline": lambda: _vqf(True),
    "imufusion": _imufusion,
}
DEFAULT_ESTIMATORS = ("dcmimu", "dcmimu-smooth", "dcmimu-paper", "vqf", "imufusion")


def pick(table: dict, names: Optional[Sequence[str]], default: Sequence[str]) -> dict:
    """The estimators ``names`` (or ``default``) built from ``table`` (name -> factory); an
    unknown name raises, a factory that returns None (peer not installed) is left out."""
    wanted = list(names) if names else list(default)
    unknown = [n for n in wanted if n not in table]
    if unknown:
        raise InputError(f"unknown estimator(s) {', '.join(unknown)}; choose from {', '.join(table)}")
    built = {n: table[n]() for n in wanted}
    return {n: e for n, e in built.items() if e is not None}


def estimators(names: Optional[Sequence[str]] = None) -> dict[str, Estimator]:
    """Estimators by name (:data:`ESTIMATORS`); unknown names raise, peers that are not
    installed are left out."""
    return pick(ESTIMATORS, names, DEFAULT_ESTIMATORS)


# ---- measures ---------------------------------------------------------------------------

def score(case: Case, out: Output) -> Score:
    """The measures of ``out`` on ``case`` (see the module docstring)."""
    e = error_angles(out.quat, case.ref, case.mask, remove_heading="first")
    incl = float(np.degrees(np.sqrt(np.mean(e["inclination"] ** 2))))
    yaw = float(np.degrees(np.sqrt(np.mean(e["heading"] ** 2))))
    t = case.t - case.t[0]
    te = t[e["index"]]
    drift = math.nan
    if te.size > 1 and te[-1] > te[0]:
        drift = abs(float(np.polyfit(te, np.degrees(e["heading_signed"]), 1)[0])) * 60.0
    if out.bias is None:
        nan3 = (math.nan,) * 3
        return Score(incl, yaw, nan3, nan3, n=int(e["index"].size), yaw_drift=drift)
    b = np.degrees(np.abs(out.bias))
    k = np.argmax(b, axis=0)
    bmax = tuple(float(b[k[i], i]) for i in range(3))
    bt = tuple(float(t[k[i]]) for i in range(3))
    err = exc = math.nan
    if case.bias_true is not None:
        late = t >= case.motion_start_s + 10.0
        if late.any():
            d = np.degrees(np.abs(out.bias - case.bias_true))
            err = float(d[late].max())
            exc = float((d - np.degrees(np.abs(case.bias_true))).max())
    return Score(incl, yaw, bmax, bt, err, exc, int(e["index"].size), drift)


@dataclass
class Table:
    """Scores per case and estimator: ``scores[case][estimator]``."""

    cases: list[str]
    estimators: list[str]
    scores: dict[str, dict[str, Score]] = field(default_factory=dict)

    def rows(self) -> list[dict]:
        """One flat dict per (case, estimator)."""
        out = []
        for c in self.cases:
            for e, s in self.scores[c].items():
                out.append(dict(case=c, estimator=e, inclination_deg=s.inclination, yaw_change_deg=s.yaw_change,
                                yaw_drift_deg_per_min=s.yaw_drift,
                                bias_max_x=s.bias_max[0], bias_max_y=s.bias_max[1], bias_max_z=s.bias_max[2],
                                bias_max_t_x=s.bias_max_t[0], bias_max_t_y=s.bias_max_t[1],
                                bias_max_t_z=s.bias_max_t[2], bias_error_after_10s=s.bias_error,
                                bias_excess=s.bias_excess, n=s.n))
        return out


def evaluate(cases: Sequence[Case], ests: dict[str, Estimator],
             progress: Optional[Callable[[str, str], None]] = None,
             keep: Optional[dict] = None) -> Table:
    """Run every estimator on every case. ``keep``, if given, receives the outputs
    (``keep[case][estimator] = Output``) for plots."""
    tab = Table([c.name for c in cases], list(ests))
    for c in cases:
        tab.scores[c.name] = {}
        for name, est in ests.items():
            o = est(c)
            tab.scores[c.name][name] = score(c, o)
            if keep is not None:
                keep.setdefault(c.name, {})[name] = o
            if progress is not None:
                progress(c.name, name)
    return tab


def _fmt(v: float, spec: str) -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def format_table(tab: Table) -> str:
    """Plain text: per case, one line per estimator (the case column as wide as the longest
    name, at least 34 and at most 60 characters)."""
    w = min(60, max([34] + [len(c) + 1 for c in tab.cases]))
    lines = ["inclination and yaw-change RMSE (deg); yaw drift (deg/min); largest |bias| per axis (deg/s) "
             "and when (s); bias error after 10 s of motion and beyond the true offset (deg/s, simulations)",
             f"{'case':<{w}}{'estimator':<15}{'incl':>7}{'yaw chg':>9}{'drift':>8}   {'max |b| x, y, z (at s)':<40}"
             f"{'b err':>7}{'excess':>8}"]
    for c in tab.cases:
        for e, s in tab.scores[c].items():
            bm = ", ".join(f"{_fmt(b, '.2f')} ({_fmt(t, '.0f')})" for b, t in zip(s.bias_max, s.bias_max_t))
            lines.append(f"{c[:w - 1]:<{w}}{e:<15}{_fmt(s.inclination, '.2f'):>7}{_fmt(s.yaw_change, '.2f'):>9}"
                         f"{_fmt(s.yaw_drift, '.1f'):>8}   "
                         f"{bm:<40}{_fmt(s.bias_error, '.2f'):>7}{_fmt(s.bias_excess, '.2f'):>8}")
    return "\n".join(lines)


def write_rows(out_dir: str | pathlib.Path, stem: str, rows: list[dict], **meta) -> list[pathlib.Path]:
    """``stem.csv`` (the rows) and ``stem.json`` (``meta`` and the rows; NaN as null) in ``out_dir``."""
    d = pathlib.Path(out_dir)
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: exists and is not a directory")
    d.mkdir(parents=True, exist_ok=True)
    p_csv = d / f"{stem}.csv"
    with p_csv.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    p_json = d / f"{stem}.json"
    clean = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()} for r in rows]
    p_json.write_text(json.dumps(dict(meta, rows=clean), indent=1))
    return [p_csv, p_json]


def save(tab: Table, out_dir: str | pathlib.Path, stem: str = "recordings") -> list[pathlib.Path]:
    """``stem.csv`` and ``stem.json`` in ``out_dir``."""
    return write_rows(out_dir, stem, tab.rows(),
                      units=dict(inclination_deg="deg", yaw_change_deg="deg", yaw_drift_deg_per_min="deg/min",
                                 bias="deg/s", t="s"))


def plot_case(case: Case, outputs: dict[str, Output], path: str | pathlib.Path) -> None:
    """Yaw change against the reference, and each estimator's bias, over time."""
    from dcmimu.experiments.plots import _plt
    from dcmimu.orientation import quat_conj, quat_mul

    plt = _plt()
    t = case.t - case.t[0]
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)

    def yaw_change(q):
        ok = np.isfinite(q).all(1) & np.isfinite(case.ref).all(1) & case.mask
        k0 = int(np.argmax(ok))
        # heading of q relative to its value at k0, about the navigation z axis
        d = quat_mul(q, quat_conj(q[k0]))
        return np.degrees(np.unwrap(2 * np.arctan2(d[:, 3], d[:, 0]))), ok

    yr, ok = yaw_change(case.ref)
    ax[0].plot(t[ok], yr[ok], color="k", lw=1.2, label="reference")
    for name, o in outputs.items():
        y, _ = yaw_change(o.quat)
        ax[0].plot(t, y, lw=0.9, label=name)
    ax[0].set_ylabel("yaw change, deg")
    ax[0].legend(fontsize=8, ncol=3)
    ax[0].set_title(case.name)
    for name, o in outputs.items():
        if o.bias is not None:
            ln = ax[1].plot(t, np.degrees(o.bias[:, 0]), lw=0.8, label=f"{name} x, y, z")
            ax[1].plot(t, np.degrees(o.bias[:, 1]), lw=0.8, ls="--", color=ln[0].get_color())
            ax[1].plot(t, np.degrees(o.bias[:, 2]), lw=0.8, ls=":", color=ln[0].get_color())
    if case.bias_true is not None:
        ax[1].plot(t, np.degrees(case.bias_true), color="k", lw=0.8)
    ax[1].set_ylabel("gyro bias, deg/s (x solid, y dashed, z dotted)")
    ax[1].set_xlabel("time, s")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def platform_cases(platforms: Sequence[str], rates: Sequence[float], grades: Sequence[str],
                   seeds: Sequence[int] = (0,), start_s: float = 0.0,
                   vibration_scale: float = 1.0) -> list[Case]:
    """Simulated cases (:func:`dcmimu.simulate.platforms.platform_recording`), named
    ``platform-grade-rateHz-sSEED``; with ``start_s`` > 0 logged from that time on, named
    ``...-sSEED-fromSTARTs``; with ``vibration_scale`` other than 1, ``...-vibSCALE``."""
    from dcmimu.simulate.platforms import platform_recording

    out = []
    tail = f"-from{start_s:g}s" if start_s else ""
    tail += f"-vib{vibration_scale:g}" if vibration_scale != 1.0 else ""
    for pl in platforms:
        for g in grades:
            for r in rates:
                for s in seeds:
                    sim = platform_recording(pl, float(r), g, seed=int(s), start_s=float(start_s),
                                             vibration_scale=float(vibration_scale))
                    out.append(case_from_simulation(f"{pl}-{g}-{r:g}Hz-s{s}{tail}", sim))
    return out
