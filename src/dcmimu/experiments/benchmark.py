"""Benchmark estimators on BROAD-style recordings with an optical reference.

An *estimator* is a function ``(gyr, acc, rate) -> quat`` (N×4, w x y z, sensor →
navigation, z up). :func:`estimators` lists dcmimu's presets and, when their packages are
installed, the peers (vqf online/offline, imufusion) and the paper's baselines.
:func:`run_benchmark` evaluates them per trial with BROAD's error definitions
(:mod:`dcmimu.experiments.metrics`): errors over the movement phase, heading after
removing the constant offset at the first evaluated sample.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence, Union

import numpy as np

from dcmimu.errors import InputError
from dcmimu.experiments.metrics import Errors, rmse
from dcmimu.filter import estimate
from dcmimu.io import read
from dcmimu.params import Params

Estimator = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


@dataclass(frozen=True)
class Trial:
    """One recording with a reference: name, rate (Hz), gyr/acc (SI), ref quaternion, movement
    mask, and the magnetometer (µT) when the file has one."""

    name: str
    rate: float
    gyr: np.ndarray
    acc: np.ndarray
    ref: np.ndarray
    movement: np.ndarray
    mag: Optional[np.ndarray] = None

    def decimated(self, k: int) -> "Trial":
        """The same motion at 1/k of the rate: the last of every k samples, with the gyroscope
        averaged over the k it stands for (the interval since the sample before, over which
        the filter integrates it; the rotation stays), the accelerometer, magnetometer,
        reference and movement mask taken at that last sample."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InputError(f"decimation factor must be a whole number >= 1, got {k!r}")
        if k == 1:
            return self
        n = (len(self.gyr) // k) * k
        if n < 2 * k:
            raise InputError(f"{self.name}: {len(self.gyr)} samples are too few to keep every {k}th")
        g = np.ascontiguousarray(self.gyr[:n].reshape(-1, k, 3).mean(1))
        last = slice(k - 1, n, k)
        return Trial(self.name, self.rate / k, g, np.ascontiguousarray(self.acc[last]), self.ref[last],
                     self.movement[last], None if self.mag is None else np.ascontiguousarray(self.mag[last]))

    def prepared(self, bias_deg_s: float = 0.0, from_motion: bool = False, before_s: float = 0.0) -> "Trial":
        """The trial with a constant gyro bias added to every axis and/or cut to start moving
        (``from_motion``), or ``before_s`` seconds before its first moving sample."""
        s = max(0, int(np.argmax(self.movement)) - int(round(before_s * self.rate))) if from_motion else 0
        gyr = self.gyr[s:] + math.radians(bias_deg_s) if bias_deg_s else self.gyr[s:]
        return Trial(self.name, self.rate, np.ascontiguousarray(gyr), self.acc[s:], self.ref[s:], self.movement[s:],
                     None if self.mag is None else np.ascontiguousarray(self.mag[s:]))


def load_trials(directory: str | pathlib.Path, names: Optional[Sequence[str]] = None) -> list[Trial]:
    """Every ``*.hdf5`` / ``*.h5`` recording in ``directory`` that has a reference and a rate."""
    d = pathlib.Path(directory)
    if not d.is_dir():
        raise InputError(f"{d}: not a directory")
    files = sorted(p for p in d.iterdir() if p.suffix in (".hdf5", ".h5"))
    if names:
        files = [p for p in files if any(p.stem.startswith(n) for n in names)]
    trials = []
    for p in files:
        rec = read(p)
        if rec.ref_quat is None or rec.rate is None:
            raise InputError(f"{p}: no reference orientation (opt_quat) or sampling_rate; not a BROAD trial")
        mov = rec.movement if rec.movement is not None else np.ones(len(rec), dtype=bool)
        trials.append(Trial(p.stem, float(rec.rate), np.ascontiguousarray(rec.gyr),
                            np.ascontiguousarray(rec.acc), rec.ref_quat, mov, rec.mag))
    if not trials:
        raise InputError(f"{d}: no .hdf5 recordings found")
    return trials


def dcmimu_estimator(params: Params, smooth: Union[bool, str] = False) -> Estimator:
    """An estimator running :func:`dcmimu.estimate` with ``params``."""
    def run(gyr: np.ndarray, acc: np.ndarray, rate: float) -> np.ndarray:
        return estimate(gyr, acc, rate=rate, params=params, smooth=smooth).quat
    return run


def _vqf(online: bool, bias_clip_deg_s: Optional[float] = None) -> Optional[Estimator]:
    from dcmimu.experiments.recordings import _installed, vqf_run

    if not _installed("vqf"):
        return None
    kw = {} if bias_clip_deg_s is None else {"biasClip": float(bias_clip_deg_s)}
    return lambda gyr, acc, rate: vqf_run(gyr, acc, rate, offline=not online, params=kw)["quat6D"]


#: A 9-axis estimator: ``(gyr, acc, mag, rate) -> quat`` (sensor → ENU, absolute heading).
Estimator9 = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]


