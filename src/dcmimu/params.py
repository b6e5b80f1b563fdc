"""Filter parameters of DCM-IMU (Hyyti & Visala 2015, Table 1).

:class:`Params` holds the published filter's numbers as plain fields and every option the
paper does not have as a small frozen group (:class:`LowPass`, :class:`SlowTurn`, :class:`Sustained`,
:class:`Rest`, :class:`MotionBias`, :class:`GyrScale`, :class:`BiasHold`, :class:`SlowInnovation`, :class:`Start`). A group that is
``None`` is off, so :meth:`Params.paper` is "every group off" by construction. Units are SI.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import ClassVar, Literal, Optional

import numpy as np

from dcmimu._kernels import layout as _layout
from dcmimu.errors import InputError

YawMethod = Literal["published", "row"]
Prediction = Literal["first_order", "exact"]

#: Every number is at most UPPER: far beyond any sensible value (the largest defaults are
#: O(10)), and small enough that the arithmetic stays finite; some have tighter ranges.
UPPER = 1e6

FILE_FORMAT = "dcmimu-params"
#: Version 2: the options as groups (an object, or null = off). Version 1 (flat fields) still loads.
FILE_VERSION = 2


def _check(owner: str, obj, positive=(), non_negative=(), bools=(), ranges=None) -> None:
    """Validate numeric and bool fields of a frozen dataclass (InputError naming ``owner.field``)."""
    ranges = ranges or {}
    for name in bools:
        v = getattr(obj, name)
        if not isinstance(v, (bool, np.bool_)):
            raise InputError(f"{owner}.{name} must be True or False, got {v!r}")
    for name in tuple(positive) + tuple(non_negative):
        v = getattr(obj, name)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(v):
            raise InputError(f"{owner}.{name} must be a finite number, got {v!r}")
        if name in positive and v <= 0:
            raise InputError(f"{owner}.{name} must be > 0, got {v!r}")
        if v < 0:
            raise InputError(f"{owner}.{name} must be >= 0, got {v!r}")
        lo, hi = ranges.get(name, (0.0, UPPER))
        if not lo <= v <= hi:
            raise InputError(f"{owner}.{name} must be between {lo:g} and {hi:g}, got {v!r}")


class _Group:
    """Shared behaviour of the option groups: validation, ``replace`` and the values that
    mean "off" in the kernel (used when the group is None)."""

    #: Field values that switch the option off in the kernel's configuration.
    OFF: ClassVar[dict] = {}
    #: The field whose OFF value meant "off" in the flat fields of version-1 files.
    SWITCH: ClassVar[str] = ""
    POSITIVE: ClassVar[tuple] = ()
    NON_NEGATIVE: ClassVar[tuple] = ()
    BOOLS: ClassVar[tuple] = ()
    RANGES: ClassVar[dict] = {}

    def __post_init__(self) -> None:
        _check(f"{type(self).__name__}", self, self.POSITIVE, self.NON_NEGATIVE, self.BOOLS, self.RANGES)

    def replace(self, **changes: object):
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def off_values(cls) -> dict:
        """The kernel's view of the group when it is None: the defaults with the switch off."""
        return {**{f.name: f.default for f in dataclasses.fields(cls)}, **cls.OFF}


@dataclass(frozen=True)
class LowPass(_Group):
    """The accelerometer low-pass carried along by the gyroscope (paper: none).

    Attributes
    ----------
    tau_s : float
        Time constant, s (default 1.75). The low-pass is turned by the gyroscope between
        samples, so it stays expressed in the current sensor frame, and the update uses it
        instead of the raw sample. Non-gravitational acceleration averages out over it (its
        mean over τ is the velocity change over τ divided by τ); rotation does not blur it.
    bias_coupling : bool
        Model how the low-pass depends on the bias estimate (it is turned with ω − b̂). The
        filter tracks the sensitivity S = ∂m/∂b̂ of the low-pass m (gravity part: S⁻ = A·S −
        h·g0·[c]×, then S·(1 − k) as new samples enter with gain k), updates with H = [I,
        −S/g0] instead of [I 0], and when the bias estimate changes by Δb moves m by S·Δb, as
        if it had been turned with the new bias all along. Without it the low-pass keeps the
        error of a wrong bias for τ seconds after the bias is learnt, and the update misreads
        the delay. Matters after a cold start in motion with a large bias.
    fill_follow : bool
        While the low-pass fills (its weight W = 1 − e^(−t/τ) below 1) the update's variance is
        R/W: the early mean of few samples is noisier. For white noise that penalty is not
        needed (each step brings as much new data into the mean as its weight has grown), and
        it slows the learning of a bias from motion; it is there for what does not average out
        early, a vehicle's acceleration in its first seconds of driving. With ``fill_follow``
        the variance is R/(W + (1 − W)·o), o the openness of the bias hold (1 − the hold's
        1 − w ramp, :class:`BiasHold`): waived as far as the accelerometer is shown to follow
        gravity (default True; R/W when False or without the hold). BROAD from motion with
        +2 / +7 °/s: 0.796 / 2.046° → 0.768 / 1.903°; the simulated handhelds from motion
        better too; the bags, vehicles and multirotors (o below 0.35 there) unchanged but for
        the Jackal's largest |b| 0.41 → 0.42 °/s (ablation row "R/W while the low-pass fills
        (before)"). Waived whatever o (a kernel experiment), BROAD gained as much but the Jackal
        learnt 0.61 °/s of bias in its first 2 s.
    """

    tau_s: float = 1.75
    bias_coupling: bool = True
    fill_follow: bool = True

    SWITCH: ClassVar[str] = "tau_s"
    OFF: ClassVar[dict] = dict(tau_s=0.0, bias_coupling=False, fill_follow=False)
    POSITIVE: ClassVar[tuple] = ("tau_s",)
    BOOLS: ClassVar[tuple] = ("bias_coupling", "fill_follow")


@dataclass(frozen=True)
class SlowTurn(_Group):
    """Extra accelerometer variance while the sensor turns slowly (paper: a constant R).

    Added to R as ``r_acc2 / (1 + |ω̂|²/rate²)``. While the sensor hardly turns, a slow linear
    acceleration that the low-pass lets through looks exactly like a tilt (or, over time, like
    a gyroscope bias), so the update should lean on the gyroscope; once it turns, the
    gyroscope's rate-proportional errors (scale, misalignment, timing) grow and the low-passed
    accelerometer direction moves through the sensor frame, so the update leans on the
    accelerometer. With the defaults R falls from 0.31 to ``Params.r_acc2`` = 0.06 as the
    rate rises.

    Attributes
    ----------
    r_acc2 : float
        The extra variance at zero rate, (m/s²)²·s like ``Params.r_acc2`` (default 0.25).
    rate : float
        Rate at which the extra variance has halved, rad/s (default 1.5 rad/s, 86 °/s).
    bias_std : float
        Rad/s (default 1 °/s). Leaning on the gyroscope pays only once its bias is known: the
        extra variance is multiplied by 1 / (1 + σ_b²/bias_std²), σ_b² the mean bias variance,
        so that after a cold start in motion with a large unknown bias the accelerometer keeps
        its weight until the bias is learnt. 0 = not faded.
    """

    r_acc2: float = 0.25
    rate: float = 1.5
    bias_std: float = math.radians(1.0)

    SWITCH: ClassVar[str] = "r_acc2"
    OFF: ClassVar[dict] = dict(r_acc2=0.0)
    POSITIVE: ClassVar[tuple] = ("r_acc2", "rate")
    NON_NEGATIVE: ClassVar[tuple] = ("bias_std",)
    RANGES: ClassVar[dict] = {"r_acc2": (0.0, 1e4)}


