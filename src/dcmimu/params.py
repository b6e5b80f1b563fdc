"""Filter parameters of DCM-IMU (Hyyti & Visala 2015, Table 1)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from dcmimu._kernels import layout as _layout
from dcmimu.errors import InputError

YawMethod = Literal["published", "row"]
Prediction = Literal["first_order", "exact"]


POSITIVE = ("g0", "q_dcm2", "r_acc2", "p_dcm2_init", "rest_bias_r2", "rest_lowpass_s", "r_still_rate", "follow_s")
NON_NEGATIVE = ("q_bias2", "r_a2", "p_bias2_init", "s_clamp", "p_increment", "acc_lowpass_s", "rest_gyr_thresh",
                "rest_acc_thresh", "rest_min_s", "q_scale2", "rest_gate", "rest_rate_tol", "rest_acc_drift",
                "rest_acc_r2", "p_dcm2_accel_init", "rest_gate_bias_max", "motion_bias_std", "gyr_scale_std",
                "q_gyr_scale2", "motion_bias_memory_s", "r_acc2_still", "r_still_bias_std", "bias_hold",
                "hold_tilt_rate", "hold_bias_std")
BOOL_FIELDS = ("joseph", "rate_independent", "lowpass_bias_coupling")
#: Every number is at most UPPER: far beyond any sensible value (the largest defaults are
#: O(10)), and small enough that the arithmetic stays finite; some have tighter ranges.
UPPER = 1e6
RANGES = {
    "g0": (0.5, 100.0),            # m/s^2: from a small moon to far beyond Jupiter
    "bias_hold": (0.0, 1.0),       # a fraction
    "gyr_scale_std": (0.0, 0.5),   # a fraction of the rate
    "p_dcm2_init": (0.0, 100.0),   # c is a unit vector
    "p_dcm2_accel_init": (0.0, 100.0),
    "p_bias2_init": (0.0, 1e4),    # (rad/s)^2
}


FILE_FORMAT = "dcmimu-params"
FILE_VERSION = 1


@dataclass(frozen=True)
class Params:
    """Parameters of the DCM-IMU extended Kalman filter.

    ``Params()`` is the recommended filter: the published equations with the options
    below that earned their place on real recordings (``docs/ablation.md``).
    :meth:`paper` is the published filter exactly (Table 1, MATLAB original) and
    :meth:`cpp` the authors' later C++. Units are SI.

    Attributes
    ----------
    g0 : float
        Magnitude of gravity, m/s². Set the local value (default: Helsinki, as the paper).
    q_dcm2 : float
        DCM-state process noise. With ``rate_independent`` it is a spectral density,
        Q_cc = h·q_dcm2 (rad²/s): the gyroscope's angle random walk; the default 1e-5 is
        (0.18 °/s/√Hz)², above the white noise of MEMS gyroscopes (0.005–0.05 °/s/√Hz) to
        cover vibration and unmodelled errors; rate-proportional errors are ``q_scale2``. In the paper Q_cc = h²·q_dcm2 (1/s²),
        which makes the tuning depend on the sample rate.
    q_bias2 : float
        Bias process noise: Q_bb = h·q_bias2, (rad/s)²/s (paper: h²·q_bias2, (rad/s²)²).
    r_acc2 : float
        Constant part of the accelerometer measurement variance (all of it at fast
        rotation when ``r_acc2_still`` > 0). With
        ``rate_independent``, R = (r_acc2 + r_a2·|a|)/h in (m/s²)²·s; in the paper R is per
        sample, (m/s²)².
    r_a2 : float
        Gain of the adaptive part, with |a| the non-gravitational acceleration in m/s²
        (m/s²·s, or m/s² per sample in the paper). With the accelerometer low-pass on,
        |a| is what is left of it in the low-passed measurement.
    r_acc2_still, r_still_rate : float
        Extra accelerometer variance while the sensor turns slowly, added to R as
        r_acc2_still / (1 + |ω̂|²/r_still_rate²) ((m/s²)²·s like ``r_acc2``; rad/s). While
        the sensor hardly turns, a slow linear acceleration that the low-pass lets through
        looks exactly like a tilt (or, over time, like a gyroscope bias), so the update
        should lean on the gyroscope; once it turns, the gyroscope's rate-proportional
        errors (scale, misalignment, timing) grow and the low-passed accelerometer direction
        moves through the sensor frame, so the update leans on the accelerometer. Default
        0.25 and 1.5 rad/s (86 °/s): R falls from 0.31 to ``r_acc2`` = 0.06 as the rate
        rises. 0 = a constant R (paper).
    r_still_bias_std : float
        Rad/s (default 1 °/s). Leaning on the gyroscope pays only once its bias is known:
        the extra variance above is multiplied by 1 / (1 + σ_b²/r_still_bias_std²), σ_b² the
        mean bias variance, so that after a cold start in motion with a large unknown bias
        the accelerometer keeps its weight until the bias is learnt. 0 = not faded.
    p_dcm2_init, p_bias2_init : float
        Initial variance of the DCM states (dimensionless) and of the biases, (rad/s)².
        The default bias prior is σ = 3 °/s: datasheets give worst cases of ±10 to ±40 °/s
        for consumer MEMS gyroscopes, but the parts people use sit mostly within a few °/s
        (the simulated consumer grade draws ±5 °/s). A wider prior (it was 20 °/s) lets
        the bias absorb whatever acceleration the accelerometer shows in the first seconds
        of motion (6–12 °/s on robots and drones). At rest the zero-rate update measures
        the bias directly, whatever the prior (paper: 0.1² (rad/s)², σ = 5.7 °/s).
    p_dcm2_accel_init : float
        Variance of the DCM states once c has been taken from the first accelerometer
        sample (``init="accel"``): that sample is off by the acceleration at that moment,
        about 0.05 rad for the 0.5 m/s² of handheld motion, hence 0.0025 (0.01, for 1 m/s²,
        does worse on BROAD started in motion). 0 = keep ``p_dcm2_init`` (paper).
    x0 : tuple of 6 floats
        Initial state (c1, c2, c3, b1, b2, b3), used with ``init="params"``; c is
        normalised, b in rad/s.
    yaw_method : {"published", "row"}
        "published" rebuilds two rows of the rotation matrix from the previous yaw and
        DCM vector every step (paper); "row" turns the first row of R like c (with
        the exact prediction: by the same rotation) and re-orthogonalises it against c.
    joseph : bool
        Joseph-form covariance update (paper). With H = [I 0] the standard form that
        ``Params()`` uses equals it to rounding in float64 (tested) and is cheaper. The
        update through the coupled low-pass (``lowpass_bias_coupling``) is always in
        standard form; ``joseph`` then applies to the updates at rest.
    s_clamp : float
        Lower bound on the diagonal of S (units of g0²), 0 = off (C++: 1e-8).
    p_increment : float
        Added to P's diagonal every step, 0 = off (C++: 1e-10; at 285 Hz that acts as a
        much larger bias process noise).
    prediction : {"first_order", "exact"}
        "first_order" is the paper's c⁻ = c + h(c × ω̂), whose length grows with the
        rotation per step; the update then reads that growth as tilt and bias. "exact"
        turns c by the rotation ω̂h exactly (Rodrigues).
    rate_independent : bool
        Noise parameters as densities (see q_dcm2, q_bias2, r_acc2): the same values work
        from 50 Hz to 1 kHz.
    acc_lowpass_s : float
        Time constant (s) of a low-pass of the accelerometer that is carried along by the
        gyroscope between samples (so it stays expressed in the current sensor frame);
        the update uses it instead of the raw sample. Non-gravitational acceleration
        averages out over it (its mean over τ is the velocity change over τ divided by τ),
        rotation does not blur it. 0 = off (paper).
    rest_gyr_thresh : float
        Rest detection, rad/s: at rest when the gyroscope and the accelerometer stay within
        this (and ``rest_acc_thresh``, m/s²) of their low-passes (time constant
        ``rest_lowpass_s``, s; the squared deviations low-passed as well, so that white
        noise alone does not interrupt rest) for ``rest_min_s`` seconds. At rest the low-passed
        gyroscope measures the bias directly (variance ``rest_bias_r2``, (rad/s)²·s with
        ``rate_independent``). Thresholds on deviations, not on |ω|, so a large constant
        bias does not hide rest. 0 = off (paper).
    rest_acc_thresh, rest_min_s, rest_bias_r2, rest_lowpass_s : float
        See ``rest_gyr_thresh``.
    rest_gate : float
        Rest detection: a steady low-passed rate that differs from the bias estimate by more
        than ``rest_gate`` · √(bias variance + rest_rate_tol²) on any axis is a slow
        turn, not a bias (a slow turn otherwise looks like rest, and the zero-rate update
        would take its rate for a bias). Dimensionless, 0 = no gate.
    rest_rate_tol : float
        The rate, rad/s, tolerated in that gate on top of the bias uncertainty (default
        0.5 °/s): once the bias is known, a steady turn faster than rest_gate × rest_rate_tol
        = 2 °/s is a turn, not a bias (tested).
    motion_bias_std : float
        Rad/s (default 0.3 °/s). The zero-rate update measures the bias at zero rate; in
        motion the gyroscope's rate-dependent errors (scale factor and its asymmetry,
        g-sensitivity) make the bias that fits the data differ from it. When motion
        resumes after rest, this variance is added to the bias states, so that the filter
        learns the bias of the motion instead of holding on to the one of the rest. 0 = off.
    motion_bias_memory_s : float
        Seconds (default 10). When a rest begins after at least this much motion, the
        filter keeps the offset between the bias it learnt in that motion and the bias
        measured at the rest before it; when motion resumes after the next rest, the bias
        estimate starts from the new rest bias plus that offset instead of the rest bias
        alone (``motion_bias_std`` is still added). It matters on recordings with breaks:
        the filter need not learn the offset again after every rest. Each axis of the
        offset is clipped to 3 × ``motion_bias_std`` (a larger one is more likely a
        misestimate than the sensor; with ``motion_bias_std`` = 0 the memory does nothing).
        0 = off.
    rest_gate_bias_max : float
        The bias standard deviation used in that gate is capped at this, rad/s (default
        6 °/s): right after a cold start, when the bias is still uncertain by the full
        prior, a steady rate up to about ``rest_gate`` × 6 = 24 °/s is taken for a bias and
        a faster one for a turn. 0 = no cap. It matters only with a prior wider than 6 °/s
        (the default prior is 3 °/s): with 20 °/s and no cap a steady 30 °/s turn from a cold
        start is taken for a bias (tested).
    rest_acc_drift : float
        Rest detection, m/s²: a still period ends when the accelerometer's low-pass has
        moved by more than this since it began (a slow turn across gravity, or a slow translation; 0.02
        m/s² is 0.12° of tilt). 0 = off.
    rest_acc_r2 : float
        Accelerometer variance at rest, (m/s²)²·s with ``rate_independent``: at rest the
        accelerometer sees gravity alone, so the raw sample is the measurement, trusted
        more than the low-pass in motion (0.01 against ``r_acc2`` 0.125); a tilt error
        picked up before rest was detected then decays in seconds. 0 = treat rest like
        motion.
    q_scale2 : float
        Extra DCM process noise for gyroscope scale-factor and misalignment errors, which
        grow with the rate: Q_cc += h·q_scale2·|ω̂|² (dimensionless²·s). 0 = off (paper).
    lowpass_bias_coupling : bool
        Model how the carried accelerometer low-pass depends on the bias estimate (it is
        turned with ω − b̂). The filter tracks the sensitivity S = ∂m/∂b̂ of the low-pass
        m (gravity part: S⁻ = A·S − h·g0·[c]×, then S·(1 − k) as new samples enter with
        gain k), updates with H = [I, −S/g0] instead of [I 0], and when the bias estimate
        changes by Δb moves m by S·Δb, as if it had been turned with the new bias all
        along. Without it the low-pass keeps the error of a wrong bias for τ seconds
        after the bias is learned, and the update misreads the delay. Matters after a
        cold start in motion with a large bias. Only with ``acc_lowpass_s`` > 0.
    gyr_scale_std : float
        Prior standard deviation of each gyroscope axis's scale-factor error (fraction:
        0.01 = 1 %). Above 0 the filter has three more states k, the rate is taken as
        ω̂ = (1 − k)·(g − b̂) per axis, and k is learnt from how the tilt corrections follow
        the rate (with the coupled low-pass, through S_k = ∂m/∂k as for the bias). 0 = the
        six-state filter (paper; also about 30 % faster). Default 0.005: consumer MEMS
        gyroscopes are specified to ±1–3 % before calibration, BROAD's calibrated one reads
        0.2–0.4 % low; a wider prior learns faster but lets k absorb other errors (timing,
        misalignment) on some recordings (``docs/accuracy.md``).
    q_gyr_scale2 : float
        Random walk of the scale errors, 1/s (1/s² per sample without
        ``rate_independent``); 0 = constant scale errors (default: the scale of a MEMS
        gyroscope drifts with temperature far more slowly than a recording lasts).
    bias_hold : float
        Fraction (0–1, default 1) of the accelerometer update's correction of the bias and
        scale states that is taken back in motion while the accelerometer does not follow
        gravity. The bias is learnt from how the accelerometer direction drifts against
        the gyroscope's prediction; that is a bias only if the accelerometer shows gravity.
        A vehicle in a turn (centripetal acceleration fixed in the body) or a multirotor
        (thrust along its z axis whatever its tilt) shows a direction that does not move
        as the gyroscope turns gravity, and a bias learnt from it is invented (6–12 °/s
        on real robots). Following is measured from the data: the rate at which the
        accelerometer direction moves (measured, d) against the rate the gyroscope
        predicts for a world-fixed direction (p), over windows of at least 20 ms (so that
        noise and vibration at high rates average out), low-passed over ``follow_s``:
        κ = ⟨d·p⟩/⟨|p|²⟩ is 1 when it follows, 0 when it stays put (noise and
        acceleration average out of the product), and the weight w = clip(κ, 0, 1) ·
        D/(D + ``hold_tilt_rate``²), D = ⟨|p|²⟩, also asks that it turns fast enough to be
        told from acceleration. The fraction taken back is bias_hold · (1 − w); once a rest
        has measured the bias it is faded by vb/(vb + ``hold_bias_std``²), vb the mean bias
        variance (the bias is then known, and an invented one stays within its small
        uncertainty; learning in motion alone does not fade the hold). The covariance is
        updated for the gain actually used (P_xx += f² K_x S K_xᵀ, the Joseph form of it),
        so the filter stays honest about what it has not learnt. 0 = off (paper).
    hold_tilt_rate : float
        Rad/s (default 10 °/s): see ``bias_hold``. 0 = the rate condition off.
    hold_bias_std : float
        Rad/s (default 1 °/s): see ``bias_hold``. 0 = no fade.
    follow_s : float
        Seconds (default 10), the averaging time of κ and D: longer than one manoeuvre, so
        that a turn or a tilt does not count as following by itself.
    """

    g0: float = 9.8189
    q_dcm2: float = 1e-5
    q_bias2: float = 4e-7
    r_acc2: float = 0.06
    r_acc2_still: float = 0.25
    r_still_rate: float = 1.5
    r_still_bias_std: float = math.radians(1.0)
    r_a2: float = 0.0
    p_dcm2_init: float = 1.0**2
    p_bias2_init: float = math.radians(3.0)**2
    x0: tuple[float, float, float, float, float, float] = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    yaw_method: YawMethod = "row"
    joseph: bool = False
    s_clamp: float = 0.0
    p_increment: float = 0.0
    prediction: Prediction = "exact"
    rate_independent: bool = True
    acc_lowpass_s: float = 1.75
    rest_gyr_thresh: float = math.radians(2.0)
    rest_acc_thresh: float = 0.2
    rest_min_s: float = 1.5
    rest_bias_r2: float = 1e-4
    rest_lowpass_s: float = 0.5
    q_scale2: float = 1e-5
    rest_gate: float = 4.0
    rest_rate_tol: float = math.radians(0.5)
    rest_acc_drift: float = 0.02
    rest_acc_r2: float = 0.01
    p_dcm2_accel_init: float = 0.0025
    lowpass_bias_coupling: bool = True
    rest_gate_bias_max: float = math.radians(6.0)
    motion_bias_std: float = math.radians(0.3)
    gyr_scale_std: float = 0.005
    q_gyr_scale2: float = 0.0
    motion_bias_memory_s: float = 10.0
    bias_hold: float = 1.0
    hold_tilt_rate: float = math.radians(10.0)
    hold_bias_std: float = math.radians(1.0)
    follow_s: float = 10.0

    def __post_init__(self) -> None:
        try:
            x0 = tuple(float(v) for v in self.x0)
        except (TypeError, ValueError):
            raise InputError(f"Params.x0 must be 6 finite numbers, got {self.x0!r}") from None
        object.__setattr__(self, "x0", x0)
        if len(x0) != 6 or not all(math.isfinite(v) for v in x0):
            raise InputError(f"Params.x0 must be 6 finite numbers, got {self.x0!r}")
        if math.sqrt(sum(v * v for v in x0[:3])) == 0.0:
            raise InputError("Params.x0: the DCM vector (first three entries) must not be zero")
        if max(abs(v) for v in x0[3:]) > 100.0:
            raise InputError(f"Params.x0: initial biases must be within ±100 rad/s, got {x0[3:]!r}")
        for name in BOOL_FIELDS:
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise InputError(f"Params.{name} must be True or False, got {v!r}")
        for name in POSITIVE + NON_NEGATIVE:
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(v):
                raise InputError(f"Params.{name} must be a finite number, got {v!r}")
            if name in POSITIVE and v <= 0:
                raise InputError(f"Params.{name} must be > 0, got {v!r}")
            if v < 0:
                raise InputError(f"Params.{name} must be >= 0, got {v!r}")
            lo, hi = RANGES.get(name, (0.0, UPPER))
            if not lo <= v <= hi:
                raise InputError(f"Params.{name} must be between {lo:g} and {hi:g}, got {v!r}")
        if self.prediction not in ("first_order", "exact"):
            raise InputError(f"Params.prediction must be 'first_order' or 'exact', got {self.prediction!r}")
        if self.yaw_method not in ("published", "row"):
            raise InputError(f"Params.yaw_method must be 'published' or 'row', got {self.yaw_method!r}")

    @classmethod
    def paper(cls) -> "Params":
        """The published filter exactly: Table 1 values, MATLAB original, no safeguards
        (:data:`PAPER` holds the value of every field)."""
        return cls(**{k: v for k, v in PAPER.items() if v is not INACTIVE})

    @classmethod
    def cpp(cls) -> "Params":
        """The authors' later microcontroller C++: paper values plus its float32 safeguards."""
        return dataclasses.replace(cls.paper(), s_clamp=1e-8, p_increment=1e-10)

    def to_dict(self) -> dict:
        """The fields as plain JSON-able values."""
        d = dataclasses.asdict(self)
        d["x0"] = list(self.x0)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Params":
        """Parameters from :meth:`to_dict` output; fields not given keep the defaults of ``Params()``."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**d)

    def save(self, path, **extra) -> None:
        """Write the parameters as JSON: ``{"format": "dcmimu-params", "version": 1, "params": {...}}``
        plus any ``extra`` keys (e.g. what a tuning fitted and on which trials)."""
        import json

        doc = dict(format=FILE_FORMAT, version=FILE_VERSION, params=self.to_dict(), **extra)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=1)

    @classmethod
    def load(cls, path) -> "Params":
        """Parameters from a file of :meth:`save`; also the older layouts: a plain JSON object of
        fields, or one with the fields under "params" (fields not given keep their defaults)."""
        import json

        try:
            with open(path, encoding="utf-8") as fh:
                d = json.load(fh)
        except OSError as exc:
            raise InputError(f"{path}: cannot read ({exc.strerror})") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc})") from None
        if isinstance(d, dict) and d.get("format", FILE_FORMAT) != FILE_FORMAT:
            raise InputError(f"{path}: a {d.get('format')!r} file, not dcmimu parameters")
        if isinstance(d, dict) and int(d.get("version", FILE_VERSION)) > FILE_VERSION:
            raise InputError(f"{path}: parameters file version {d['version']} is newer than this dcmimu reads "
                             f"({FILE_VERSION}); update dcmimu")
        d = d.get("params", d) if isinstance(d, dict) else d
        if not isinstance(d, dict):
            raise InputError(f"{path}: expected a JSON object of parameters")
        d = {k: v for k, v in d.items() if k not in ("format", "version")}
        try:
            return cls.from_dict(d)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: {exc}") from None

    def replace(self, **changes: object) -> "Params":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_array(self) -> np.ndarray:
        """The kernel's configuration vector (internal; its layout is declared in
        :mod:`dcmimu._kernels.layout`)."""
        return np.array(_layout.pack(self))


#: A field that does nothing in the published filter because the option it belongs to is
#: switched off there (it keeps its default in :meth:`Params.paper`).
INACTIVE = object()

#: The published filter, field by field. Every field of Params must be here: a new option
#: states its paper value (normally "off") or INACTIVE, or a test fails.
PAPER = dict(
    g0=9.8189, q_dcm2=0.1**2, q_bias2=0.0001**2, r_acc2=0.5**2, r_a2=10.0**2, p_dcm2_init=1.0**2,
    p_bias2_init=0.1**2, x0=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0), yaw_method="published", joseph=True, s_clamp=0.0,
    p_increment=0.0, prediction="first_order", rate_independent=False,
    # options that are off in the paper
    acc_lowpass_s=0.0, lowpass_bias_coupling=False, rest_gyr_thresh=0.0, q_scale2=0.0, p_dcm2_accel_init=0.0,
    motion_bias_std=0.0, gyr_scale_std=0.0, motion_bias_memory_s=0.0, r_acc2_still=0.0, bias_hold=0.0,
    # parts of options that are off
    r_still_rate=INACTIVE, r_still_bias_std=INACTIVE, rest_acc_thresh=INACTIVE, rest_min_s=INACTIVE,
    rest_bias_r2=INACTIVE, rest_lowpass_s=INACTIVE, rest_gate=INACTIVE, rest_rate_tol=INACTIVE,
    rest_acc_drift=INACTIVE, rest_acc_r2=INACTIVE, rest_gate_bias_max=INACTIVE, q_gyr_scale2=INACTIVE,
    hold_tilt_rate=INACTIVE, hold_bias_std=INACTIVE, follow_s=INACTIVE,
)