def estimators9(names: Optional[Sequence[str]] = None) -> dict[str, Estimator9]:
    """9-axis estimators by name (``benchmark broad --9d``): ``dcmimu`` (``Params()`` and the
    heading filter), ``dcmimu-smooth``, and when installed ``vqf`` (9D online), ``vqf-offline``
    (offlineVQF 9D) and ``imufusion`` (its AHRS with the magnetometer)."""
    from dcmimu.experiments.recordings import _installed, pick

    def dcm(smooth):
        return lambda g, a, m, r: estimate(g, a, rate=r, mag=m, smooth=smooth).quat

    def vqf9(online):
        if not _installed("vqf"):
            return None
        import vqf

        def run(g, a, m, r):
            g, a, m = (np.ascontiguousarray(x, dtype=np.float64) for x in (g, a, m))
            m = np.where(np.isfinite(m), m, 0.0)  # VQF skips zero magnetometer samples
            if online:
                return vqf.VQF(1.0 / r).updateBatch(g, a, m)["quat9D"]
            return vqf.offlineVQF(g, a, m, 1.0 / r, None)["quat9D"]
        return run

    def fusion():
        if not _installed("imufusion"):
            return None
        import imufusion

        def run(g, a, m, r):
            ahrs = imufusion.Ahrs()
            ahrs.set_sample_period(1.0 / r)
            q = np.empty((g.shape[0], 4))
            gd, ag = np.ascontiguousarray(np.degrees(g)), np.ascontiguousarray(a / 9.80665)
            mm = np.ascontiguousarray(np.nan_to_num(m))
            for k in range(g.shape[0]):
                ahrs.update(gd[k], ag[k], mm[k])
                q[k] = ahrs.get_quaternion()
            return q  # imufusion's default earth frame is NWU: x north
        return run

    table = {"dcmimu": lambda: dcm(False), "dcmimu-smooth": lambda: dcm(True), "vqf": lambda: vqf9(True),
             "vqf-offline": lambda: vqf9(False), "imufusion": fusion}
    return pick(table, names, list(table))


def _imufusion() -> Optional[Estimator]:
    from dcmimu.experiments.recordings import _installed, imufusion_run

    return imufusion_run if _installed("imufusion") else None


def estimators(names: Optional[Sequence[str]] = None) -> dict[str, Estimator]:
    """Estimators by name; unknown names raise, peers that are not installed are left out.

    Names: ``dcmimu`` (``Params()``), ``dcmimu-smooth``, ``dcmimu-paper``, ``dcmimu-cpp``,
    ``madgwick``, ``mahony``, ``vqf``, ``vqf-clip10`` (biasClip 10 °/s), ``vqf-offline``, ``vqf-offline-clip10``,
    ``imufusion``.
    """
    from dcmimu import baselines

    table: dict[str, Callable[[], Optional[Estimator]]] = {
        "dcmimu": lambda: dcmimu_estimator(Params()),
        "dcmimu-smooth": lambda: dcmimu_estimator(Params(), smooth=True),
        "dcmimu-smooth-rts": lambda: dcmimu_estimator(Params(), smooth="rts"),
        "dcmimu-paper": lambda: dcmimu_estimator(Params.paper()),
        "dcmimu-cpp": lambda: dcmimu_estimator(Params.cpp()),
        "madgwick": lambda: (lambda g, a, r: baselines.madgwick(g, a, rate=r).quat),
        "mahony": lambda: (lambda g, a, r: baselines.mahony(g, a, rate=r).quat),
        "vqf": lambda: _vqf(True),
        "vqf-clip10": lambda: _vqf(True, 10.0),
        "vqf-offline": lambda: _vqf(False),
        "vqf-offline-clip10": lambda: _vqf(False, 10.0),
        "imufusion": lambda: _imufusion(),
    }
    from dcmimu.experiments.recordings import pick

    return pick(table, names, list(table))


@dataclass
class BenchmarkResult:
    """Errors (degrees) per estimator and trial: ``errors[estimator][trial] = Errors``."""

    trials: list[str]
    errors: dict[str, dict[str, Errors]] = field(default_factory=dict)
    bias_deg_s: float = 0.0
    from_motion: bool = False
    nine_d: bool = False
    before_s: float = 0.0

    @property
    def start(self) -> str:
        """Where every run began, in words."""
        if not self.from_motion:
            return "cold start"
        return f"from {self.before_s:g} s before the first moving sample" if self.before_s else "from first moving sample"

    def mean(self, estimator: str, what: str = "inclination") -> float:
        return float(np.mean([getattr(e, what) for e in self.errors[estimator].values()]))

    def rows(self) -> list[dict]:
        """Flat table: one dict per (estimator, trial) plus a "mean" row per estimator."""
        out = []
        for est, per in self.errors.items():
            for trial, e in per.items():
                out.append(dict(estimator=est, trial=trial, inclination=e.inclination, heading=e.heading,
                                total=e.total, bias_deg_s=self.bias_deg_s, from_motion=self.from_motion,
                                before_s=self.before_s))
            out.append(dict(estimator=est, trial="mean", inclination=self.mean(est), heading=self.mean(est, "heading"),
                            total=self.mean(est, "total"), bias_deg_s=self.bias_deg_s, from_motion=self.from_motion,
                            before_s=self.before_s))
        return out