@dataclass(frozen=True)
class Rest(_Group):
    """Rest detection and the zero-rate update (paper: none).

    At rest when the gyroscope and the accelerometer stay within ``gyr_thresh`` and
    ``acc_thresh`` of their low-passes (time constant ``lowpass_s``; the squared deviations
    low-passed as well, so that white noise alone does not interrupt rest) for ``min_s``
    seconds. At rest the low-passed gyroscope measures the bias directly. Thresholds on
    deviations, not on |ω|, so a large constant bias does not hide rest.

    Attributes
    ----------
    gyr_thresh : float
        Gyroscope deviation threshold, rad/s (default 2 °/s).
    acc_thresh : float
        Accelerometer deviation threshold, m/s² (default 4). High on purpose: a vehicle or a
        drone standing with its engine or motors running vibrates by 0.5–2 m/s² RMS, and is at
        rest all the same; whether the accelerometer's direction stays put is ``acc_drift``'s
        test, on the low-pass, which the vibration does not move.
    min_s : float
        Time still before rest, s (default 1.5).
    bias_r2 : float
        Variance of the zero-rate measurement, (rad/s)²·s with ``rate_independent`` (default 1e-4).
    lowpass_s : float
        Time constant of the rest-detection low-passes, s (default 0.5).
    gate : float
        A steady low-passed rate that differs from the bias estimate by more than ``gate`` ·
        √(bias variance + rate_tol²) on any axis is a slow turn, not a bias (a slow turn
        otherwise looks like rest, and the zero-rate update would take its rate for a bias).
        Dimensionless (default 4), 0 = no gate.
    rate_tol : float
        The rate tolerated in that gate on top of the bias uncertainty, rad/s (default 0.5 °/s):
        once the bias is known, a steady turn faster than gate × rate_tol = 2 °/s is a turn.
    gate_bias_max : float
        The bias standard deviation used in the gate is capped at this, rad/s (default 6 °/s),
        0 = no cap. It matters only with a bias prior wider than 6 °/s (the default is 3 °/s):
        with 20 °/s and no cap a steady 30 °/s turn from a cold start is taken for a bias.
    acc_drift : float
        A still period ends when the accelerometer's low-pass has moved by more than this since
        it began, m/s², on a quiet accelerometer (default 0.02, 0.12° of tilt: a slow turn
        across gravity, or a slow translation). 0 = off.
    drift_per_vibration : float
        What ``acc_drift`` grows by per m/s² of vibration, the RMS deviation beyond a quiet
        accelerometer's ``quiet_acc`` (default 0.6; 0 = none). At 30–50 Hz engine and motor
        vibration aliases to a few hertz, which the 0.5 s low-pass lets through: a vehicle
        standing with 0.5 m/s² of vibration moves it by about 0.1 m/s², and would never be at
        rest with 0.02.
    drift_noise : float
        The low-pass's own noise allowed in that test, in standard deviations (default 2; 0 =
        none): the tolerance is at least √(acc_drift² + drift_noise²·σ²), σ² = 2·k/(2 − k)·d²
        the variance of the difference of two low-pass values (k its gain per sample, d² the
        accelerometer's mean squared deviation, up to ``quiet_acc``²). That noise grows as the
        rate falls: at 286 Hz it is 0.008 m/s² on BROAD, at 95 Hz 0.014, and 0.02 alone broke
        BROAD's long still periods into pieces at 143 Hz and below (heading 2.47° → 1.88° at
        95 Hz, 1.83° → 1.82° at 286 Hz; the simulated acceleration test 0.21° → 0.22°).
    acc_r2 : float
        Accelerometer variance at rest, (m/s²)²·s with ``rate_independent`` (default 0.01): at
        rest the accelerometer sees gravity alone, so the raw sample is the measurement, trusted
        more than the low-pass in motion; a tilt error picked up before rest was detected then
        decays in seconds. 0 = treat rest like motion.
    quiet_acc : float
        The raw sample is used so only while the accelerometer's deviation stays below this, m/s²
        (default 0.2): a vibrating accelerometer (or one in a translation that passes for
        still) sees more than gravity, and is then taken as in motion. Also the deviation up to
        which it counts as quiet for ``drift_per_vibration``.
    vertical_s : float
        The zero-rate update measures the bias component along c (the rate about the vertical)
        only once the still period has lasted this long, s (default 8; 0 = from the start of
        rest). A steady turn about the vertical (a robot turning on the spot) leaves the
        accelerometer as it is, so a still period cannot tell it from a bias; a turn ends,
        a bias does not. Not before the sensor has moved (a still start, or one that only
        vibrated, its low-passed rate unmoved: no turn can have begun there), so a recording
        that begins at rest learns it at once. The
        components across c are checked by ``acc_drift`` (a turn about a horizontal axis moves
        the accelerometer) and are measured from the start of rest.
    quiet_gyr : float
        Rad/s (default 0.5 °/s; 0 = off, ``bias_r2`` always). ``bias_r2`` is the variance of a
        still period in which the gyroscope still moves: a vehicle standing with its engine on,
        a hand, a robot that drives straight, where the low-passed rate is off the bias by
        what the sensor still does. Where the gyroscope's deviation about its low-pass (RMS, the
        rest detector's) is below ``quiet_gyr``, the sensor does nothing but noise, and the
        variance is ``bias_r2`` · (deviation / ``quiet_gyr``)², down to ``quiet_min`` ·
        ``bias_r2``. With ``bias_r2`` alone, a 2 s rest left the bias uncertain by 0.7 °/s, and
        in the motion after it the bias took up the gyroscope's scale errors: 6.1 → 2.4 °/min of
        heading drift on the simulated consumer handhelds (other draws, ``benchmarks/platforms.py
        --seeds 1,2,3``), and the vehicles, whose first straight passes for a rest, gained too.
    quiet_min : float
        The smallest fraction of ``bias_r2`` that a quiet rest gets, in (0, 1] (default 0.1:
        the bias known to 0.18 °/s after 1 s of rest and 0.06 °/s after 10 s).
    start_tilt : float
        Rad/s (default 2 °/s; 0 = off, as before). A recording that begins with the sensor held
        "still" in a hand begins tilting by a degree or two a second. In a still start the drift
        test takes its reference after one ``lowpass_s`` (three before, which left it nothing
        to act on before ``min_s``, so such a start passed for a quiet rest and its rate was
        learnt as bias with that rest's confidence), with 1.5 times its tolerance for the
        younger reference. A tilt it then finds that is slower than ``start_tilt`` (the rate
        the accelerometer's drift shows over the still period) does not end the still period:
        the zero-rate update takes that rate as the error of the low-passed gyroscope, which
        all its samples share (variance ``bias_r2`` plus the rate² times the samples so far),
        so the start measures a consumer part's offset of several °/s to about that rate and
        no better. A faster tilt, or any tilt after the sensor has moved, ends it as before.
        The rate is the larger of the drift's average since the reference and its rate over
        the last ``lowpass_s``, so that a translation (whose drift jumps) is not taken for a
        slow tilt. A phone held in a hand while its carrier stands, then walks
        (``benchmarks/tilting_start.py``: the walker with ``still_start=False``): mean
        inclination 1.82° → 1.36°; a consumer part's vertical offset is then learnt less well
        (bias error after 10 s up to 2.8 °/s, its offset being 5). BROAD and the shared bags
        unchanged (docs/accuracy.md).
    """

    gyr_thresh: float = math.radians(2.0)
    acc_thresh: float = 4.0
    min_s: float = 1.5
    bias_r2: float = 1e-4
    lowpass_s: float = 0.5
    gate: float = 4.0
    rate_tol: float = math.radians(0.5)
    gate_bias_max: float = math.radians(6.0)
    acc_drift: float = 0.02
    drift_per_vibration: float = 0.6
    drift_noise: float = 2.0
    acc_r2: float = 0.01
    quiet_acc: float = 0.2
    vertical_s: float = 8.0
    quiet_gyr: float = math.radians(0.5)
    quiet_min: float = 0.1
    start_tilt: float = math.radians(2.0)

    SWITCH: ClassVar[str] = "gyr_thresh"
    OFF: ClassVar[dict] = dict(gyr_thresh=0.0)
    POSITIVE: ClassVar[tuple] = ("gyr_thresh", "bias_r2", "lowpass_s", "quiet_min")
    NON_NEGATIVE: ClassVar[tuple] = ("acc_thresh", "min_s", "gate", "rate_tol", "gate_bias_max", "acc_drift",
                                     "drift_per_vibration", "drift_noise", "acc_r2", "quiet_acc", "vertical_s",
                                     "quiet_gyr", "start_tilt")
    RANGES: ClassVar[dict] = {"quiet_min": (0.0, 1.0)}


