"""DCM-IMU: streaming filter (:class:`DCMIMU`) and batch function (:func:`estimate`).

Both run the one compiled step in :mod:`dcmimu._kernels.dcm`; for the same input they
give identical results, bit for bit.

Conventions: SI units (rad/s, m/s², s); the quaternion is (w, x, y, z) and maps the
sensor frame to the navigation frame, z up; Euler angles are ZYX (yaw, pitch, roll);
yaw is relative (starts at 0) and wraps to (−π, π].
"""

from __future__ import annotations

import math
import os
import warnings
import dataclasses
from dataclasses import dataclass
from typing import Callable, Literal, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from dcmimu import heading as _heading
from dcmimu._kernels import dcm as _k
from dcmimu._kernels import heading as _hk
from dcmimu._kernels import smoother as _sm
from dcmimu._kernels.aot import compiled as _aot_compiled
from dcmimu._kernels.aot import native as _native
from dcmimu.errors import InputError, TimingWarning, UnitsWarning
from dcmimu.heading import HeadingParams
from dcmimu.params import Params

Init = Literal["accel", "params"]

#: Samples per kernel call in :func:`estimate` (progress is reported between chunks).
CHUNK = 200_000


@dataclass(frozen=True)
class Result:
    """Output of :func:`estimate`: one row per input sample.

    Attributes
    ----------
    quat : (N, 4) ndarray
        Orientation quaternion (w, x, y, z), sensor → navigation, z up, w ≥ 0. With a
        magnetometer the navigation frame is ENU (x east, y north: magnetic, or true with
        ``HeadingParams.declination``); without one, its x axis is the sensor's heading at the start.
    roll, pitch, yaw : (N,) ndarray
        ZYX Euler angles, rad. Roll and pitch are absolute; yaw is relative to the start, or
        with a magnetometer absolute: 0 = the sensor's x axis east, π/2 = north.
    bias, bias_std : (N, 3) ndarray
        Gyroscope bias estimate and its standard deviation, rad/s.
    acc_ng : (N, 3) ndarray
        Non-gravitational acceleration estimate a = z − g0·c in the sensor frame, m/s²
        (NaN where the accelerometer sample was missing).
    dcm : (N, 3) ndarray
        The DCM vector c (unit): gravity direction in the sensor frame.
    status : (N,) ndarray of int8
        0 full step, 1 predict only (accelerometer missing, or beyond any sensor's range:
        over 1e4 m/s²), 2 skipped (gyroscope missing, over 1000 rad/s, or a glitch: ``Params.gyr_jump``), 3 restarted (the
        step would have left the state non-finite; the filter started again from this
        sample, the yaw kept; or it ended a gap longer than ``Params.gap_s``, with an update:
        the tilt made uncertain and the accelerometer low-pass begun again, the bias and the
        yaw kept).
    dt : (N,) ndarray
        Sample period used for each row, s.
    cov : (N, n, n) ndarray or None
        Covariance of the filter's states after each step (``estimate(..., cov=True)``):
        n = 6 for (c, b), n = 9 for (c, b, k) with the scale-error states.
    params : Params
        The parameters of the run.
    gyr_scale : (3,) ndarray or None
        Estimated scale-factor error k of each gyroscope axis at the end of the run (the
        rate is taken as (1 − k)·(g − b)); None when ``params.gyr_scale`` is None.
    state : FilterState or None
        The filter after the last sample: pass it as ``estimate(..., state=res.state)`` to go
        on with the next part of a recording exactly as if it were one (None from the
        smoother, which looks at the whole recording at once).
    heading_std : (N,) ndarray or None
        With a magnetometer: standard deviation of the absolute heading, rad.
    mag_status : (N,) ndarray of int8 or None
        With a magnetometer, per sample: 0 used, 1 disturbed (left out; the gyroscope
        carried the heading), 2 no magnetometer sample, 3 a disturbance that turns with the
        sensor became the new hard-iron offset, 4 a lasting disturbance became the new
        reference field (``dcmimu.heading.MAG_*``).

    ``yaw``, ``quat``, ``roll`` and ``pitch`` are derived from ``dcm`` and the yaw's cosine
    and sine when first read, ``bias_std`` from the recorded variances (the filter's loop
    records only its state), then kept.
    """

    bias: np.ndarray
    acc_ng: np.ndarray
    dcm: np.ndarray
    status: np.ndarray
    dt: np.ndarray
    cov: Optional[np.ndarray]
    params: Params
    gyr_scale: Optional[np.ndarray] = None
    state: Optional["FilterState"] = None
    heading_std: Optional[np.ndarray] = None
    mag_status: Optional[np.ndarray] = None
    #: (N, 2) the yaw's cosine and sine as the filter recorded them (for ``yaw`` and ``quat``)
    _cs: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)
    _yaw: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)
    #: (N, 3) the bias variances as the filter recorded them (for ``bias_std``)
    _bias_var: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)
    _bias_std: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)
    _quat: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)
    _roll_pitch: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)

    def __len__(self) -> int:
        return self.dcm.shape[0]

    def _kept(self, name: str, make: Callable[[], np.ndarray]) -> np.ndarray:
        """The derived array in the private field ``name``, made by ``make`` when first asked for."""
        v = getattr(self, name)
        if v is None:
            v = make()
            object.__setattr__(self, name, v)
        return v

    @property
    def bias_std(self) -> np.ndarray:
        """(N, 3) standard deviation of the bias estimate, rad/s; see the class docstring."""
        return self._kept("_bias_std", lambda: np.sqrt(np.maximum(self._bias_var, 0.0)))

    @property
    def yaw(self) -> np.ndarray:
        """(N,) yaw, rad; see the class docstring."""
        return self._kept("_yaw", lambda: np.arctan2(self._cs[:, 1], self._cs[:, 0]))

    @property
    def quat(self) -> np.ndarray:
        """(N, 4) orientation quaternion (w, x, y, z); see the class docstring."""
        return self._kept("_quat", self._make_quat)

    def _make_quat(self) -> np.ndarray:
        q = np.empty((self.dcm.shape[0], 4))
        _quats(np.ascontiguousarray(self.dcm), self._cs, q)
        return q

    def _rp(self) -> np.ndarray:
        return self._kept("_roll_pitch", self._make_rp)

    def _make_rp(self) -> np.ndarray:
        c = self.dcm
        rp = np.empty((c.shape[0], 2))
        np.arctan2(c[:, 1], c[:, 2], out=rp[:, 0])
        np.arcsin(np.clip(-c[:, 0], -1.0, 1.0), out=rp[:, 1])
        return rp

    @property
    def roll(self) -> np.ndarray:
        """(N,) roll, rad: atan2(c_y, c_z)."""
        return self._rp()[:, 0]

    @property
    def pitch(self) -> np.ndarray:
        """(N,) pitch, rad: asin(−c_x)."""
        return self._rp()[:, 1]

    @property
    def euler(self) -> np.ndarray:
        """(N, 3) roll, pitch, yaw in rad."""
        return np.column_stack((self.roll, self.pitch, self.yaw))

    @property
    def skipped(self) -> np.ndarray:
        """Indices of samples whose gyroscope reading was not finite (skipped)."""
        return np.flatnonzero(self.status == _k.STATUS_SKIPPED)

    @property
    def restarted(self) -> np.ndarray:
        """Indices of samples where the filter had to start again (status 3)."""
        return np.flatnonzero(self.status == _k.STATUS_RESTARTED)

    @property
    def predict_only(self) -> np.ndarray:
        """Indices of samples without a finite accelerometer reading (no update)."""
        return np.flatnonzero(self.status == _k.STATUS_PREDICT_ONLY)

    def rotation(self):
        """The orientations as a :class:`scipy.spatial.transform.Rotation` (sensor → navigation)."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_quat(self.quat[:, [1, 2, 3, 0]])  # scipy's default order is x, y, z, w

    def to_dataframe(self, t: Optional[np.ndarray] = None, frame: str = "enu", quat_order: str = "wxyz"):
        """The output table (as ``dcmimu run`` writes it) as a pandas DataFrame."""
        from dcmimu.io.writers import to_dataframe

        return to_dataframe(self, t=t, frame=frame, quat_order=quat_order)


#: Called once, without arguments, right before this process first runs the compiled filters
#: while they are not yet in numba's cache (so after the inputs were checked: a user mistake
#: is reported first). The CLI sets it to say on stderr that it is compiling; the library
#: itself never prints.
on_first_compile: Optional[Callable[[], None]] = None


def before_kernels(heading: bool = False, sweep: bool = False) -> None:
    """Call :data:`on_first_compile` (once) if the filters about to run (the heading filter's
    too with ``heading``, the parallel parameter sweep with ``sweep``) still have to be compiled."""
    global on_first_compile
    cb = on_first_compile
    if cb is not None and not kernels_compiled(heading, sweep):
        on_first_compile = None
        cb()


def kernels_compiled(heading: bool = True, sweep: bool = False) -> bool:
    """Whether the filters about to run (the DCM filter; with ``heading`` the heading filter,
    with ``sweep`` the parameter sweep) need no compiling: the ahead-of-time build is in use
    (:mod:`dcmimu._kernels.aot`; never for the sweep), or they are in numba's on-disk cache for
    this machine. Otherwise the first call compiles them (about 25 s on a new machine). True
    when it cannot be told."""
    jit = [] if _aot_compiled is not None else [_k.run_batch] + ([_hk.run_batch] if heading else [])
    if sweep:
        from dcmimu._kernels.sweep import sweep as _sweep

        jit.append(_sweep)
    try:  # numba internals: guarded
        indexes = [fn._cache._cache_file._index_path for fn in jit]
    except AttributeError:
        return True
    return all(os.path.exists(i) for i in indexes)


def _config(params: Optional[Params], init: str) -> tuple[Params, np.ndarray]:
    if params is None:
        params = Params()
    elif not isinstance(params, Params):
        raise InputError(f"params must be a dcmimu.Params, got {type(params).__name__}")
    if init not in ("accel", "params"):
        raise InputError(f"init must be 'accel' or 'params', got {init!r}")
    cfg = params.to_array()
    cfg[_k.C_INIT_ACCEL] = 1.0 if init == "accel" else 0.0
    return params, cfg


def _initial_state(params: Params) -> np.ndarray:
    st = np.zeros(_k.ST_LEN)
    x0 = np.asarray(params.x0, dtype=np.float64)
    _init_state(st, x0[:3].copy(), x0[3:].copy(), float(params.p_dcm2_init), float(params.p_bias2_init))
    if params.gyr_scale is not None:  # the 9-state covariance from the start (valid before any step)
        _init_cov9(st, float(params.gyr_scale.std) ** 2)
    return st


def _as_samples(name: str, a: ArrayLike) -> np.ndarray:
    if np.iscomplexobj(a):
        raise InputError(f"{name} must be real numbers, got complex values")
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, an (N, 3) array: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {arr.shape}")
    return np.ascontiguousarray(arr)


def prepare_inputs(gyr: ArrayLike, acc: ArrayLike, *, rate=None, dt=None, t=None, t_prev=None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated float64 (N, 3) gyr and acc and the per-sample periods (s)."""
    g = _as_samples("gyr", gyr)
    a = _as_samples("acc", acc)
    if a.shape[0] != g.shape[0]:
        raise InputError(f"gyr and acc must have the same number of samples, got {g.shape[0]} and {a.shape[0]}")
    if g.shape[0] == 0:
        raise InputError("no samples: gyr and acc are empty")
    h = sample_periods(g.shape[0], rate=rate, dt=dt, t=t, t_prev=t_prev)
    return g, a, h


