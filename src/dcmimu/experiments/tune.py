"""Fit filter parameters to recordings with a reference, with cross-validation.

The fitted parameters are searched in log space: a parallel sweep of random candidates
(one compiled call per trial, :func:`evaluate_many`), then Nelder–Mead (scipy), minimising
``mean inclination RMSE + heading_weight · mean heading RMSE`` (degrees) over the training
trials. Cross-validation splits the trials into folds: each fold is held out once while the
others are fitted, so the reported held-out error is an honest estimate of what the chosen
parameters do on recordings they have not seen. The parameters returned are then fitted
on all trials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from dcmimu.errors import InputError
from dcmimu.experiments.benchmark import Trial
from dcmimu.experiments.metrics import rmse
from dcmimu.filter import estimate
from dcmimu.params import Params

#: Parameters fitted by default: positive reals, searched in log space.
DEFAULT_FIT = ("q_dcm2", "q_bias2", "r_acc2", "lowpass.tau_s", "rest.bias_r2")


@dataclass(frozen=True)
class Fold:
    """One cross-validation fold: trials held out, parameters fitted without them, errors on them."""

    held_out: list[str]
    params: Params
    inclination: float
    heading: float


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`."""

    params: Params                    #: fitted on all trials
    fitted: tuple[str, ...]           #: names of the fitted fields
    inclination: float                #: mean inclination RMSE of ``params`` on all trials (in-sample), deg
    heading: float                    #: mean heading RMSE, deg (in-sample)
    start_inclination: float          #: the same for the starting parameters
    start_heading: float
    folds: list[Fold] = field(default_factory=list)

    @property
    def cv_inclination(self) -> float:
        """Mean held-out inclination RMSE over all trials, deg (NaN without folds)."""
        return _pooled(self.folds, "inclination")

    @property
    def cv_heading(self) -> float:
        return _pooled(self.folds, "heading")


def _pooled(folds: list[Fold], what: str) -> float:
    if not folds:
        return math.nan
    n = sum(len(f.held_out) for f in folds)
    return sum(getattr(f, what) * len(f.held_out) for f in folds) / n


def _trial_arrays(t: Trial):
    from dcmimu.filter import prepare_inputs

    g, a, h = prepare_inputs(t.gyr, t.acc, rate=t.rate)
    return g, a, h, np.ascontiguousarray(t.ref, dtype=float), np.ascontiguousarray(t.movement, dtype=np.bool_)


def _sweep_one(param_dicts: list, arrays, parallel: bool = True) -> np.ndarray:
    """(P, 2) inclination and heading RMSE (deg) of parameter sets over one trial's arrays."""
    from dcmimu._kernels import dcm as _k
    from dcmimu._kernels.sweep import sweep, sweep_serial
    from dcmimu.filter import before_kernels

    before_kernels(sweep=parallel)
    from dcmimu.filter import _config, _initial_state

    ps = [Params.from_dict(d) for d in param_dicts]
    cfgs = np.empty((len(ps), _k.CFG_LEN))
    st0s = np.empty((len(ps), _k.ST_LEN))
    for i, p in enumerate(ps):
        cfgs[i] = _config(p, "accel")[1]
        st0s[i] = _initial_state(p)
    out = np.zeros((len(ps), 3))
    g, a, h, ref, mask = arrays
    (sweep if parallel else sweep_serial)(cfgs, st0s, g, a, h, ref, mask, out)
    n = np.maximum(out[:, 2], 1.0)
    return np.degrees(np.sqrt(out[:, :2] / n[:, None]))


def evaluate_many(params: Sequence[Params], trials: Sequence[Trial], client=None, chunk: int = 16) -> np.ndarray:
    """(P, T, 2) inclination and heading RMSE (deg) of every parameter set on every trial.

    One compiled call per trial runs all parameter sets in parallel across cores; with a
    ``distributed.Client`` the (chunk of parameter sets, trial) pieces go to the cluster,
    each run on one thread there (the cluster provides the parallelism).
    Agrees with :func:`evaluate` (the tests check it).
    """
    dicts = [p.to_dict() for p in params]
    out = np.empty((len(dicts), len(trials), 2))
    if client is None:
        for j, t in enumerate(trials):
            out[:, j] = _sweep_one(dicts, _trial_arrays(t))
        return out
    futs = {}
    for j, t in enumerate(trials):
        arrays = _trial_arrays(t)  # sent with each task: a lost worker's tasks can be rerun elsewhere
        for s in range(0, len(dicts), chunk):
            futs[(s, j)] = client.submit(_sweep_one, dicts[s:s + chunk], arrays, False, pure=False, retries=2)
    for (s, j), f in futs.items():
        out[s:s + chunk, j] = f.result()
    return out