@dataclass(frozen=True)
class MotionBias(_Group):
    """The bias of motion after a rest (paper: none; needs :class:`Rest`).

    Attributes
    ----------
    std : float
        Rad/s (default 0.2 °/s). The zero-rate update measures the bias at zero rate; in motion
        the gyroscope's rate-dependent errors (scale factor and its asymmetry, g-sensitivity)
        make the bias that fits the data differ from it. When motion resumes after rest, std²
        is added to the bias variance, so that the filter learns the bias of the motion
        instead of holding on to the one of the rest. On BROAD, measured against its optical
        reference, that change is 0.17 °/s RMS per axis (``benchmarks/motion_bias.py``). A
        larger std lets the bias also take up what the motion puts into the update that is not
        a bias: 0.3 °/s (before) gave the simulated vehicles a bias error above 0.3 °/s in 14
        of 120 cases (their turns and braking), and a hand-held consumer part the scale errors
        (ablation row "motion-bias std 0.3 deg/s (before)").
    memory_s : float
        Seconds (default 10). When a rest begins after at least this much motion, the filter
        keeps the offset between the bias it learnt in that motion and the bias measured at
        the rest before it; when motion resumes after the next rest, the bias estimate starts
        from the new rest bias plus that offset. Each axis of the offset is clipped to 3·std.
        It matters on recordings with breaks. 0 = no memory.
    memory_follow : bool
        Keep the offset only as far as the bias hold (:class:`BiasHold`) is open when the rest
        begins, i.e. as far as the accelerometer was shown to follow gravity in that motion
        (default True; no effect without the hold). The offset is then a bias the motion's
        tilt corrections supported. A vehicle's or a multirotor's accelerometer does not follow
        gravity, and what the bias learnt in its motion is mostly its sustained accelerations:
        kept and re-applied at every start after a stop, it came back as 0.3–1.2 °/s of bias
        error on the simulated vehicles (``benchmarks/platforms.py``, row "memory kept whole").
    """

    std: float = math.radians(0.2)
    memory_s: float = 10.0
    memory_follow: bool = True

    SWITCH: ClassVar[str] = "std"
    OFF: ClassVar[dict] = dict(std=0.0, memory_s=0.0)
    POSITIVE: ClassVar[tuple] = ("std",)
    NON_NEGATIVE: ClassVar[tuple] = ("memory_s",)
    BOOLS: ClassVar[tuple] = ("memory_follow",)


@dataclass(frozen=True)
class GyrScale(_Group):
    """Three more states: the gyroscope's scale-factor errors k (paper: the 6-state filter).

    The rate is taken as ω̂ = (1 − k)·(g − b̂) per axis, and k is learnt from how the tilt
    corrections follow the rate (with the coupled low-pass, through S_k = ∂m/∂k as for the
    bias). Without it the filter is about 30 % faster.

    Attributes
    ----------
    std : float
        Prior standard deviation of each axis's scale error, a fraction (default 0.0075).
        Consumer MEMS gyroscopes are specified to ±1–3 % before calibration (an MPU-6050:
        ±3 %), BROAD's calibrated one reads 0.2–0.4 % low; 0.75 % is between the two. A wider
        prior learns faster but lets k absorb other errors (timing, misalignment) on some
        recordings: from 0.5 % to 0.75 % BROAD's trial 32 goes from 0.41° to 0.42° and the
        smoother from 1.005 to 1.015 × offline VQF, at 1 % to 0.45° and 1.03 ×
        (``docs/accuracy.md``).
    q2 : float
        Random walk of the scale errors, 1/s (1/s² per sample without ``rate_independent``);
        0 = constant (default: a MEMS gyroscope's scale drifts with temperature far more
        slowly than a recording lasts).
    """

    std: float = 0.0075
    q2: float = 0.0

    SWITCH: ClassVar[str] = "std"
    OFF: ClassVar[dict] = dict(std=0.0)
    POSITIVE: ClassVar[tuple] = ("std",)
    NON_NEGATIVE: ClassVar[tuple] = ("q2",)
    RANGES: ClassVar[dict] = {"std": (0.0, 0.5)}