def sample_periods(n: int, *, rate: Optional[float] = None,
                   dt: Union[float, ArrayLike, None] = None,
                   t: Optional[ArrayLike] = None, t_prev: Optional[float] = None) -> np.ndarray:
    """Per-sample periods (s) from exactly one of ``rate`` (Hz), ``dt`` (s) or ``t`` (s).

    With timestamps, ``dt[i] = t[i] − t[i−1]`` and the first sample gets the median
    period. Raises :class:`~dcmimu.errors.InputError` for anything unusable.
    """
    given = [name for name, v in (("rate", rate), ("dt", dt), ("t", t)) if v is not None]
    if len(given) != 1:
        raise InputError("give exactly one of rate (Hz), dt (s) or t (timestamps, s); got "
                         + (", ".join(given) if given else "none"))
    if rate is not None:
        try:
            r = float(rate)
        except (TypeError, ValueError):
            raise InputError(f"rate must be a number in Hz, got {rate!r}") from None
        if not math.isfinite(r) or r <= 0:
            raise InputError(f"rate must be a positive finite number in Hz, got {rate!r}")
        if not (1.0 / H_MAX <= r <= 1.0 / H_MIN):
            raise InputError(f"rate must be between {1.0 / H_MAX:g} and {1.0 / H_MIN:g} Hz, got {rate!r}")
        return np.full(n, 1.0 / r)
    if dt is not None:
        d = np.asarray(dt, dtype=np.float64)
        if d.ndim == 0:
            d = np.full(n, float(d))
        elif d.shape != (n,):
            raise InputError(f"dt must be a scalar or have one value per sample ({n}), got shape {d.shape}")
        bad = ~(np.isfinite(d) & (d > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"dt must be finite and > 0; sample {i + 1} (index {i}) has dt = {float(d[i])!r}")
        _check_period_range(d, "dt")
        return np.ascontiguousarray(d)
    tt = np.asarray(t, dtype=np.float64)
    if tt.shape != (n,):
        raise InputError(f"t must have one timestamp per sample ({n}), got shape {tt.shape}")
    if n < 2 and t_prev is None:
        raise InputError("timestamps need at least 2 samples to give a sample period; use rate or dt")
    if not np.isfinite(tt).all():
        i = int(np.flatnonzero(~np.isfinite(tt))[0])
        raise InputError(f"timestamp {i + 1} (index {i}) is not finite ({float(tt[i])!r})")
    d = np.diff(tt)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise InputError(f"timestamps must increase strictly; sample {i + 1} (index {i}) has t = {float(tt[i])!r} after "
                         f"{float(tt[i - 1])!r}")
    if t_prev is not None:
        first = float(tt[0] - t_prev)
        if not first > 0:
            raise InputError(f"the timestamps must go on after the previous part's last one ({t_prev!r}); "
                             f"this part starts at {float(tt[0])!r}")
    else:
        first = float(np.median(d))
    out = np.concatenate(([first], d))
    _check_period_range(out, "the timestamps' steps")
    return out


#: Sample periods the filter accepts, s (declared with the kernel, which checks them too).
H_MIN = _k.H_MIN
H_MAX = _k.H_MAX


def _check_period_range(d: np.ndarray, what: str) -> None:
    bad = (d < H_MIN) | (d > H_MAX)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{what} must be between {H_MIN:g} and {H_MAX:g} s; sample {i + 1} (index {i}) has "
                         f"{float(d[i]):.3g} s "
                         "(are the timestamps in the unit you said?)")