def advance(q: np.ndarray, gyr: np.ndarray, seconds: float) -> np.ndarray:
    """Orientations predicted ``seconds`` ahead with the measured rate: q ⊗ exp(½·ω·s)."""
    if seconds == 0.0:
        return q
    from dcmimu.orientation import quat_from_rotvec, quat_mul

    return quat_mul(q, quat_from_rotvec(np.asarray(gyr, dtype=float) * seconds))


def run_benchmark(trials: Sequence[Trial], ests: dict, bias_deg_s: float = 0.0,
                  from_motion: bool = False, progress: Optional[Callable[[str, str], None]] = None,
                  shift_s: float = 0.0, nine_d: bool = False, before_s: float = 0.0) -> BenchmarkResult:
    """Evaluate every estimator on every trial.

    ``shift_s`` compares every estimator's orientation, predicted that far ahead with the
    gyroscope, against the reference: a correction of the IMU/reference time alignment
    that treats all estimators alike. ``nine_d``: the estimators are 9-axis
    (:func:`estimators9`) and the heading is compared as it is, no offset removed.
    ``before_s`` (with ``from_motion``): every run begins that many seconds before the
    trial's first moving sample (a log begun shortly before the motion).
    """
    if not (math.isfinite(before_s) and before_s >= 0.0):
        raise InputError(f"before_s must be a finite number of seconds >= 0, got {before_s!r}")
    res = BenchmarkResult([t.name for t in trials], bias_deg_s=bias_deg_s, from_motion=from_motion, nine_d=nine_d,
                          before_s=before_s if from_motion else 0.0)
    for t in trials:
        if nine_d and t.mag is None:
            raise InputError(f"{t.name}: no magnetometer (imu_mag) for a 9-axis benchmark")
        tp = t.prepared(bias_deg_s, from_motion, before_s)
        for name, est in ests.items():
            q = est(tp.gyr, tp.acc, tp.mag, tp.rate) if nine_d else est(tp.gyr, tp.acc, tp.rate)
            if nine_d and name == "imufusion":
                from dcmimu.orientation import quat_about_z, quat_mul

                q = quat_mul(quat_about_z(np.full(len(q), math.pi / 2)), q)  # NWU -> ENU
            q = advance(q, tp.gyr, shift_s)
            res.errors.setdefault(name, {})[t.name] = rmse(q, tp.ref, tp.movement,
                                                          remove_heading="none" if nine_d else "first")
            if progress is not None:
                progress(name, t.name)
    return res


def format_table(res: BenchmarkResult) -> str:
    """Plain-text table: one row per trial, inclination / heading per estimator, then the means."""
    names = list(res.errors)
    w = max(12, *(len(n) for n in names))
    head = f"{'trial':<44}" + "".join(f"{n:>{w + 1}}" for n in names)
    what = ("9-axis: total / heading / inclination RMSE, deg, no heading offset removed" if res.nine_d
            else "inclination / heading RMSE, deg")
    if res.nine_d:
        w = max(w, 17)
        head = f"{'trial':<44}" + "".join(f"{n:>{w + 1}}" for n in names)
    lines = [f"{what} (bias {res.bias_deg_s:+g} deg/s, {res.start})", head]
    for t in res.trials + ["mean"]:
        cells = []
        for n in names:
            if t == "mean":
                inc, hd, tot = res.mean(n), res.mean(n, "heading"), res.mean(n, "total")
            else:
                e = res.errors[n][t]
                inc, hd, tot = e.inclination, e.heading, e.total
            cells.append((f"{tot:.2f}/{hd:.2f}/{inc:.2f}" if res.nine_d else f"{inc:.3f}/{hd:.2f}").rjust(w + 1))
        lines.append(f"{t[:43]:<44}" + "".join(cells))
    return "\n".join(lines)


def save(res: BenchmarkResult, out_dir: str | pathlib.Path, stem: str = "benchmark") -> list[pathlib.Path]:
    """Write ``stem.csv`` and ``stem.json`` (per trial and mean rows) into ``out_dir``."""
    from dcmimu.experiments.recordings import write_rows

    return write_rows(out_dir, stem, res.rows(), units="deg", metric="RMSE over the movement phase (BROAD definitions)",
                      bias_deg_s=res.bias_deg_s, from_motion=res.from_motion, before_s=res.before_s)