@dataclass(frozen=True)
class BiasHold(_Group):
    """Hold the bias while the accelerometer does not follow gravity (paper: none).

    The bias is learnt from how the accelerometer direction drifts against the gyroscope's
    prediction; that is a bias only if the accelerometer shows gravity. A vehicle in a turn
    (centripetal acceleration fixed in the body) or a multirotor (thrust along its z axis
    whatever its tilt) shows a direction that does not move as the gyroscope turns gravity,
    and a bias learnt from it is invented (6–12 °/s on real robots). Following is measured
    from the data: the rate at which the accelerometer direction moves (d) against the rate
    the gyroscope predicts for a world-fixed direction (p), over windows of at least 20 ms,
    low-passed over ``follow_s``: κ = ⟨d·p⟩/⟨|p|²⟩ is 1 when it follows, 0 when it stays put,
    and w = clip(κ, 0, 1) · D/(D + tilt_rate²), D = ⟨|p|²⟩, also asks that it turns fast
    enough to be told from acceleration. The fraction of the update's bias and scale
    correction taken back is fraction · (1 − w); once a rest has measured the bias it is faded
    by vb/(vb + bias_std²), vb the mean bias variance. The covariance is updated for the gain
    actually used, so the filter stays honest about what it has not learnt.

    Attributes
    ----------
    fraction : float
        0–1 (default 1).
    tilt_rate : float
        Rad/s (default 10 °/s). 0 = the rate condition off.
    bias_std : float
        Rad/s (default 1 °/s). 0 = no fade. The fade is undone while the innovation varies
        slowly (:class:`SlowInnovation` ``hold_std``).
    horizontal : float
        0–1 (default 0.8): the part of the hold applied to the bias components across the
        gravity direction c (the horizontal ones); the component along c is held in full.
        A bias about the vertical turns the sensor about gravity and leaves the tilt alone, so
        the accelerometer sees it only through what the turn does to the low-pass, which is
        exactly what a vehicle's centripetal acceleration fakes. A horizontal bias tilts the
        estimate, and over long times the accelerometer shows that tilt (its mean is gravity
        once the velocity stops growing), so it is learnt on, at 1 − 0.8 = a fifth of the
        speed: over five times the averaging a vehicle's or a multirotor's accelerations
        average out, a bias does not (0.9, a tenth, before the slow-innovation variance kept
        a multirotor's thrust out of the tilt; 1 = the whole correction held alike).
    horizontal_fade : bool
        Once a rest has measured the bias, the share 1 − ``horizontal`` let through across c
        fades as the hold does, by vb/(vb + bias_std²) (default True; about 0.04 just after a
        rest). The leak is there to learn a horizontal bias nothing else measures; after a
        rest has measured it, what a vehicle's turns and braking leak through is acceleration.
        Simulated vehicles: worst bias error 0.40 → 0.34 °/s (seed 0), 0.57 → 0.41
        (held-out seeds); multirotors' inclination 3–7 % higher (0.4 × VQF's); handhelds and
        BROAD unchanged (ablation row "horizontal share kept after a rest"). Without a rest
        (and with it False) the share stays ``horizontal``.
    open_above : float
        The follow weight w from which the hold is open (default 0.7); it is full at
        open_above − 0.4 and ramps in between. w is an estimate over finite windows: a sensor
        whose accelerometer follows gravity (a hand, a body: w 0.7–0.98 on average on BROAD and
        the simulated handheld) still shows 1 − w of 0.02–0.3 from that estimate's own scatter
        and from moderate tilt rates, not from acceleration; vehicles and multirotors show w of
        0.02–0.06. The ramp sits in the gap between the two. 0 = the hold is 1 − w throughout
        (before).
    follow_s : float
        Seconds (default 10), the averaging time of κ and D: longer than one manoeuvre, so that
        a turn or a tilt does not count as following by itself. The averages are normalised by
        the weight of the data seen so far, so w is meaningful from the first windows on.
    noise_z : float
        κ is taken ``noise_z`` standard errors below its estimate (default 2; 0 = the estimate
        itself, before). Vibration moves the accelerometer direction from sample to sample by
        more than a tilt moves it over a window, and ⟨d·p⟩ scatters: a multirotor whose
        accelerometer sees 4–5 m/s² RMS from its motors showed κ between −1 and 1.4 in flight,
        the hold opened on that scatter, and the bias took up 2–3 °/s of the thrust (yaw change
        44–63° against VQF's 4–10°, ``benchmarks/platforms.py``, "vibrating" column). The
        direction's noise variance σ² per axis comes from its second differences turned by the
        gyroscope (a measured rotation and a smooth acceleration drop out), and the standard
        error of κ is √(2σ²·k/(2 − k)/D)/T for windows of T seconds low-passed with gain k.
        A quiet accelerometer (BROAD, a hand) is left almost as it was.
    """

    fraction: float = 1.0
    tilt_rate: float = math.radians(10.0)
    bias_std: float = math.radians(1.0)
    follow_s: float = 10.0
    horizontal: float = 0.8
    open_above: float = 0.7
    horizontal_fade: bool = True
    noise_z: float = 2.0

    SWITCH: ClassVar[str] = "fraction"
    OFF: ClassVar[dict] = dict(fraction=0.0)
    POSITIVE: ClassVar[tuple] = ("fraction", "follow_s")
    NON_NEGATIVE: ClassVar[tuple] = ("tilt_rate", "bias_std", "horizontal", "open_above", "noise_z")
    BOOLS: ClassVar[tuple] = ("horizontal_fade",)
    RANGES: ClassVar[dict] = {"fraction": (0.0, 1.0), "horizontal": (0.0, 1.0), "open_above": (0.0, 1.4)}


@dataclass(frozen=True)
class Sustained(_Group):
    """More accelerometer variance while a sustained acceleration shows (paper: none).

    A horizontal acceleration a (a vehicle's turn, braking; a multirotor accelerating)
    tilts the apparent vertical by about a/g0, and raises the specific force to
    √(g0² + a²), by about a²/(2·g0). The low-pass averages motion that comes and goes, so
    what is left of the excess in the measurement the update uses, low-passed again over
    ``tau_s``, is the sign of an acceleration that lasts. Beyond ``tol`` (what the sensor's
    own scale and offset errors explain) it gives a² = 2·g0·excess, and the measurement
    variance grows by ``r_s``·a². The excess does not depend on the attitude estimate, so
    a tilt error cannot inflate it (unlike the paper's adaptive term ``r_a2``, which a wrong
    bias feeds). With ``prediction="first_order"`` the carried low-pass lengthens as it is
    turned, and the excess takes that for acceleration: use it with the exact prediction.

    Attributes
    ----------
    r_s : float
        Seconds (default 3): variance per (m/s²)² of sustained acceleration, as a density
        ((m/s²)²·s, like ``Params.r_acc2``), about how long such an acceleration lasts.
    tol : float
        m/s² (default 0.2, 2 % of g: a consumer accelerometer's scale error).
    tau_s : float
        Time constant of the low-pass of the excess, s (default 3: a vehicle's turn or braking
        lasts seconds, a hand's or a body's motion reverses within about one; 1.75 s, the
        low-pass's own, let BROAD's fast translation count as sustained).
    """

    r_s: float = 3.0
    tol: float = 0.2
    tau_s: float = 3.0

    SWITCH: ClassVar[str] = "r_s"
    OFF: ClassVar[dict] = dict(r_s=0.0)
    POSITIVE: ClassVar[tuple] = ("r_s", "tau_s")
    NON_NEGATIVE: ClassVar[tuple] = ("tol",)