def check_units(gyr: np.ndarray, acc: np.ndarray, g0: float) -> list[str]:
    """Plain-language doubts about the units of the data (empty when they look right)."""
    msgs = []
    if gyr.shape[0] > 1024:  # an evenly spread subsample is plenty for a plausibility check
        step = gyr.shape[0] // 1024  # (a strided view: no copy)
        gyr = gyr[::step]
        acc = acc[::step]
    with np.errstate(over="ignore", invalid="ignore"):  # absurd values are the kernel's to reject
        wn = np.linalg.norm(gyr, axis=1)
        an = np.linalg.norm(acc, axis=1)
    wn = wn[np.isfinite(wn)]
    if wn.size and wn.max() > 35.0 and np.percentile(wn, 99) > 35.0:
        msgs.append(f"gyroscope magnitudes reach {np.percentile(wn, 99):.4g} rad/s (99th percentile), "
                    "which only makes sense in deg/s; convert to rad/s (CLI: --gyr-unit deg/s)")
    an = an[np.isfinite(an)]
    if an.size:
        med = float(np.median(an))
        if 0.5 < med < 1.5:
            msgs.append(f"accelerometer norm is about {med:.2f}, near 1 instead of near g0 = {g0:.2f} m/s²: "
                        "the data looks like it is in g; convert to m/s² (CLI: --acc-unit g)")
        elif not (0.5 * g0 < med < 1.5 * g0):
            msgs.append(f"accelerometer median norm is {med:.3g}, far from g0 = {g0:.2f} m/s²; "
                        "check the units (m/s² expected)")
    return msgs


