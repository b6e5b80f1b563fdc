"""Simulated platforms: a ground vehicle, a multirotor, a handheld sensor and a walker, at any rate.

Each platform is a trajectory with exact truth (:class:`~dcmimu.simulate.trajectories.Truth`)
built from its physics, not from random rotations:

- **ground vehicle** (:func:`ground_vehicle`): drives from t = 0, with loops and
  figure-eights at a sustained lateral (centripetal) acceleration of 2–5 m/s², hard braking,
  one stop, body roll and pitch from the suspension (0.5 °/(m/s²)) and slow terrain tilt;
- **multirotor** (:func:`multirotor`): hovers from t = 0 (motors running: no rest), then flies
  aggressive manoeuvres, tilting up to about 35° and turning up to 120 °/s. Its
  accelerometer sees the thrust along body z plus drag, as a real multirotor's does: the
  horizontal acceleration that tilting produces hides gravity's direction;
- **handheld** (:func:`handheld`): picked up after 2 s at rest, then turned in every
  direction (up to about 150 °/s) and carried at a walking pace (steps at 1.8 Hz);
- **walker** (:func:`walker`): a phone held in front of a walking person, its tilt nearly
  steady: the gait's accelerations, corridor turns taken more slowly, two stops;
  ``platform_recording(..., start_s=3.0)`` is the same sensor logged only once it moves (a
  wearable, a phone already in hand).

:func:`platform_recording` measures a platform with a sensor grade (:data:`GRADES`:
``"consumer"``, MPU-6050-like, zero-rate offsets up to ±5 °/s; ``"industrial"``) and the
platform's vibration (engine and road, motors, hand tremor), at 30–1000 Hz. Vibration enters
the accelerometer as specific force and the gyroscope as a zero-mean angular rate; both
pass the sensor's anti-alias low-pass (first order at 0.4 × the sampling rate, at most
100 Hz) and then alias as a real sensor's would. The sub-0.1° attitude oscillation the
angular vibration causes is not in the truth. Everything is seeded and deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from dcmimu.errors import InputError
from dcmimu.orientation import quat_from_euler
from dcmimu.simulate.sensor import Device, Simulation, measure
from dcmimu.simulate.trajectories import Truth, truth_from_euler

_D = math.pi / 180.0
PLATFORMS = ("vehicle", "multirotor", "handheld", "walker")
RATES = (30.0, 50.0, 100.0, 200.0, 1000.0)


@dataclass(frozen=True)
class Grade:
    """A class of sensor: noise densities and the ranges individual parts are drawn from.

    Attributes
    ----------
    name : str
    gyr_noise, acc_noise : float
        White-noise densities, rad/s/√Hz and m/s²/√Hz.
    gyr_offset_max : float
        Zero-rate offsets are drawn uniformly in ±this per axis, rad/s.
    gyr_bias_rw : float
        In-run bias random walk, rad/s/√s.
    gain_error_max, misalignment_max : float
        Gyroscope and accelerometer scale errors (fraction) and axis misalignments (rad),
        drawn uniformly in ±these.
    acc_offset_max : float
        Accelerometer offsets, m/s², drawn uniformly in ±this (what is left after a
        six-position calibration).
    gyr_lsb, acc_lsb : float
        Quantisation steps, rad/s and m/s².
    """

    name: str
    gyr_noise: float
    acc_noise: float
    gyr_offset_max: float
    gyr_bias_rw: float
    gain_error_max: float
    misalignment_max: float
    acc_offset_max: float
    gyr_lsb: float
    acc_lsb: float

    def device(self, seed: int) -> Device:
        """One part of this grade, drawn with ``seed``."""
        rng = np.random.default_rng(seed)

        def draw(m):
            return tuple(float(v) for v in rng.uniform(-m, m, 3))

        return Device(
            name=f"{self.name} #{seed}", gyr_noise=self.gyr_noise, acc_noise=self.acc_noise,
            gyr_bias_rw=self.gyr_bias_rw, gyr_bias_offset=draw(self.gyr_offset_max),
            gyr_gain_offset=tuple(1.0 + v for v in draw(self.gain_error_max)),
            acc_bias_offset=draw(self.acc_offset_max),
            acc_gain_offset=tuple(1.0 + v for v in draw(self.gain_error_max)),
            gyr_misalignment=draw(self.misalignment_max), acc_misalignment=draw(self.misalignment_max),
            gyr_lsb=self.gyr_lsb, acc_lsb=self.acc_lsb)


#: Sensor grades. Consumer: MPU-6050-class (datasheet: rate noise 0.005 °/s/√Hz, accelerometer
#: 400 µg/√Hz, sensitivity tolerance ±3 %, cross-axis ±2 %; zero-rate offsets, specified as
#: ±20 °/s, are drawn within ±5 °/s, what such parts show in practice; 16-bit at ±500 °/s and
#: ±4 g). Industrial: a factory-calibrated MEMS unit (offsets ±0.2 °/s, scale 0.1 %).
GRADES = {
    "consumer": Grade("consumer", gyr_noise=0.005 * _D, acc_noise=400e-6 * 9.81, gyr_offset_max=5.0 * _D,
                      gyr_bias_rw=0.002 * _D, gain_error_max=0.02, misalignment_max=0.5 * _D,
                      acc_offset_max=0.1, gyr_lsb=_D / 65.5, acc_lsb=9.81 / 8192),
    "industrial": Grade("industrial", gyr_noise=0.005 * _D, acc_noise=80e-6 * 9.81, gyr_offset_max=0.2 * _D,
                        gyr_bias_rw=0.0005 * _D, gain_error_max=0.001, misalignment_max=0.05 * _D,
                        acc_offset_max=0.01, gyr_lsb=0.0, acc_lsb=0.0),
}


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, and 3x² − 2x³ between: a ramp with zero slope at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _smooth_steps(t: np.ndarray, knots: list[tuple[float, float]], ramp_s: float) -> np.ndarray:
    """A value that moves to each (time, value) knot's value, starting at that time, along a
    minimum-jerk transition of ``ramp_s`` seconds (zero slope and curvature at both ends)."""
    out = np.full(t.shape, float(knots[0][1]))
    for (_, v0), (t1, v1) in zip(knots[:-1], knots[1:]):
        x = np.clip((t - t1) / ramp_s, 0.0, 1.0)
        out += (v1 - v0) * x * x * x * (10 - 15 * x + 6 * x * x)
    return out


def _fine_grid(duration_s: float) -> np.ndarray:
    return np.linspace(0.0, duration_s, int(round(duration_s * 2000)) + 1)


def _check(rate: float, duration_s: float) -> None:
    if not (math.isfinite(rate) and 1.0 <= rate <= 10000.0):
        raise InputError(f"rate must be between 1 and 10000 Hz, got {rate!r}")
    if not (math.isfinite(duration_s) and duration_s >= 20.0):
        raise InputError(f"duration_s must be at least 20 s, got {duration_s!r}")


def _finish(t: np.ndarray, euler: np.ndarray, acc_nav: np.ndarray, movement: np.ndarray, g0: float) -> Truth:
    return truth_from_euler(t, euler, acc_nav, movement, np.full(t.size, 25.0), g0)


def _sines(rng, t: np.ndarray, n: int, amp: float, fmin: float, fmax: float) -> np.ndarray:
    """A sum of n sines at random frequencies in [fmin, fmax] Hz whose amplitudes add up to amp."""
    fr = rng.uniform(fmin, fmax, n)
    a = rng.uniform(0.4, 1.0, n)
    a *= amp / a.sum()
    p = rng.uniform(0, 2 * np.pi, n)
    return (a[None] * np.sin(2 * np.pi * fr[None] * t[:, None] + p[None])).sum(1)


#: Speed, m/s, at which the vehicle's terrain tilts vary at 0.01-0.05 Hz (their wavelengths
#: are 160-800 m).
TERRAIN_SPEED = 8.0


def ground_vehicle(rate: float = 100.0, *, duration_s: float = 150.0, seed: int = 0, g0: float = 9.8189) -> Truth:
    """A car or robot that drives from the first sample: speed 3–12 m/s, loops and
    figure-eights at 2–5 m/s² lateral acceleration, braking at 4 m/s², a 6 s stop at 60 % of
    the run, suspension roll/pitch 0.5 °/(m/s²), terrain tilt up to ±2° along the path (it
    changes as the vehicle drives, not while it stands)."""
    _check(rate, duration_s)
    rng = np.random.default_rng(seed)
    T = duration_s
    tf = _fine_grid(T)
    stop = 0.6 * T
    # speed: start moving, cruise, brake, stop, go again
    v_knots = [(0.0, 5.0), (0.08 * T, 10.0), (0.25 * T, 12.0), (0.33 * T, 4.0), (0.4 * T, 9.0),
               (stop - 3.0, 0.0), (stop + 6.0, 8.0), (0.8 * T, 11.0), (0.9 * T, 3.0)]
    v = np.maximum(_smooth_steps(tf, v_knots, 4.0), 0.0)
    # lateral acceleration: straights, a left loop, a figure-eight, a right loop (m/s^2)
    sgn = 1.0 if rng.random() < 0.5 else -1.0
    lat = [(0.0, 0.0), (0.05 * T, 3.0 * sgn), (0.2 * T, 0.0), (0.26 * T, 4.5 * sgn), (0.31 * T, -4.5 * sgn),
           (0.36 * T, 4.0 * sgn), (0.42 * T, -4.0 * sgn), (0.5 * T, 0.0), (stop + 9.0, -2.5 * sgn),
           (0.8 * T, 5.0 * sgn), (0.88 * T, 0.0)]
    a_lat = _smooth_steps(tf, lat, 1.5) * np.clip(v / 3.0, 0.0, 1.0) ** 2
    yaw_rate = a_lat / np.maximum(v, 0.5)
    h = tf[1] - tf[0]
    yaw = np.concatenate(([0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * h))) + rng.uniform(-np.pi, np.pi)
    a_long = np.gradient(v, tf)
    t = np.arange(int(round(T * rate))) / rate
    yaw_s, v_s, along_s, alat_s = (np.interp(t, tf, x) for x in (yaw, v, a_long, a_lat))
    # terrain: slow tilts along the path (a function of the distance driven, so that a vehicle
    # standing still does not turn: hills of 160-800 m, 0.01-0.05 Hz at 8 m/s); suspension:
    # roll outward in a turn, nose down braking
    f = rng.uniform(0.01, 0.05, (2, 3)) / TERRAIN_SPEED
    ph = rng.uniform(0, 2 * np.pi, (2, 3))
    dist = np.interp(t, tf, np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * h))))
    terrain = np.stack([(np.sin(2 * np.pi * f[i][:, None] * dist[None] + ph[i][:, None]).sum(0)) for i in range(2)], 1)
    terrain *= 2.0 * _D / 3.0
    roll = terrain[:, 0] + 0.5 * _D * alat_s
    pitch = terrain[:, 1] - 0.5 * _D * along_s
    acc_nav = np.column_stack((along_s * np.cos(yaw_s) - alat_s * np.sin(yaw_s),
                               along_s * np.sin(yaw_s) + alat_s * np.cos(yaw_s), np.zeros_like(t)))
    return _finish(t, np.column_stack((roll, pitch, yaw_s)), acc_nav, np.ones(t.size, dtype=bool), g0)


def multirotor(rate: float = 200.0, *, duration_s: float = 120.0, seed: int = 0, g0: float = 9.8189,
               drag_per_s: float = 0.3) -> Truth:
    """Hover (motors on from t = 0) for 15 s, then aggressive flight: roll and pitch up to
    about 35° at 0.1–1 Hz, yaw turns up to 120 °/s. The thrust T along body z holds the
    altitude; the horizontal acceleration is what the tilted thrust and a linear drag
    (``drag_per_s``) give, so the accelerometer reads (0, 0, T) plus drag."""
    _check(rate, duration_s)
    rng = np.random.default_rng(seed)
    tf = _fine_grid(duration_s)
    hover = 15.0
    ramp = _smoothstep((tf - hover) / 3.0)

    def sines(n, amp, fmin, fmax):
        return _sines(rng, tf, n, amp, fmin, fmax)

    roll = (1.0 * _D * np.sin(0.3 * tf)) + ramp * sines(4, 35.0 * _D, 0.1, 1.0)
    pitch = (1.0 * _D * np.cos(0.23 * tf)) + ramp * sines(4, 35.0 * _D, 0.1, 1.0)
    yaw_rate = ramp * sines(3, 120.0 * _D, 0.03, 0.3)
    h = tf[1] - tf[0]
    yaw = np.concatenate(([0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * h)))
    z_acc = ramp * sines(3, 1.5, 0.1, 0.5)  # vertical manoeuvres, m/s^2
    q = quat_from_euler(roll, pitch, yaw)
    w_, x_, y_, z_ = q.T
    # body z axis in the navigation frame (third column of R)
    bz = np.column_stack((2 * (x_ * z_ + w_ * y_), 2 * (y_ * z_ - w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)))
    thrust = (g0 + z_acc) / bz[:, 2]
    vel = np.zeros(2)
    acc_h = np.empty((tf.size, 2))
    for k in range(tf.size):  # horizontal: tilted thrust minus drag
        acc_h[k] = thrust[k] * bz[k, :2] - drag_per_s * vel
        vel = vel + acc_h[k] * h
    t = np.arange(int(round(duration_s * rate))) / rate
    eul = np.column_stack([np.interp(t, tf, v) for v in (roll, pitch, yaw)])
    acc_nav = np.column_stack([np.interp(t, tf, acc_h[:, 0]), np.interp(t, tf, acc_h[:, 1]), np.interp(t, tf, z_acc)])
    return _finish(t, eul, acc_nav, np.ones(t.size, dtype=bool), g0)


def handheld(rate: float = 100.0, *, duration_s: float = 120.0, seed: int = 0, g0: float = 9.8189) -> Truth:
    """At rest for 2 s, then turned in every direction (body rates up to about 150 °/s at
    0.05–1 Hz, tilts over ±90°) while carried at a walking pace: steps at 1.8 Hz with 1.5 m/s²
    vertical and 0.8 m/s² forward acceleration, and arm swing."""
    _check(rate, duration_s)
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * rate))) / rate
    rest = 2.0
    ramp = _smoothstep((t - rest) / 1.0)

    def sines(n, amp, fmin, fmax):
        return _sines(rng, t, n, amp, fmin, fmax)

    roll = ramp * sines(4, 70.0 * _D, 0.02, 0.4)
    pitch = ramp * sines(4, 60.0 * _D, 0.02, 0.4)
    yaw = ramp * sines(4, 120.0 * _D, 0.02, 0.3)
    step = 2 * np.pi * 1.8 * t
    heading = yaw
    fwd = 0.8 * np.sin(step + 0.4) * ramp
    acc_nav = np.column_stack((fwd * np.cos(heading) + ramp * sines(3, 0.6, 0.3, 1.2),
                               fwd * np.sin(heading) + ramp * sines(3, 0.6, 0.3, 1.2),
                               1.5 * np.sin(2 * step) * ramp))
    return _finish(t, np.column_stack((roll, pitch, yaw)), acc_nav, t >= rest, g0)


def walker(rate: float = 100.0, *, duration_s: float = 150.0, seed: int = 0, g0: float = 9.8189,
           still_start: bool = True) -> Truth:
    """A phone held in front of a walking person (a wearable's or a pedestrian log's case).
    Still for 2 s, then walking at 1.2–1.5 m/s with steps at 1.7–2.0 Hz: 2 m/s² vertical and
    1.2 m/s² forward acceleration at the step frequency, 0.6 m/s² lateral sway at half of it,
    and the hand's gait-synchronous rotation (pitch ±3°, roll ±4°, yaw ±5°). Corridor turns of
    ±90° (now and then 180°) every 8–25 s, each over 2 s, slowing down as they tighten (the
    speed over 1 + (yaw rate / 1.5 rad/s)²: the centripetal acceleration stays near 1 m/s²);
    two stops (3 s standing). The phone is held pitched by about 35° and wanders by ±10° in
    pitch and ±6° in roll at 0.02–0.1 Hz. Unlike the handheld's, its tilt hardly changes while
    the carrier walks straight: its accelerometer sees the gait and the turns, not a moving
    gravity. ``still_start=False``: the hand's slow wander is on from the first sample, so the
    phone tilts by a degree or two a second while its carrier stands for 2 s (a phone held
    "still" as a log begins; ``benchmarks/tilting_start.py``)."""
    _check(rate, duration_s)
    rng = np.random.default_rng(seed + 555)
    t = np.arange(int(round(duration_s * rate))) / rate
    rest = 2.0
    ramp = _smoothstep((t - rest) / 1.5)
    knots = [(0.0, 0.0)]
    tk, h = rest + rng.uniform(6.0, 12.0), 0.0
    while tk < duration_s:
        h += rng.choice((-1.0, 1.0)) * rng.choice((math.pi / 2, math.pi / 2, math.pi / 2, math.pi))
        knots.append((tk, h))
        tk += rng.uniform(8.0, 25.0)
    heading = _smooth_steps(t, knots, 2.0)
    walk = np.ones(t.size)
    for s0 in rng.uniform(0.25 * duration_s, 0.85 * duration_s - 5.0, 2):  # 3 s standing, 1 s to stop and start
        walk -= _smoothstep(2.5 - np.abs(t - s0 - 2.5))
    walk = np.clip(walk, 0.0, 1.0) * ramp
    f = rng.uniform(1.7, 2.0)
    ph = 2 * np.pi * f * t
    hand = ramp if still_start else np.ones(t.size)
    pitch = hand * (-35.0 * _D + _sines(rng, t, 3, 10.0 * _D, 0.02, 0.1)) + walk * 3.0 * _D * np.sin(ph + 0.3)
    roll = hand * _sines(rng, t, 3, 6.0 * _D, 0.02, 0.1) + walk * 4.0 * _D * np.sin(ph / 2)
    yaw = heading + walk * 5.0 * _D * np.sin(ph / 2 + 1.0)
    dh = np.gradient(heading, t)
    v = rng.uniform(1.2, 1.5) * walk / (1.0 + (dh / 1.5) ** 2)
    a_long = np.gradient(v, t) + walk * 1.2 * np.sin(ph + 0.5)
    a_lat = v * dh + walk * 0.6 * np.sin(ph / 2)
    acc_nav = np.column_stack((a_long * np.cos(heading) - a_lat * np.sin(heading),
                               a_long * np.sin(heading) + a_lat * np.cos(heading), walk * 2.0 * np.sin(ph)))
    return _finish(t, np.column_stack((roll, pitch, yaw)), acc_nav, t >= rest, g0)


#: Vibration of each platform: (frequency Hz, accelerometer amplitude m/s², gyroscope
#: amplitude rad/s) tones, plus broadband (accelerometer m/s² RMS, gyroscope rad/s RMS at
#: the sample rate).
VIBRATION = {
    "vehicle": dict(tones=((28.0, 0.6, 0.4 * _D), (57.0, 0.4, 0.3 * _D)), broadband=(0.25, 0.2 * _D)),
    "multirotor": dict(tones=((135.0, 4.0, 2.0 * _D), (270.0, 2.0, 1.0 * _D), (47.0, 0.8, 0.5 * _D)),
                       broadband=(0.5, 0.5 * _D)),
    "handheld": dict(tones=((9.0, 0.1, 0.5 * _D),), broadband=(0.03, 0.05 * _D)),
    "walker": dict(tones=((9.0, 0.1, 0.5 * _D),), broadband=(0.03, 0.05 * _D)),
}


def vibration(platform: str, t: np.ndarray, rate: float, seed: int = 0,
              moving: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """(gyroscope rad/s, accelerometer m/s²) vibration at the sample times ``t``, after the
    sensor's first-order anti-alias low-pass at min(0.4·rate, 100 Hz); zero where ``moving``
    is False (the handheld's rest)."""
    spec = VIBRATION[platform]
    rng = np.random.default_rng(seed + 7919)
    fc = min(0.4 * rate, 100.0)
    g = np.zeros((t.size, 3))
    a = np.zeros((t.size, 3))
    for f, aa, ga in spec["tones"]:
        att = 1.0 / math.sqrt(1.0 + (f / fc) ** 2)
        ph = rng.uniform(0, 2 * np.pi, (2, 3))
        dirs = rng.normal(size=(2, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        s = np.sin(2 * np.pi * f * t[:, None] + ph[0][None])
        a += att * aa * s * dirs[0][None]
        g += att * ga * np.sin(2 * np.pi * f * t[:, None] + ph[1][None]) * dirs[1][None]
    sa, sg = spec["broadband"]
    a += sa * rng.standard_normal((t.size, 3))
    g += sg * rng.standard_normal((t.size, 3))
    if moving is not None:
        a[~moving] = 0.0
        g[~moving] = 0.0
    return g, a


def platform_truth(platform: str, rate: float, *, seed: int = 0, duration_s: Optional[float] = None) -> Truth:
    """The trajectory of ``platform`` ("vehicle", "multirotor", "handheld" or "walker")."""
    makers = {"vehicle": ground_vehicle, "multirotor": multirotor, "handheld": handheld, "walker": walker}
    if platform not in makers:
        raise InputError(f"unknown platform {platform!r}; choose from {', '.join(PLATFORMS)}")
    kw = {} if duration_s is None else {"duration_s": float(duration_s)}
    return makers[platform](float(rate), seed=seed, **kw)


def platform_recording(platform: str, rate: float, grade: str = "consumer", *, seed: int = 0,
                       duration_s: Optional[float] = None, start_s: float = 0.0,
                       vibration_scale: float = 1.0) -> Simulation:
    """``platform`` at ``rate`` Hz measured by a part of ``grade`` (drawn with ``seed``), with
    the platform's vibration. ``Simulation.gyr_bias_true`` is the bias actually added.
    ``start_s`` > 0: the log begins that many seconds into the trajectory
    (:meth:`Simulation.after`; e.g. 3 s for a handheld already turning, past its rest and
    pick-up), the same draw otherwise. ``vibration_scale`` multiplies the vibration (0 = none;
    3 = a multirotor without vibration damping, whose motors alone give its accelerometer
    4–5 m/s² RMS at 200 Hz)."""
    if grade not in GRADES:
        raise InputError(f"unknown sensor grade {grade!r}; choose from {', '.join(GRADES)}")
    if not (math.isfinite(vibration_scale) and vibration_scale >= 0.0):
        raise InputError(f"vibration_scale must be a finite number >= 0, got {vibration_scale!r}")
    truth = platform_truth(platform, rate, seed=seed, duration_s=duration_s)
    sim = measure(truth, GRADES[grade].device(seed + 101), seed=seed + 202, rate=rate)
    moving = truth.t >= 2.0 if platform in ("handheld", "walker") else None
    g, a = vibration(platform, truth.t, rate, seed=seed, moving=moving)
    from dataclasses import replace

    sim = replace(sim, gyr=sim.gyr + vibration_scale * g, acc=sim.acc + vibration_scale * a)
    return sim.after(start_s) if start_s else sim