@dataclass(frozen=True)
class SlowInnovation(_Group):
    """More accelerometer variance while the accelerometer does not follow gravity and the
    update's innovation varies slowly (paper: none; needs ``bias_hold``, whose follow
    statistics it reads).

    A multirotor's accelerometer reads its thrust, along the body's z axis at any tilt; a
    vehicle in a turn reads its centripetal acceleration, fixed in the body. Where the
    accelerometer direction does not move as the gyroscope turns gravity (from the follow
    statistics of :class:`BiasHold`: u = (1 − κ)·D/(D + tilt_rate²) near 1), the innovation
    y = z/g0 − c of the update is acceleration, not the estimate's error. What of it the
    low-pass leaves at 0.1–1 Hz (a multirotor's tilting, a vehicle's loops) moves the
    estimate. Low-passed again, twice over ``smooth_s`` (second order: a hand's 1–3 Hz
    translation, BROAD's fast translation, falls off by 40 dB a decade), its variance v about
    its mean over ``tau_s`` raises R by ``r_s``·v·u. Where the accelerometer follows gravity
    (a hand, a body: κ ≈ 1) nothing is added: there the innovation is the estimate's own
    error (a wrong bias tilts it), and reading it as acceleration would lock the error in,
    the trap of the paper's r_a2.

    Attributes
    ----------
    r_s : float
        Seconds (default 3): variance (g0² units, as a density) per unit of v, about how long
        such an acceleration lasts.
    smooth_s : float
        Time constant of each of the two stages of the low-pass of the innovation, s
        (default 0.75).
    tau_s : float
        Time constant of its mean and variance, s (default 3).
    hold_std : float
        Rad (default 0.7°; 0 = off). v also keeps the bias hold from fading: the hold's fade
        after a rest (:class:`BiasHold` ``bias_std``) is undone by the fraction v/(v +
        hold_std²). The fade assumes that a bias the rest measured well is moved little by
        the updates in motion; that holds for zero-mean acceleration (a hand's translation,
        √v ≈ 0.4° on BROAD's fast translation), not for a sustained one (a vehicle's turns
        and braking, a multirotor's tilting: √v of 3–5°), whose innovation stays the same for
        seconds, just as a bias's would. Without it the simulated vehicles learnt 0.4–0.9 °/s
        of bias after their stops (``benchmarks/platforms.py``, row "hold fades at every
        sustained accel.").
    """

    r_s: float = 3.0
    smooth_s: float = 0.75
    tau_s: float = 3.0
    hold_std: float = math.radians(0.7)

    SWITCH: ClassVar[str] = "r_s"
    OFF: ClassVar[dict] = dict(r_s=0.0)
    POSITIVE: ClassVar[tuple] = ("r_s", "smooth_s", "tau_s")
    NON_NEGATIVE: ClassVar[tuple] = ("hold_std",)


@dataclass(frozen=True)
class Start(_Group):
    """The first half second (up to 2 s while the mean holds an acceleration): c from the mean
    of the accelerometer samples so far (paper: c from the first sample, then the update; needs
    ``lowpass``, whose mean it takes).

    One sample is a poor start where the sensor vibrates or moves: under a multirotor's motor
    vibration the first sample's direction is off by about 10°, and with its honest small
    variance (``Params.p_dcm2_accel_init``) the update needs about 2 s to undo that. For the
    first ``window_s`` seconds of accelerometer data, c is instead the accelerometer low-pass
    itself, the gyroscope-turned mean of every sample so far, m/|m| (its error falls as one
    over the square root of the samples), with the covariance of c reset to
    ``p_dcm2_accel_init`` at every step; after that the update takes over. Applies from the
    first sample (``init="accel"``) and again after a restart, not to a given ``x0`` nor to
    a continued state.

    Attributes
    ----------
    window_s : float
        Seconds of accelerometer data (default 0.5: at 30 Hz 15 samples, at 1 kHz 500). The
        mean must span the slowest motion it is to average out: vibration (≥ 20 Hz) averages
        out over any of these windows, but a hand's or a walker's acceleration (0.3–3 Hz; a
        step cycle at 1.8 Hz lasts 0.55 s) does not over 0.25 s. A recording that starts while
        the sensor is carried and turned then hands a c several degrees off to the update,
        and the bias takes up part of that error (simulated handheld started in motion,
        industrial part: inclination 0.66° at 0.25 s, 0.35° at 0.5 s, VQF 0.32°;
        ``benchmarks/platforms.py``). Longer windows keep the bias from being learnt
        meanwhile, and a large bias turns the older samples of the mean by a wrong angle
        (1.75° over 0.5 s at 7 °/s): BROAD from motion with +7 °/s 2.01° → 2.05° at 0.5 s,
        2.18° at 1 s.
    extend_s : float
        Seconds (default 2; 0 = never extended, as is a value not above ``window_s``). When
        ``window_s`` is up but the mean's magnitude still differs from ``Params.g0`` by more
        than ``norm_tol``, the window goes on, while that lasts and at most until ``extend_s``
        seconds of data. The mean then still holds an acceleration of at least that
        difference: a multirotor's thrust in a manoeuvre, which it turns with its body (the
        gyroscope-turned mean of its accelerometer spreads and shrinks), or a climb. Its
        direction is then off gravity by up to 20°. Started there, the update took seconds to
        undo that, and the bias took up part of it. Simulated multirotors logged in flight (from
        30 s on, seeds 0–2 at 30–1000 Hz): consumer inclination 4.9–7.3° → 4.4–6.6° (VQF
        5.0–7.5°), industrial 3.7–4.2° → 3.2–3.8° (VQF 3.0–4.0°) (``benchmarks/platforms.py``,
        column "in flight", row "no start extension"). A hand's, a vehicle's or a hovering
        multirotor's mean stays within 0.4 m/s² of g0, and their start is unchanged.
    norm_tol : float
        m/s² (default 0.4): what the accelerometer's own errors explain in the magnitude of a
        mean that is gravity alone. An uncalibrated consumer part's offsets of 20–40 mg and
        sensitivity of 2–3 % give 0.2–0.4 m/s². The simulated hands, vehicles and hovering
        multirotors and BROAD's trials show at most 0.38 m/s² after the 0.5 s window; the
        multirotors in flight 0.39–0.81. An accelerometer whose magnitude is off by more
        (a scale error beyond 4 %) extends every start; that is harmless at rest, and in
        motion costs less than the scale error itself (simulated handhelds with 5 %: within
        0.05° of no extension, except the consumer part logged in motion, 5.0° → 5.8°).
        Calibrate it (``dcmimu calibrate``) or raise ``norm_tol``.
    """

    window_s: float = 0.5
    extend_s: float = 2.0
    norm_tol: float = 0.4

    SWITCH: ClassVar[str] = "window_s"
    OFF: ClassVar[dict] = dict(window_s=0.0, extend_s=0.0)
    POSITIVE: ClassVar[tuple] = ("window_s",)
    NON_NEGATIVE: ClassVar[tuple] = ("extend_s", "norm_tol")
    RANGES: ClassVar[dict] = {"window_s": (0.0, 60.0), "extend_s": (0.0, 600.0), "norm_tol": (0.0, 100.0)}