def check_timing(h: np.ndarray, gyr: np.ndarray, gap_s: float = 0.0) -> list[str]:
    """Plain-language doubts about the timing and the gyroscope (empty when they look right):
    gaps, heavy jitter, a rate no IMU logs at, a log so slow that every step is a gap
    (``gap_s``, :class:`Params`), a gyroscope stuck at its full scale."""
    msgs = []
    n = h.size
    constant = n > 0 and h[0] == h[-1] and bool((h == h[0]).all())  # from a rate: no gaps, no jitter
    med = float(h[0]) if constant else float(np.median(h))
    if n > 2 and gap_s > 0.0 and med > gap_s:
        msgs.append(f"the median sample period, {med:.3g} s, is longer than Params.gap_s ({gap_s:g} s): every step "
                    "is taken for a gap in the log, and the gyroscope is integrated over gap_s of it only; for a log "
                    f"this slow set Params(gap_s=...) above {med:.3g} s")
    big = np.zeros(0, dtype=np.int64)
    if n > 2 and not constant:
        big = np.flatnonzero(h[1:] > max(10.0 * med, 0.5)) + 1
        if big.size:
            k = int(big[np.argmax(h[big])])
            msgs.append(f"{big.size} gap(s) in the timestamps, the longest {h[k]:.3g} s before sample {k + 1} "
                        f"(the median step is {med:.3g} s): the motion across a gap is unknown, so the yaw "
                        "and tilt may jump there (beyond Params.gap_s the filter does not integrate "
                        "the gyroscope over it: the tilt is found again from the accelerometer, the bias kept)")
    if n > 2 and 1.0 / med > 2e4:
        msgs.append(f"the timestamps give {1.0 / med / 1e3:.0f} kHz, faster than IMUs log: is the time column "
                    "in the unit you said (CLI: --time-unit)?")
    if n > 2 and not constant:
        # over the steps that are not gaps (said above): one pause in a log is not jitter
        steps = np.delete(h[1:], big - 1) if big.size else h[1:]
        jit = float(np.std(steps) / med) if steps.size else 0.0
        if jit > 0.5:
            msgs.append(f"the sample period varies by {100 * jit:.0f} % (std/median): heavy timing jitter or "
                        "dropped samples; the filter uses each step's own period")
    if gyr.shape[0] > 16384:  # a saturating axis sits at its top in >= 1 % of the samples: an
        # evenly spread subsample of at least 8192 (a strided view) shows that as well (±0.1 %)
        gyr = gyr[::gyr.shape[0] // 8192]
    with np.errstate(invalid="ignore"):
        # the largest reading per axis, column by column (numpy's reduction along axis 0 of an
        # (N, 3) array is ten times slower); fmax skips NaN, silently
        tops = [np.fmax.reduce(np.abs(gyr[:, i])) if gyr.shape[0] >= 100 else 0.0 for i in range(3)]
        for i, ax in enumerate("xyz"):
            if not tops[i] >= 4.0:  # no axis near any gyroscope's full scale (also all NaN)
                continue
            col = np.abs(gyr[:, i])
            col = col[np.isfinite(col)]
            if col.size < 100:
                continue
            top = float(col.max())
            at_top = float(np.mean(col >= 0.999 * top))
            if top >= 4.0 and at_top >= 0.01:
                msgs.append(f"the gyroscope's {ax} axis sits at {math.degrees(top):.4g} °/s in {100 * at_top:.1f} % "
                            "of the samples: it saturates (its full scale), and the attitude is wrong there")
    return msgs


def estimate(gyr: ArrayLike, acc: ArrayLike, *, rate: Optional[float] = None,
             dt: Union[float, ArrayLike, None] = None, t: Optional[ArrayLike] = None,
             params: Optional[Params] = None, init: Init = "accel", cov: bool = False,
             smooth: Union[bool, str] = False, progress: Optional[Callable[[int, int], None]] = None,
             state: Optional[FilterState] = None, mag: Optional[ArrayLike] = None,
             heading: Optional[HeadingParams] = None) -> Result:
    """Estimate attitude and gyroscope bias over a whole recording, or one part of it.

    Parameters
    ----------
    gyr : (N, 3) array_like
        Gyroscope samples, rad/s, sensor frame. Non-finite rows are skipped (their time
        is carried to the next sample); the output row repeats the previous state.
    acc : (N, 3) array_like
        Accelerometer samples, m/s², sensor frame (+g0 up at rest). Non-finite rows
        mean predict only.
    rate, dt, t
        Exactly one: sampling rate in Hz, sample period(s) in s (scalar or one per
        sample), or timestamps in s.
    params : Params, optional
        Filter parameters; ``Params()`` by default, ``Params.paper()`` for the paper.
    init : {"accel", "params"}
        Start the DCM vector from the first usable accelerometer sample, or from
        ``params.x0``.
    cov : bool
        Also return the covariance of the filter's states for every sample (6×6 of (c, b), or 9×9 with the scale-error
        states on, the (c, b) block of the 9×9 covariance).
    smooth : bool or {"two-filter", "rts"}
        Offline: use every sample, past and future, for each estimate. True or
        ``"two-filter"``: the Rauch–Tung–Striebel smoother gives the bias and the scale
        errors, then the filter is run forward and on the time-reversed recording with them
        given, and the two DCM vectors are combined per sample by their covariances
        (:func:`fuse_two`); four passes in all. ``"rts"``: the RTS smoother alone (its DCM
        vector too; the smoother before 2026-12-18, two passes). About 1.1 kB of memory per
        sample with the scale-error states, 0.6 kB without. Yaw is integrated from the smoothed
        bias and DCM vector with the "row" method; ``cov`` is the RTS pass's covariance.
    progress : callable(done, total), optional
        Called after each chunk of samples.
    state : FilterState, optional
        Start from this state instead of the beginning: ``res.state`` of the call for the
        previous part of the recording (or ``DCMIMU.get_state()``). A long log processed in
        parts this way gives the same result as in one call. With ``t``, the first sample's
        period is taken from the previous part's last timestamp.
    mag : (N, 3) array_like, optional
        Magnetometer samples, sensor frame, any unit (µT, gauss, …), hard and soft iron
        calibrated if possible (:mod:`dcmimu.calibration`); NaN rows where there is none (a
        slower magnetometer). With it the heading is absolute (:mod:`dcmimu.heading`); roll,
        pitch and the bias are exactly those without it.
    heading : HeadingParams, optional
        Parameters of the heading filter (``HeadingParams()`` by default; the declination is
        one of them).

    Returns
    -------
    Result

    Warns
    -----
    UnitsWarning
        When the magnitudes look like deg/s or g.
    """
    params, cfg = _config(params, init)
    method = _smooth_method(smooth)
    if state is not None and smooth:
        raise InputError("smooth=True looks at the whole recording at once; it cannot start from a state")
    if state is not None and not isinstance(state, FilterState):
        raise InputError(f"state must be a FilterState (res.state or DCMIMU.get_state()), got {type(state).__name__}")
    g, a, h = prepare_inputs(gyr, acc, rate=rate, dt=dt, t=t, t_prev=state.t_last if state is not None else None)
    n = g.shape[0]
    for msg in check_units(g, a, params.g0):
        warnings.warn(msg, UnitsWarning, stacklevel=2)
    if not (np.isfinite(g[0]).all() or np.isfinite(g).all(axis=1).any()):  # the first row settles it mostly
        raise InputError("no gyroscope sample is finite: nothing to estimate from (is the gyroscope column empty?)")
    for msg in check_timing(h, g, params.gap_s):
        warnings.warn(msg, TimingWarning, stacklevel=2)

    m = None if mag is None else _heading.as_mag(mag, n, require_sample=state is None or state.heading is None)
    if heading is not None and not isinstance(heading, HeadingParams):
        raise InputError(f"heading must be a HeadingParams, got {type(heading).__name__}")
    if m is None and heading is not None:
        raise InputError("heading parameters were given but no mag: pass the magnetometer as mag=")
    if m is None and state is not None and state.heading is not None:
        raise InputError("this state comes from a run with a magnetometer: pass mag= for the next part too")
    st = _initial_state(params) if state is None else _raw_from_state(state, cfg)
    pend = float(st[_k.I_PEND])  # time skipped samples carried over from a previous part
    before_kernels(heading=m is not None)
    if smooth:
        res = _smooth(st, cfg, params, g, a, h, cov, progress, method)
        if m is None:
            return res
        return _with_heading(res, _heading.smooth(res.quat, m, _heading.periods_taken(h, res.status, pend), heading))
    res = _forward(st, cfg, params, g, a, h, cov, progress, t)
    if m is None:
        return res
    hrun = _heading.run(res.quat, m, _heading.periods_taken(h, res.status, pend), heading,
                        None if state is None else state.heading)
    return _with_heading(res, hrun)


def _smooth_method(smooth) -> str:
    """The smoother method that ``estimate(..., smooth=...)`` asks for (unused when False)."""
    if isinstance(smooth, (bool, np.bool_)):
        return SMOOTHERS[0]
    if isinstance(smooth, str) and smooth in SMOOTHERS:
        return smooth
    raise InputError(f"smooth must be True, False or one of {', '.join(map(repr, SMOOTHERS))}, got {smooth!r}")


def _with_heading(res: Result, hrun: "_heading.HeadingRun") -> Result:
    """``res`` with the absolute orientation of the heading filter (roll and pitch untouched)."""
    yaw = np.angle(np.exp(1j * (res.yaw + hrun.offset)))
    st = None if res.state is None else dataclasses.replace(res.state, heading=hrun.state)
    return dataclasses.replace(res, _quat=hrun.quat, _cs=None, _yaw=yaw, heading_std=hrun.heading_std,
                               mag_status=hrun.status, state=st)


def _forward(st, cfg, params, g, a, h, cov, progress, t) -> Result:
    """The filter over every sample, in chunks."""
    n = g.shape[0]
    out_x, out_pd, out_cs, out_a = _blocks(n, (6, 3, 2, 3))
    n_x = 9 if cfg[_k.C_SCALE_P0] > 0.0 else 6
    out_P = np.empty((n if cov else 0, n_x, n_x))
    status = np.empty(n, dtype=np.int8)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        _run_batch(st, cfg, g[s:e], a[s:e], h[s:e], out_x[s:e], out_pd[s:e], out_cs[s:e], out_a[s:e],
                   out_P[s:e] if cov else out_P, status[s:e])
        if progress is not None:
            progress(e, n)
    return Result(
        _cs=out_cs, bias=out_x[:, 3:],
        _bias_var=out_pd, acc_ng=out_a, dcm=out_x[:, :3],
        status=status, dt=h, cov=out_P if cov else None, params=params,
        gyr_scale=_scale_of(st, cfg),
        state=_state_from_raw(st, cfg, float(np.asarray(t, dtype=np.float64)[-1]) if t is not None else None),
    )


def _blocks(n: int, widths: tuple[int, ...]) -> list[np.ndarray]:
    """C-contiguous (n, w) arrays for the widths, carved one after another out of one buffer.

    One allocation instead of several: numpy asks the kernel for huge pages from 4 MiB on
    (about 35,000 samples of these outputs), and the separate arrays each stayed below that, so
    every 4 kB page cost a fault on first write (about 3 µs each on these machines: 0.09 µs a
    sample, a third of the published filter's own time).
    """
    buf = np.empty(n * sum(widths))
    out, at = [], 0
    for w in widths:
        out.append(buf[at:at + n * w].reshape(n, w))
        at += n * w
    return out


def _scale_of(st: np.ndarray, cfg: np.ndarray) -> Optional[np.ndarray]:
    return st[_k.I_K:_k.I_K + 3].copy() if cfg[_k.C_SCALE_P0] > 0.0 else None


def _full_cov(st: np.ndarray, cfg: np.ndarray) -> np.ndarray:
    """The covariance of all the filter's states: 6x6 (c, b), or 9x9 (c, b, k) with scale states."""
    n = 9 if st[_k.I_NINE] != 0.0 else 6
    P = np.zeros((n, n))
    P[np.triu_indices(n)] = st[_k.I_P:_k.I_P + n * (n + 1) // 2]
    return P + np.triu(P, 1).T


#: Smoother methods of ``estimate(..., smooth=...)``: True means the first.
SMOOTHERS = ("two-filter", "rts")


def _smooth(st, cfg, params, g, a, h, cov, progress, method="two-filter") -> Result:
    """Forward filter with recorded predictions, then the RTS backward pass (over all the
    filter's states, scale errors included); with ``method="two-filter"`` the DCM vector is then
    estimated again by :func:`_two_filter` from the smoothed bias and scale errors."""
    n = g.shape[0]
    cfg = cfg.copy()
    cfg[_k.C_RECORD] = 1.0  # record the predictions
    N, T, nf = _sm.record_shapes(cfg)
    share = 0.5 if method == "rts" else 0.25  # of the progress, for the recorded forward pass
    xm = np.empty((n, N))
    Pm = np.empty((n, T))
    Fr = np.empty((n, nf))
    xp = np.empty((n, N))
    Pp = np.empty((n, T))
    hf = np.empty(n)
    status = np.empty(n, dtype=np.int8)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        _sm_forward(st, cfg, g[s:e], a[s:e], h[s:e], xm[s:e], Pm[s:e], Fr[s:e], xp[s:e], Pp[s:e], hf[s:e],
                    status[s:e])
        if progress is not None:
            progress(int(e * share), n)
    xs = np.empty((n, N))
    pd = np.empty((n, N))
    Ps = np.empty((n if cov else 0, N, N))
    # the smoother holds the bias about the vertical where the forward filter held it (else the
    # backward pass takes a vehicle's turns for a z bias: 116 deg of yaw drift instead of 16 on
    # the simulated industrial vehicle); not the horizontal components, which the smoothing of c
    # leans on (held too, the shared Husky bag's smoothed inclination went 0.44 -> 0.82 deg)
    _sm_backward(xm, Pm, Fr, xp, Pp, hf, 0.0, status, xs, pd, Ps)
    del xm, Pm, Fr, xp, Pp
    if method == "two-filter":
        if progress is not None:
            progress(n // 2, n)
        xs[:, :3] = _two_filter(params, g, a, h, xs, pd, progress, n // 2)
    cs = np.empty((n, 2))
    _sm_yaw_pass(xs, g, h, status, cs)
    if progress is not None:
        progress(n, n)
    acc_ng = a - params.g0 * xs[:, :3]
    acc_ng[status != _k.STATUS_OK] = np.nan
    return Result(
        _cs=cs, bias=xs[:, 3:6],
        _bias_var=pd[:, 3:6], acc_ng=acc_ng, dcm=xs[:, :3], status=status,
        dt=h, cov=Ps if cov else None, params=params,
        gyr_scale=xs[-1, 6:9].copy() if N == 9 else None,
    )


def _two_filter(params, g, a, h, xs, pd, progress, done) -> np.ndarray:
    """The DCM vector of the two-filter smoother: the filter run forward and on the time-reversed
    recording with the RTS pass's bias and scale errors given (not learnt), the two estimates
    combined per sample by their covariances (:func:`fuse_two`).

    The forward pass starts from the RTS pass's c at the first sample, the backward one from the
    forward pass's c at the last (both with their variances), not from the accelerometer:
    started cold where a simulated industrial handheld's recording ends in motion, the
    reversed pass was 1.5° off in its first second and 0.8° over its first 10 s (0.06° once
    warm)."""
    n = g.shape[0]
    k = xs[:, 6:9] if xs.shape[1] == 9 else 0.0
    rate = (1.0 - k) * (g - xs[:, 3:6])  # NaN rows stay NaN: skipped in both passes
    # the bias is given: nothing to learn, so no rest, motion bias or scale states, and the
    # low-pass keeps its fill penalty, which protects the given start (waived, the mixed-motion
    # test's two-filter result went 0.033 -> 0.045 deg)
    lowpass = params.lowpass.replace(fill_follow=False) if params.lowpass is not None else None
    given = dataclasses.replace(params, p_bias2_init=GIVEN_BIAS_VAR, q_bias2=GIVEN_BIAS_VAR * 1e-2,
                                rest=None, motion_bias=None, gyr_scale=None, lowpass=lowpass)

    def run(gi, ai, hi, c0, var0):
        p = dataclasses.replace(given, x0=tuple(float(v) for v in c0) + (0.0, 0.0, 0.0),
                                p_dcm2_init=max(float(var0), 1e-12))
        gi[0] = 0.0  # the pass starts in the given state at that sample: nothing turns it before
        return _tilt_pass(p, gi, ai, hi)

    cf, Pf = run(rate.copy(), a, h, xs[0, :3], 0.5 * pd[0, :3].sum())
    if progress is not None:
        progress(done + n // 4, n)
    cb, Pb = run(*_reversed(rate, a, h), cf[-1], 0.5 * np.trace(Pf[-1]))
    return fuse_two(cf, Pf, cb[::-1], Pb[::-1])


#: Variance (rad/s)² given to a bias that is known (the two-filter smoother's passes): the
#: filter keeps it where it is.
GIVEN_BIAS_VAR = 1e-14


def _reversed(g, a, h):
    """The time-reversed recording: samples in reverse order, the gyroscope negated, and each
    rate and period moved to the step it now covers (row j spans t[n-j] back to t[n-1-j])."""
    gr = np.empty_like(g)
    hr = np.empty_like(h)
    gr[0] = -g[-1]
    gr[1:] = -g[:0:-1]
    hr[0] = h[-1]
    hr[1:] = h[:0:-1]
    return gr, np.ascontiguousarray(a[::-1]), hr


def _tilt_pass(params, g, a, h):
    """c (n, 3) and its covariance (n, 3, 3) from a run of the filter with ``init="params"``."""
    _, cfg = _config(params, "params")
    res = _forward(_initial_state(params), cfg, params, g, a, h, True, None, None)
    return res.dcm, res.cov[:, :3, :3]


def fuse_two(c1: np.ndarray, P1: np.ndarray, c2: np.ndarray, P2: np.ndarray) -> np.ndarray:
    """Combine two estimates of a unit vector per row by their covariances.

    In the plane tangent to the normalised mean u of the two (basis E), the estimates are
    x_i = Eᵀ c_i with covariances Eᵀ P_i E; the result is u + E x, normalised, with
    x = (J1 + J2)⁻¹ (J1 x1 + J2 x2) and J_i the inverse covariances.

    Parameters
    ----------
    c1, c2 : (n, 3) ndarray
        Unit vectors.
    P1, P2 : (n, 3, 3) ndarray
        Their covariances (positive definite across the vector).

    Returns
    -------
    (n, 3) ndarray
        Unit vectors. Where the two point apart (u undefined), c1; a covariance that is not
        positive definite across the vector gives its estimate no weight.
    """
    arrays = []
    for name, x, shape in (("c1", c1, (3,)), ("P1", P1, (3, 3)), ("c2", c2, (3,)), ("P2", P2, (3, 3))):
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.shape[1:] != shape or x.shape[0] != np.shape(c1)[0]:
            raise InputError(f"fuse_two: {name} must have shape (n, {', '.join(map(str, shape))}) with n rows "
                             f"like c1, got {x.shape}")
        arrays.append(x)
    out = np.empty_like(arrays[0])
    _sm_fuse(*arrays, out)
    return out


@dataclass(frozen=True)
class FilterState:
    """A snapshot of :class:`DCMIMU` (see :meth:`DCMIMU.get_state`)."""

    x: np.ndarray        #: (n,) DCM vector, bias (rad/s) and, n = 9, the gyroscope scale errors
    P: np.ndarray        #: (n, n) covariance of x
    yaw: float           #: relative yaw, rad
    raw: np.ndarray      #: the full kernel state vector (internal layout)
    t_last: Optional[float] = None  #: timestamp of the last sample, s (from estimate(t=...))
    heading: Optional[np.ndarray] = None  #: the heading filter's kernel state, with a magnetometer


def _yaw_of(st: np.ndarray) -> float:
    """The relative yaw of a kernel state, rad (the state keeps its cosine and sine).

    NumPy's ``arctan2``, as the batch result uses: where NumPy has vector math (AVX-512),
    ``math.atan2`` can differ from it in the last bit, and the streaming and batch paths are
    meant to agree bit for bit."""
    return float(np.arctan2(st[_k.I_SY], st[_k.I_CY]))


def _state_from_raw(st: np.ndarray, cfg: np.ndarray, t_last: Optional[float] = None) -> FilterState:
    P = _full_cov(st, cfg)
    return FilterState(x=st[_k.I_C:_k.I_C + P.shape[0]].copy(), P=P, yaw=_yaw_of(st), raw=st.copy(),
                       t_last=t_last)


def _raw_from_state(state: FilterState, cfg: np.ndarray) -> np.ndarray:
    """The kernel state of ``state``: ``state.raw`` with ``state.x`` and ``state.P`` written over
    what it holds for them (6 states, or 9 with the scale errors)."""
    if not isinstance(state, FilterState):
        raise InputError(f"state must be a FilterState (res.state or DCMIMU.get_state()), got {type(state).__name__}")
    raw = np.array(state.raw, dtype=np.float64)
    if raw.shape != (_k.ST_LEN,):
        raise InputError(f"state.raw must have {_k.ST_LEN} entries, got shape {raw.shape}")
    x = np.asarray(state.x, dtype=np.float64)
    P = np.asarray(state.P, dtype=np.float64)
    n = x.shape[0] if x.ndim == 1 else 0
    if n not in (6, 9) or P.shape != (n, n):
        raise InputError(f"state.x must have 6 or 9 entries and state.P be square to match; "
                         f"got shapes {x.shape} and {P.shape}")
    if n == 9 and cfg[_k.C_SCALE_P0] <= 0.0:
        raise InputError("a 9-state state (with scale errors) needs Params.gyr_scale (not None)")
    if n == 6 and cfg[_k.C_SCALE_P0] > 0.0 and raw[_k.I_NSTEP] > 0:
        raise InputError("a 6-state state cannot continue a filter with scale-error states (Params.gyr_scale)")
    if not (np.isfinite(x).all() and np.isfinite(P).all()):
        raise InputError("state.x and state.P must be finite")
    raw[_k.I_C:_k.I_C + n] = x
    raw[_k.I_NINE] = 1.0 if n == 9 else 0.0
    raw[_k.I_P:_k.I_P + n * (n + 1) // 2] = P[np.triu_indices(n)]
    return raw


_ndarray = np.ndarray
_F8 = np.dtype(np.float64)  # numpy's one native float64 dtype: `arr.dtype is _F8` is the cheapest test
_NAN3 = np.full(3, np.nan)
# the kernels this module calls: ahead-of-time compiled when that build is current (see
# dcmimu._kernels.aot; they then take exactly the types below, which every call site passes)
_run_batch = _native(_k.run_batch)
_stream_update = _native(_k.stream_update)
_init_state = _native(_k.init_state)
_init_cov9 = _native(_k.init_cov9)
_quat_from_state = _native(_k.quat_from_state)
_quats = _native(_k.quats)
_sm_forward = _native(_sm.forward)
_sm_backward = _native(_sm.backward)
_sm_yaw_pass = _native(_sm.yaw_pass)
_sm_fuse = _native(_sm.fuse)
_hk_stream_update = _native(_hk.stream_update)
_hk_step = _native(_hk.step)
_hk_period_taken = _native(_hk.period_taken)
_hk_absolute = _native(_hk.absolute)


def _vec3(name: str, v: ArrayLike) -> np.ndarray:
    if np.iscomplexobj(v):
        raise InputError(f"{name} must be real numbers, got complex values")
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be 3 numbers, got {v!r}") from None
    if arr.shape != (3,):
        raise InputError(f"{name} must be 3 numbers, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


class DCMIMU:
    """Streaming DCM-IMU filter: feed one sample at a time with :meth:`update`.

    Parameters
    ----------
    params : Params, optional
        Filter parameters (``Params()`` by default).
    init : {"accel", "params"}
        As in :func:`estimate`.

    Examples
    --------
    >>> f = DCMIMU()
    >>> f.update([0.0, 0.0, 0.1], [0.0, 0.0, 9.81], 0.01)
    0
    >>> round(f.roll, 6)
    0.0
    """

    def __init__(self, params: Optional[Params] = None, init: Init = "accel",
                 heading: Optional[HeadingParams] = None) -> None:
        self._params, cfg = _config(params, init)
        # one buffer: kernel state, then configuration (one array to hand to the kernel)
        self._buf = np.concatenate([_initial_state(self._params), cfg])
        self._st = self._buf[:_k.ST_LEN]
        self._cfg = self._buf[_k.ST_LEN:]
        if heading is not None and not isinstance(heading, HeadingParams):
            raise InputError(f"heading must be a HeadingParams, got {type(heading).__name__}")
        self._heading = heading or HeadingParams()
        self._hc = self._heading.to_array()
        self._hs = np.zeros(_hk.HST_LEN)
        self._heading_on = False  # whether the heading filter has started (J_INIT), kept in Python for speed
        self._hq = np.empty(4)  # scratch: q_rel of the latest step
        self._mag_status = _hk.NO_MAG
        before_kernels()

    @property
    def params(self) -> Params:
        return self._params

    def reset(self) -> None:
        """Back to the initial state."""
        self._st[:] = _initial_state(self._params)
        self._hs[:] = 0.0
        self._heading_on = False
        self._mag_status = _hk.NO_MAG

    def update(self, gyr: ArrayLike, acc: ArrayLike, dt: float, mag: Optional[ArrayLike] = None) -> int:
        """Process one sample: gyroscope (rad/s), accelerometer (m/s²), period dt (s) and,
        optionally, magnetometer (any unit; None or NaN when there is no new sample).

        Returns 0 (full step), 1 (predict only: accelerometer not finite) or
        2 (skipped: gyroscope not finite; dt is carried to the next sample). Once a
        magnetometer sample has been given, :attr:`quat` and :attr:`yaw` are absolute and
        :attr:`mag_status` tells what became of the latest one.
        """
        if mag is None and not self._heading_on:
            # the fast path: float64 numpy arrays and a float period go straight to the kernel
            # (the kernel checks the shapes and that H_MIN <= dt <= H_MAX: rc < 0 otherwise)
            if (gyr.__class__ is _ndarray and acc.__class__ is _ndarray and dt.__class__ is float
                    and gyr.dtype is _F8 and acc.dtype is _F8 and gyr.ndim == 1 and acc.ndim == 1):
                rc = _stream_update(self._buf, gyr, acc, dt)
                if rc >= 0:
                    return rc
            return self._update(gyr, acc, dt)
        try:
            return self._update_with_heading(gyr, acc, dt, mag)
        finally:
            self._heading_on = self._hs[_hk.J_INIT] != 0.0

    def _update_with_heading(self, gyr, acc, dt, mag) -> int:
        # both filters in one compiled call (the heading filter sees every sample once it started)
        if mag is None:
            mag = _NAN3
        elif mag.__class__ is not _ndarray or mag.dtype is not _F8 or mag.ndim != 1:
            mag = _vec3("mag", mag)
        if (gyr.__class__ is not _ndarray or gyr.dtype is not _F8 or gyr.ndim != 1
                or acc.__class__ is not _ndarray or acc.dtype is not _F8 or acc.ndim != 1
                or dt.__class__ is not float or not (H_MIN <= dt <= H_MAX)):
            pend = float(self._st[_k.I_PEND])
            rc = self._update(gyr, acc, dt)  # checks and converts (or explains), then the heading step
            self._mag_status = _hk_step(self._hs, self._hc, self.__q_rel(), _vec3("mag", mag),
                                        _hk_period_taken(float(dt), pend, rc))
            return rc
        rc, self._mag_status = _hk_stream_update(self._buf, self._hs, self._hc, self._hq, gyr, acc, mag, dt)
        if rc < 0:
            if rc == -1:
                raise InputError(f"gyr, acc and mag must be 3 numbers each, got shapes {np.shape(gyr)}, "
                                 f"{np.shape(acc)} and {np.shape(mag)}")
            raise InputError(f"dt must be finite and > 0, got {dt!r}")
        return rc

    def __q_rel(self) -> np.ndarray:
        st = self._st
        _quat_from_state(st[_k.I_C], st[_k.I_C + 1], st[_k.I_C + 2], st[_k.I_CY], st[_k.I_SY], self._hq)
        if self._hq[0] < 0.0:
            self._hq *= -1.0
        return self._hq

    def _update(self, gyr: ArrayLike, acc: ArrayLike, dt: float) -> int:
        # fast path: float64 numpy arrays go straight to the kernel (one compiled version);
        # anything else is converted (or refused) first
        if gyr.__class__ is not _ndarray or gyr.dtype is not _F8 or gyr.ndim != 1:
            gyr = _vec3("gyr", gyr)
        if acc.__class__ is not _ndarray or acc.dtype is not _F8 or acc.ndim != 1:
            acc = _vec3("acc", acc)
        if dt.__class__ is not float:
            try:
                dt = float(dt)
            except (TypeError, ValueError):
                raise InputError(f"dt must be a number of seconds, got {dt!r}") from None
        if not (H_MIN <= dt <= H_MAX):
            raise InputError(f"dt must be between {H_MIN:g} and {H_MAX:g} s, got {dt!r}")
        rc = _stream_update(self._buf, gyr, acc, dt)
        if rc < 0:
            if rc == -2:
                raise InputError(f"dt must be finite and > 0, got {dt!r}")
            raise InputError(f"gyr and acc must be 3 numbers each, got shapes {np.shape(gyr)} and {np.shape(acc)}")
        return rc

    # ---- outputs of the latest step
    @property
    def dcm(self) -> np.ndarray:
        """DCM vector c (gravity direction in the sensor frame)."""
        return self._st[_k.I_C:_k.I_C + 3].copy()

    @property
    def bias(self) -> np.ndarray:
        """Gyroscope bias estimate, rad/s."""
        return self._st[_k.I_B:_k.I_B + 3].copy()

    @property
    def gyr_scale(self) -> Optional[np.ndarray]:
        """Scale-factor error estimate k per gyroscope axis (rate = (1 − k)·(g − b)); None
        when ``gyr_scale`` is None."""
        return _scale_of(self._st, self._cfg)

    @property
    def bias_std(self) -> np.ndarray:
        """Standard deviation of the bias estimate, rad/s."""
        bb = _k.BB9 if self._st[_k.I_NINE] != 0.0 else _k.BB6
        d = self._st[_k.I_P + np.array([bb[0], bb[3], bb[5]])]  # the three bias variances
        return np.sqrt(np.maximum(d, 0.0))

    @property
    def cov(self) -> np.ndarray:
        """Covariance of the filter's states: 6×6 of (c, b), or 9×9 of (c, b, k) once the
        scale-error states are on."""
        return _full_cov(self._st, self._cfg)

    @property
    def acc_ng(self) -> np.ndarray:
        """Non-gravitational acceleration estimate, m/s² (NaN after a predict-only step)."""
        return self._st[_k.I_ACC:_k.I_ACC + 3].copy()

    @property
    def roll(self) -> float:
        """Roll, rad."""
        c = self._st[_k.I_C:_k.I_C + 3]
        return float(np.arctan2(c[1], c[2]))  # NumPy's, as the batch result (see _yaw_of)

    @property
    def pitch(self) -> float:
        """Pitch, rad."""
        return float(np.arcsin(min(1.0, max(-1.0, -self._st[_k.I_C]))))  # as the batch result

    @property
    def yaw(self) -> float:
        """Yaw, rad: relative, or absolute (0 = x east) once a magnetometer sample was given."""
        y = _yaw_of(self._st)
        if self._hs[_hk.J_INIT] == 0.0:
            return y
        return math.remainder(y + self._hs[_hk.J_X + _hk.XD] - self._heading.declination, 2 * math.pi)

    @property
    def quat(self) -> np.ndarray:
        """Quaternion (w, x, y, z), sensor → navigation (ENU once a magnetometer sample was given)."""
        st = self._st
        q = np.empty(4)
        _quat_from_state(st[_k.I_C], st[_k.I_C + 1], st[_k.I_C + 2], st[_k.I_CY], st[_k.I_SY], q)
        if self._hs[_hk.J_INIT] == 0.0:
            return q
        if q[0] < 0.0:
            q *= -1.0
        out = np.empty(4)
        _hk_absolute(self._hs, q, float(self._heading.declination), out)
        return out

    @property
    def heading_std(self) -> float:
        """Standard deviation of the absolute heading, rad (NaN before a magnetometer sample)."""
        if self._hs[_hk.J_INIT] == 0.0:
            return math.nan
        return math.sqrt(max(self._hs[_hk.J_P], 0.0))

    @property
    def mag_status(self) -> int:
        """What became of the latest magnetometer sample (``dcmimu.heading.MAG_*``)."""
        return int(self._mag_status)

    @property
    def n_skipped(self) -> int:
        """Number of gyroscope samples skipped so far."""
        return int(self._st[_k.I_SKIP])

    def get_state(self) -> FilterState:
        """A copy of the filter state."""
        st = _state_from_raw(self._st, self._cfg)
        if self._hs[_hk.J_INIT] == 0.0:
            return st
        return dataclasses.replace(st, heading=self._hs.copy())

    def set_state(self, state: FilterState) -> None:
        """Restore a state from :meth:`get_state` or ``Result.state``; ``state.x`` and
        ``state.P`` are written over what ``state.raw`` holds for them."""
        self._st[:] = _raw_from_state(state, self._cfg)
        if state.heading is None:
            self._hs[:] = 0.0
        else:
            h = np.asarray(state.heading, dtype=np.float64)
            if h.shape != (_hk.HST_LEN,) or not np.isfinite(h).all():
                raise InputError(f"state.heading must be {_hk.HST_LEN} finite numbers")
            self._hs[:] = h
        self._heading_on = self._hs[_hk.J_INIT] != 0.0