def evaluate(params: Params, trials: Sequence[Trial]) -> tuple[float, float]:
    """Mean inclination and heading RMSE (deg) of ``params`` over ``trials``."""
    inc, hd = [], []
    for t in trials:
        res = estimate(t.gyr, t.acc, rate=t.rate, params=params)
        e = rmse(res.quat, t.ref, t.movement)
        inc.append(e.inclination)
        hd.append(e.heading)
    return float(np.mean(inc)), float(np.mean(hd))


def _check_names(start: Params, names: Sequence[str]) -> None:
    for n in names:
        try:
            v = start.value(n)
        except InputError as exc:
            raise InputError(f"cannot fit {n!r}: {exc}") from None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0:
            raise InputError(f"cannot fit {n!r}: only positive numeric fields can be fitted (it is {v!r})")


def fit(trials: Sequence[Trial], start: Params, names: Sequence[str] = DEFAULT_FIT, heading_weight: float = 0.02,
        max_evals: int = 150, progress: Optional[Callable[[], None]] = None, n_random: int = 32,
        client=None, seed: int = 0) -> Params:
    """Parameters minimising the objective on ``trials``: ``n_random`` log-uniform candidates
    around ``start`` (each a factor of up to 4 off) evaluated in one parallel sweep
    (:func:`evaluate_many`, on ``client`` if given), then Nelder–Mead in log space from the best."""
    from scipy.optimize import minimize

    _check_names(start, names)
    x0 = np.log([float(start.value(n)) for n in names])
    if n_random > 0:
        rng = np.random.default_rng(seed)
        cands = [x0] + [x0 + rng.uniform(-np.log(4), np.log(4), x0.size) for _ in range(n_random)]
        ps = []
        for x in cands:
            try:
                ps.append(start.with_values({n: float(v) for n, v in zip(names, np.exp(x))}))
            except ValueError:
                ps.append(start)
        E = evaluate_many(ps, trials, client=client).mean(axis=1)
        x0 = cands[int(np.argmin(E[:, 0] + heading_weight * E[:, 1]))]

    def objective(x: np.ndarray) -> float:
        try:
            p = start.with_values({n: float(v) for n, v in zip(names, np.exp(x))})
        except ValueError:
            return math.inf
        inc, hd = evaluate(p, trials)
        if progress is not None:
            progress()
        val = inc + heading_weight * hd
        return val if math.isfinite(val) else math.inf

    r = minimize(objective, x0, method="Nelder-Mead",
                 options=dict(maxfev=max_evals, xatol=0.02, fatol=1e-4, initial_simplex=_simplex(x0)))
    return start.with_values({n: float(v) for n, v in zip(names, np.exp(r.x))})


def _simplex(x0: np.ndarray) -> np.ndarray:
    """A start simplex a factor e^0.7 ≈ 2 wide in every direction (log space)."""
    s = np.tile(x0, (len(x0) + 1, 1))
    for i in range(len(x0)):
        s[i + 1, i] += 0.7
    return s


def tune(trials: Sequence[Trial], start: Optional[Params] = None, names: Sequence[str] = DEFAULT_FIT,
         folds: int = 3, heading_weight: float = 0.02, max_evals: int = 150,
         progress: Optional[Callable[[], None]] = None, n_random: int = 32, client=None) -> TuneResult:
    """Cross-validated fit: ``folds`` folds (0 or 1 = none), then a final fit on all trials.

    Trials are assigned to folds round-robin in the order given.
    """
    start = start if start is not None else Params()
    trials = list(trials)
    if len(trials) < 1:
        raise InputError("tuning needs at least one trial with a reference")
    if folds > len(trials):
        raise InputError(f"{folds} folds need at least {folds} trials, got {len(trials)}")
    out: list[Fold] = []
    if folds >= 2:
        for k in range(folds):
            test = [t for i, t in enumerate(trials) if i % folds == k]
            train = [t for i, t in enumerate(trials) if i % folds != k]
            p = fit(train, start, names, heading_weight, max_evals, progress, n_random, client)
            inc, hd = evaluate(p, test)
            out.append(Fold([t.name for t in test], p, inc, hd))
    p = fit(trials, start, names, heading_weight, max_evals, progress, n_random, client)
    inc, hd = evaluate(p, trials)
    inc0, hd0 = evaluate(start, trials)
    return TuneResult(p, tuple(names), inc, hd, inc0, hd0, out)