#: The option groups: Params field -> group class.
GROUPS: dict[str, type] = dict(lowpass=LowPass, slow_turn=SlowTurn, sustained=Sustained, rest=Rest,
                               motion_bias=MotionBias, gyr_scale=GyrScale, bias_hold=BiasHold,
                               slow_innovation=SlowInnovation, start=Start)
#: Groups that work only with another: group -> (the group it needs, what it needs it for).
NEEDS: dict[str, tuple[str, str]] = {
    "motion_bias": ("rest", "needs rest detection"),
    "slow_innovation": ("bias_hold", "reads the follow statistics of the bias hold"),
    "start": ("lowpass", "takes the mean of the accelerometer low-pass"),
}

#: Groups added after version-2 files were first written that need another: a file without them
#: and with the group they need off loads with them off (there is nothing for them to work on).
ADDED_LATER = ("slow_innovation", "start")
#: Plain fields added after version-2 files were first written: a file of the published filter
#: (every group off) without them loads with their paper values.
PLAIN_ADDED_LATER = ("gyr_jump", "gap_s")

POSITIVE = ("g0", "q_dcm2", "r_acc2", "p_dcm2_init")
NON_NEGATIVE = ("q_bias2", "r_a2", "p_bias2_init", "s_clamp", "p_increment", "q_scale2", "p_dcm2_accel_init",
                "gyr_jump", "gap_s")
BOOL_FIELDS = ("joseph", "rate_independent")
RANGES = {
    "g0": (0.5, 100.0),            # m/s^2: from a small moon to far beyond Jupiter
    "p_dcm2_init": (0.0, 100.0),   # c is a unit vector
    "p_dcm2_accel_init": (0.0, 100.0),
    "p_bias2_init": (0.0, 1e4),    # (rad/s)^2
    "gap_s": (0.0, 1e5),           # s (the kernel's longest step)
    "gyr_jump": (0.0, 1e4),        # rad/s
}


@dataclass(frozen=True)
class Params:
    """Parameters of the DCM-IMU extended Kalman filter.

    ``Params()`` is the recommended filter: the published equations with the option groups
    that earned their place on real recordings (``docs/accuracy.md``). :meth:`paper` is the
    published filter exactly (Table 1, MATLAB original): every group None. :meth:`cpp` is the
    authors' later C++. Units are SI.

    Attributes
    ----------
    g0 : float
        Magnitude of gravity, m/s². Set the local value (default: Helsinki, as the paper).
    q_dcm2 : float
        DCM-state process noise. With ``rate_independent`` it is a spectral density,
        Q_cc = h·q_dcm2 (rad²/s): the gyroscope's angle random walk; the default 1e-5 is
        (0.18 °/s/√Hz)², above the white noise of MEMS gyroscopes (0.005–0.05 °/s/√Hz) to
        cover vibration and unmodelled errors; rate-proportional errors are ``q_scale2``. In
        the paper Q_cc = h²·q_dcm2 (1/s²), which makes the tuning depend on the sample rate.
    q_bias2 : float
        Bias process noise: Q_bb = h·q_bias2, (rad/s)²/s (paper: h²·q_bias2, (rad/s²)²).
    r_acc2 : float
        Constant part of the accelerometer measurement variance. With ``rate_independent``,
        R = (r_acc2 + r_a2·|a|)/h in (m/s²)²·s; in the paper R is per sample, (m/s²)².
    r_a2 : float
        Gain of the adaptive part, with |a| the non-gravitational acceleration in m/s²
        (m/s²·s, or m/s² per sample in the paper). With the low-pass on, |a| is what is left
        of it in the low-passed measurement.
    p_dcm2_init, p_bias2_init : float
        Initial variance of the DCM states (dimensionless) and of the biases, (rad/s)². The
        default bias prior is σ = 3 °/s: datasheets give worst cases of ±10 to ±40 °/s for
        consumer MEMS gyroscopes, but the parts people use sit mostly within a few °/s. A
        wider prior (it was 20 °/s) lets the bias absorb whatever acceleration the
        accelerometer shows in the first seconds of motion (6–12 °/s on robots and drones).
        At rest the zero-rate update measures the bias directly, whatever the prior (paper:
        0.1² (rad/s)², σ = 5.7 °/s).
    p_dcm2_accel_init : float
        Variance of the DCM states once c has been taken from the first accelerometer sample
        (``init="accel"``): that sample is off by the acceleration at that moment, about 0.05
        rad for the 0.5 m/s² of handheld motion, hence 0.0025. 0 = keep ``p_dcm2_init`` (paper).
    x0 : tuple of 6 floats
        Initial state (c1, c2, c3, b1, b2, b3), used with ``init="params"``; c is normalised,
        b in rad/s.
    yaw_method : {"published", "row"}
        "published" rebuilds two rows of the rotation matrix from the previous yaw and DCM
        vector every step (paper); "row" turns the first row of R like c (with the exact
        prediction: by the same rotation) and re-orthogonalises it against c.
    joseph : bool
        Joseph-form covariance update (paper). With H = [I 0] the standard form that
        ``Params()`` uses equals it to rounding in float64 (tested) and is cheaper. The update
        through the coupled low-pass is always in standard form; ``joseph`` then applies to
        the updates at rest.
    s_clamp : float
        Lower bound on the diagonal of S (units of g0²), 0 = off (C++: 1e-8).
    p_increment : float
        Added to P's diagonal every step, 0 = off (C++: 1e-10).
    prediction : {"first_order", "exact"}
        "first_order" is the paper's c⁻ = c + h(c × ω̂), whose length grows with the rotation
        per step; the update then reads that growth as tilt and bias. "exact" turns c by the
        rotation ω̂h exactly (Rodrigues).
    rate_independent : bool
        Noise parameters as densities (see q_dcm2, q_bias2, r_acc2): the same values work from
        50 Hz to 1 kHz.
    q_scale2 : float
        Extra DCM process noise for gyroscope scale-factor and misalignment errors, which grow
        with the rate: Q_cc += h·q_scale2·|ω̂|² (dimensionless²·s). 0 = off (paper).
    gyr_jump : float
        Rad/s (default 10, 573 °/s; 0 = off, paper). A gyroscope sample further than this from
        the last one taken is a glitch (a bus error, a full-scale spike of a ±1000 or ±2000 °/s
        part) and is skipped like a missing one, status 2; the next sample is taken whatever
        it reads, so a real jump of the rate costs one sample (its time goes to the next).
        One spike of 35 rad/s at 100 Hz turned c by 20°, and a vehicle, whose accelerometer
        the bias hold and the slow-innovation variance rightly distrust, was still 15° off
        40 s later (``tests/test_robustness.py``). The largest change between two samples on
        the shared recordings is 4.8 rad/s (BROAD's tapping trial, 286 Hz).
    gap_s : float
        Seconds (default 0.25; 0 = off, paper). A step longer than this is a gap in the log (a
        dropped connection, a paused logger, a run of missing gyroscope samples): the motion
        across it is unknown: the sample after it stands for its last ``gap_s`` seconds
        only. c is kept, its variance grown by the tilt the sensor may have made over the
        rest, the mean squared tilt rate times that time squared but no more than twice the
        tilt's recent spread (a vehicle stays level however long the gap, a hand does not);
        the accelerometer low-pass, the follow window and the still period begin again; the
        bias and scale estimates and their covariance are kept, and so is the yaw (unknown
        across the gap). Integrated over a gap instead, one sample's rate turned c by an angle
        the sensor never turned, the bias hold took that jump for the accelerometer not
        following gravity, and a simulated handheld with 2 s missing was 98° off for 10 s
        and 45° for the rest of the log (``benchmarks/gaps.py``). Over 0.25 s a hand's or a
        multirotor's rate changes too much for one sample to stand for it; the slowest logs
        this filter is made for (30 Hz) step by 0.033 s. Such a step returns status 3; a log
        whose median step is longer than ``gap_s`` draws a warning (every step would be a gap).
        Needs ``bias_hold`` with ``noise_z`` for the tilt's growth (without, c is kept as
        it was).
    lowpass : LowPass or None
        The accelerometer low-pass carried along by the gyroscope.
    slow_turn : SlowTurn or None
        Extra accelerometer variance while the sensor turns slowly.
    sustained : Sustained or None
        More accelerometer variance while a sustained acceleration shows.
    rest : Rest or None
        Rest detection and the zero-rate update.
    motion_bias : MotionBias or None
        The bias of motion after a rest (needs ``rest``).
    gyr_scale : GyrScale or None
        The gyroscope scale-error states (the 9-state filter); None = the 6-state filter.
    bias_hold : BiasHold or None
        Hold the bias while the accelerometer does not follow gravity.
    slow_innovation : SlowInnovation or None
        More accelerometer variance while the accelerometer does not follow gravity and the
        innovation varies slowly (needs ``bias_hold``).
    start : Start or None
        For the first fraction of a second, c from the mean of the accelerometer samples so
        far (needs ``lowpass``).
    """

    g0: float = 9.8189
    q_dcm2: float = 1e-5
    q_bias2: float = 4e-7
    r_acc2: float = 0.06
    r_a2: float = 0.0
    p_dcm2_init: float = 1.0**2
    p_bias2_init: float = math.radians(3.0)**2
    p_dcm2_accel_init: float = 0.0025
    x0: tuple[float, float, float, float, float, float] = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    yaw_method: YawMethod = "row"
    joseph: bool = False
    s_clamp: float = 0.0
    p_increment: float = 0.0
    prediction: Prediction = "exact"
    rate_independent: bool = True
    q_scale2: float = 1e-5
    gyr_jump: float = 10.0
    gap_s: float = 0.25
    lowpass: Optional[LowPass] = LowPass()
    slow_turn: Optional[SlowTurn] = SlowTurn()
    sustained: Optional[Sustained] = Sustained()
    rest: Optional[Rest] = Rest()
    motion_bias: Optional[MotionBias] = MotionBias()
    gyr_scale: Optional[GyrScale] = GyrScale()
    bias_hold: Optional[BiasHold] = BiasHold()
    slow_innovation: Optional[SlowInnovation] = SlowInnovation()
    start: Optional[Start] = Start()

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
        _check("Params", self, POSITIVE, NON_NEGATIVE, BOOL_FIELDS, RANGES)
        if self.prediction not in ("first_order", "exact"):
            raise InputError(f"Params.prediction must be 'first_order' or 'exact', got {self.prediction!r}")
        if self.yaw_method not in ("published", "row"):
            raise InputError(f"Params.yaw_method must be 'published' or 'row', got {self.yaw_method!r}")
        for name, cls in GROUPS.items():
            g = getattr(self, name)
            if g is not None and not isinstance(g, cls):
                raise InputError(f"Params.{name} must be a dcmimu.{cls.__name__} or None (off), "
                                 f"got {type(g).__name__}")
        for name, (needed, why) in NEEDS.items():
            if getattr(self, name) is not None and getattr(self, needed) is None:
                raise InputError(f"Params.{name} {why} (Params.{needed}); with {needed}=None "
                                 f"set {name}=None too")

    @classmethod
    def paper(cls) -> "Params":
        """The published filter exactly: Table 1 values, MATLAB original, every option group off."""
        return cls(**PAPER)

    @classmethod
    def cpp(cls) -> "Params":
        """The authors' later microcontroller C++: paper values plus its float32 safeguards."""
        return dataclasses.replace(cls.paper(), s_clamp=1e-8, p_increment=1e-10)

    def replace(self, **changes: object) -> "Params":
        """A copy with some fields changed (validated); for a field of a group, replace the
        group: ``p.replace(rest=p.rest.replace(gate=3.0))``, or use :meth:`with_values`."""
        return dataclasses.replace(self, **changes)

    # ---- fields by path ("q_dcm2", "rest.gate"): tuning, the kernel's packing, legacy files
    def value(self, path: str):
        """The value at ``path`` ("q_dcm2" or "group.field"); InputError if the group is off."""
        if path not in _PATH_SET:
            raise InputError(f"{path!r} is not a field of Params; fields: {', '.join(paths())}")
        group, _, field = path.rpartition(".")
        if not group:
            return getattr(self, path)
        g = getattr(self, group)
        if g is None:
            raise InputError(f"{path!r}: Params.{group} is off (None)")
        return getattr(g, field)

    def with_values(self, values: dict) -> "Params":
        """A copy with the fields at the given paths changed; a group that is off is switched on
        with its defaults first."""
        top, groups = {}, {}
        for path, v in values.items():
            if path not in _PATH_SET:
                raise InputError(f"{path!r} is not a field of Params; fields: {', '.join(paths())}")
            group, _, field = path.rpartition(".")
            if group:
                groups.setdefault(group, {})[field] = v
            else:
                top[path] = v
        for group, fields in groups.items():
            g = getattr(self, group) or GROUPS[group]()
            top[group] = dataclasses.replace(g, **fields)
        return dataclasses.replace(self, **top)

    def flat(self) -> dict:
        """Every setting by path, as the kernel sees it: a group that is off gives the values
        that switch it off (``<Group>.OFF``) and its defaults otherwise."""
        out = {}
        for f in dataclasses.fields(self):
            if f.name in GROUPS:
                g = getattr(self, f.name)
                vals = GROUPS[f.name].off_values() if g is None else dataclasses.asdict(g)
                out.update({f"{f.name}.{k}": v for k, v in vals.items()})
            else:
                out[f.name] = getattr(self, f.name)
        return out

    # ---- the parameters file
    def to_dict(self) -> dict:
        """The fields as plain JSON-able values (a group as an object, or None when off)."""
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = (None if v is None else dataclasses.asdict(v)) if f.name in GROUPS else v
        d["x0"] = list(self.x0)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Params":
        """Parameters from :meth:`to_dict` output (fields not given keep the defaults of
        ``Params()``), or from the flat fields of version 1 files."""
        if _is_flat(d):
            return _from_flat(d)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        kw = dict(d)
        for name, gcls in GROUPS.items():
            if name in kw and kw[name] is not None:
                g = kw[name]
                if not isinstance(g, dict):
                    raise InputError(f"parameter {name!r} must be an object of its fields or null (off), got {g!r}")
                gknown = {f.name for f in dataclasses.fields(gcls)}
                bad = sorted(set(g) - gknown)
                if bad:
                    raise InputError(f"unknown field(s) {', '.join(bad)} of {name}; known: {', '.join(sorted(gknown))}")
                kw[name] = gcls(**g)
        for name in ADDED_LATER:
            needed = NEEDS[name][0]
            if needed in kw and kw[needed] is None and name not in kw:
                kw[name] = None  # a file from before the group, with what it needs off: the filter it was
        if all(name in kw and kw[name] is None for name in GROUPS):
            for name in PLAIN_ADDED_LATER:  # the published filter from before them: the filter it was
                kw.setdefault(name, PAPER[name])
        return cls(**kw)

    def save(self, path, **extra) -> None:
        """Write the parameters as JSON: ``{"format": "dcmimu-params", "version": 2, "params": {...}}``
        plus any ``extra`` keys (e.g. what a tuning fitted and on which trials)."""
        import json

        doc = dict(format=FILE_FORMAT, version=FILE_VERSION, params=self.to_dict(), **extra)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=1)

    @classmethod
    def load(cls, path) -> "Params":
        """Parameters from a file of :meth:`save`; also the older layouts: version 1 (flat
        fields), a plain JSON object of fields, or one with the fields under "params"."""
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
        try:
            version = int(d.get("version", FILE_VERSION)) if isinstance(d, dict) else FILE_VERSION
        except (TypeError, ValueError):
            raise InputError(f"{path}: the version must be a number, got {d.get('version')!r}") from None
        if version > FILE_VERSION:
            raise InputError(f"{path}: parameters file version {version} is newer than this dcmimu reads "
                             f"({FILE_VERSION}); update dcmimu")
        d = d.get("params", d) if isinstance(d, dict) else d
        if not isinstance(d, dict):
            raise InputError(f"{path}: expected a JSON object of parameters")
        d = {k: v for k, v in d.items() if k not in ("format", "version")}
        try:
            return cls.from_dict(d)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: {exc}") from None

    def to_array(self) -> np.ndarray:
        """The kernel's configuration vector (internal; its layout is declared in
        :mod:`dcmimu._kernels.layout`)."""
        return np.array(_layout.pack(self.flat()))


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Params) if f.name not in GROUPS)
_dataclass_init = Params.__init__


@functools.wraps(_dataclass_init)
def _init(self, *args, **kwargs) -> None:
    # a flat name of version 1 (Params(rest_gate=3.0), p.replace(rest_gate=3.0)) says where it went
    for k in kwargs:
        if k in LEGACY and k not in GROUPS:
            g, f = LEGACY[k]
            raise InputError(f"Params.{k} is now {g}.{f}: Params({g}={GROUPS[g].__name__}({f}=...)), "
                             f"p.replace({g}=p.{g}.replace({f}=...)) or p.with_values({{'{g}.{f}': ...}})")
    _dataclass_init(self, *args, **kwargs)


Params.__init__ = _init


def paths() -> list[str]:
    """Every settable path of Params: the plain fields and "group.field"."""
    out = list(_FIELD_NAMES)
    for name, cls in GROUPS.items():
        out += [f"{name}.{f.name}" for f in dataclasses.fields(cls)]
    return out


_PATH_SET = frozenset(paths())


#: The published filter. The option groups are off by construction; a new plain field must
#: state its paper value here (a test checks that every plain field is named).
PAPER = dict(
    g0=9.8189, q_dcm2=0.1**2, q_bias2=0.0001**2, r_acc2=0.5**2, r_a2=10.0**2, p_dcm2_init=1.0**2,
    p_bias2_init=0.1**2, p_dcm2_accel_init=0.0, x0=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0), yaw_method="published",
    joseph=True, s_clamp=0.0, p_increment=0.0, prediction="first_order", rate_independent=False, q_scale2=0.0,
    gyr_jump=0.0, gap_s=0.0,
    **{name: None for name in GROUPS},
)

#: Version-1 (flat) field names -> (group, field).
LEGACY = {
    "acc_lowpass_s": ("lowpass", "tau_s"), "lowpass_bias_coupling": ("lowpass", "bias_coupling"),
    "r_acc2_still": ("slow_turn", "r_acc2"), "r_still_rate": ("slow_turn", "rate"),
    "r_still_bias_std": ("slow_turn", "bias_std"),
    "rest_gyr_thresh": ("rest", "gyr_thresh"), "rest_acc_thresh": ("rest", "acc_thresh"),
    "rest_min_s": ("rest", "min_s"), "rest_bias_r2": ("rest", "bias_r2"), "rest_lowpass_s": ("rest", "lowpass_s"),
    "rest_gate": ("rest", "gate"), "rest_rate_tol": ("rest", "rate_tol"),
    "rest_gate_bias_max": ("rest", "gate_bias_max"), "rest_acc_drift": ("rest", "acc_drift"),
    "rest_acc_r2": ("rest", "acc_r2"),
    "motion_bias_std": ("motion_bias", "std"), "motion_bias_memory_s": ("motion_bias", "memory_s"),
    "gyr_scale_std": ("gyr_scale", "std"), "q_gyr_scale2": ("gyr_scale", "q2"),
    "bias_hold": ("bias_hold", "fraction"), "hold_tilt_rate": ("bias_hold", "tilt_rate"),
    "hold_bias_std": ("bias_hold", "bias_std"), "follow_s": ("bias_hold", "follow_s"),
}


def _is_flat(d: dict) -> bool:
    """Whether ``d`` has version-1 flat fields ("bias_hold" was a number there, now a group)."""
    return any(k in LEGACY and not (k in GROUPS and (v is None or isinstance(v, dict))) for k, v in d.items())


def _from_flat(d: dict) -> Params:
    """Params from the flat fields of a version-1 file: a group whose switch field has its
    "off" value becomes None; the rest keep the defaults of ``Params()``."""
    groups = sorted(k for k in d if k in GROUPS and k not in LEGACY)
    if groups:
        raise InputError(f"parameters mix the flat fields of version 1 ({', '.join(sorted(set(d) & set(LEGACY)))}) "
                         f"with option groups ({', '.join(groups)}); write either, e.g. rest_gate as "
                         "\"rest\": {\"gate\": ...}")
    known = set(_FIELD_NAMES) | set(LEGACY)
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    top = {k: v for k, v in d.items() if k not in LEGACY}
    given: dict[str, dict] = {}
    for k, v in d.items():
        if k in LEGACY:
            g, f = LEGACY[k]
            given.setdefault(g, {})[f] = v
    for name, cls in GROUPS.items():
        vals = {**{f.name: f.default for f in dataclasses.fields(cls)}, **given.get(name, {})}
        top[name] = None if vals[cls.SWITCH] == cls.OFF[cls.SWITCH] else cls(**vals)
    for name, (needed, _why) in NEEDS.items():
        if top[needed] is None:
            top[name] = None  # it cannot work without the other (motion_bias did nothing without rest)
    return Params(**top)
