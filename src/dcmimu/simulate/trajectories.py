"""Trajectories with exact truth: orientation, body rate, specific force, temperature.

Every trajectory is a :class:`Truth`. The body rate of sample k is the constant rate that
turns the orientation of sample k−1 into that of sample k over the period h_k, so a filter
that integrates the gyroscope exactly reproduces the truth. Navigation frame z up; the
specific force is f = Rᵀ(a + g0·e_z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from dcmimu.errors import InputError
from dcmimu.orientation import body_rates, quat_conj, quat_from_euler, quat_from_rotvec, quat_mul


@dataclass(frozen=True)
class Truth:
    """What a perfect IMU would measure, and what it measures it on."""

    t: np.ndarray            #: (N,) timestamps, s
    quat: np.ndarray         #: (N, 4) orientation (w, x, y, z), sensor → navigation, z up
    rate: np.ndarray         #: (N, 3) body rate over the period ending at each sample, rad/s
    f_body: np.ndarray       #: (N, 3) specific force in the sensor frame, m/s²
    acc_nav: np.ndarray      #: (N, 3) non-gravitational acceleration, navigation frame, m/s²
    movement: np.ndarray     #: (N,) bool: the part to evaluate
    temperature: np.ndarray  #: (N,) °C
    g0: float                #: gravity, m/s²


def _periods(n: int, rate: float, jitter: float, rng) -> np.ndarray:
    h = np.full(n, 1.0 / rate)
    if jitter:
        h *= 1.0 + jitter * rng.uniform(-1, 1, n)
    return h


def _rates_from_quat(q: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The constant body rate that maps q[k-1] to q[k] over h[k] (first row: zero)."""
    return body_rates(q, np.concatenate(([0.0], np.cumsum(h[1:]))))


def _integrate(w: np.ndarray, h: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Orientation from body rates held over each period."""
    dq = quat_from_rotvec(w * h[:, None])
    q = np.empty((w.shape[0], 4))
    q[0] = q0
    for k in range(1, w.shape[0]):
        v = quat_mul(q[k - 1], dq[k])
        q[k] = v / np.linalg.norm(v)
    return q


def _specific_force(q: np.ndarray, acc_nav: np.ndarray, g0: float) -> np.ndarray:
    f = np.column_stack((np.zeros(q.shape[0]), acc_nav + np.array([0.0, 0.0, g0])))
    return quat_mul(quat_mul(quat_conj(q), f), q)[:, 1:]


def _second_derivative(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Second derivative of positions sampled at t (non-uniform central differences)."""
    v = np.gradient(p, t, axis=0, edge_order=2)
    return np.gradient(v, t, axis=0, edge_order=2)


def _min_jerk(x: np.ndarray) -> np.ndarray:
    """0 → 1 with zero velocity and acceleration at both ends, for x in [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


def truth_from_euler(t, euler, acc_nav, movement, temperature, g0) -> Truth:
    """The Truth of a path given by ZYX Euler angles (N, 3; rad) and the navigation-frame
    acceleration (N, 3; m/s²) at the times t: one quaternion sign along the path, the
    constant body rate between samples, the specific force in the body frame."""
    q = quat_from_euler(euler[:, 0], euler[:, 1], euler[:, 2])
    for k in range(1, q.shape[0]):  # one sign for the whole path
        if q[k] @ q[k - 1] < 0:
            q[k] = -q[k]
    h = np.concatenate(([t[1] - t[0]], np.diff(t)))
    w = _rates_from_quat(q, h)
    return Truth(t, q, w, _specific_force(q, acc_nav, g0), acc_nav, movement, temperature, g0)


def _from_pose(t, euler, pos, movement, temperature, g0) -> Truth:
    return truth_from_euler(t, euler, _second_derivative(pos, t), movement, temperature, g0)


def _timeline(segments: Sequence[tuple[float, bool]], rate: float, jitter: float, rng):
    """Timestamps over consecutive (duration, moving) segments; returns t, segment index, phase."""
    total = sum(d for d, _ in segments)
    n = int(round(total * rate))
    h = _periods(n, rate, jitter, rng)
    t = np.cumsum(h) - h[0]
    edges = np.cumsum([0.0] + [d for d, _ in segments])
    seg = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(segments) - 1)
    phase = (t - edges[seg]) / np.array([d for d, _ in segments])[seg]
    return t, seg, np.clip(phase, 0.0, 1.0)


def rotation_test(rate: float = 150.0, *, speeds: Sequence[float] = (1.0, 0.5, 0.25, 0.125), base_s: float = 12.0,
                  pause_s: float = 3.0, rest_s: float = 10.0, amplitude_deg: float = 60.0, seed: int = 0,
                  jitter: float = 0.0, g0: float = 9.8189, temperature_c: float = 25.0) -> Truth:
    """The paper's rotation test: one 6-D path (orientation and a small translation) driven
    at each speed in ``speeds`` (full, then halving), with pauses; starts with ``rest_s`` of rest.

    The path at full speed lasts ``base_s`` seconds; roll, pitch and yaw swing by up to
    ``amplitude_deg`` (peak rates of a few hundred °/s at full speed).
    """
    if not speeds or min(speeds) <= 0:
        raise InputError("speeds must be positive")
    rng = np.random.default_rng(seed)
    segs = [(rest_s, False)]
    for s in speeds:
        segs += [(base_s / s, True), (pause_s, False)]
    t, seg, ph = _timeline(segs, rate, jitter, rng)
    moving = np.array([m for _, m in segs])[seg]
    # the path: each angle a sum of two sines of the path parameter, zero at both ends
    u = np.where(moving, _min_jerk(ph), 0.0)
    kk = rng.integers(1, 4, (3, 2))
    amp = np.radians(amplitude_deg) * rng.uniform(0.4, 0.6, (3, 2))
    ang = sum(amp[:, j][None] * np.sin(np.pi * kk[:, j][None] * u[:, None]) for j in range(2))
    pos = 0.2 * np.sin(np.pi * u[:, None] * np.array([1, 2, 1])[None]) * np.array([1.0, 0.5, 0.3])
    return _from_pose(t, ang, pos, moving, np.full(t.shape, temperature_c), g0)


def acceleration_test(rate: float = 150.0, *, speeds: Sequence[float] = (1.0, 0.5, 0.25), stroke_m: float = 0.5,
                      base_s: float = 1.2, strokes: int = 3, pause_s: float = 2.0, rest_s: float = 10.0,
                      wobble_deg: float = 0.02, seed: int = 0, jitter: float = 0.0, g0: float = 9.8189,
                      temperature_c: float = 25.0) -> Truth:
    """The paper's acceleration test: back and forth along x, then y, then z (``strokes``
    round trips of ``stroke_m`` each), at each speed in ``speeds``, with almost no rotation
    (a ``wobble_deg`` sway, as a robot arm holds its orientation). A full-speed stroke takes
    ``base_s`` seconds (peak acceleration 5.8·stroke/base² ≈ 2 m/s² with the defaults).
    Note that the published filter's yaw is sensitive to the sway: a tilt of a few tenths
    of a degree makes the z bias weakly observable, and the translation then corrupts it.
    """
    rng = np.random.default_rng(seed)
    segs = [(rest_s, False)]
    plan = []
    for axis in range(3):
        for s in speeds:
            segs += [(2 * strokes * base_s / s, True), (pause_s, False)]
            plan += [axis, -1]
    t, seg, ph = _timeline(segs, rate, jitter, rng)
    axis_of = np.array([-1] + plan)[seg]
    moving = axis_of >= 0
    pos = np.zeros((t.size, 3))
    # within a moving segment: 2*strokes minimum-jerk strokes, out and back
    x = ph * 2 * strokes
    k = np.floor(np.minimum(x, 2 * strokes - 1e-12))
    frac = _min_jerk(x - k)
    disp = np.where(k % 2 == 0, frac, 1.0 - frac) * stroke_m
    for a in range(3):
        pos[:, a] = np.where(axis_of == a, disp, 0.0)
    f = rng.uniform(0.1, 0.3, 3)
    euler = np.radians(wobble_deg) * np.sin(2 * np.pi * f[None] * t[:, None]) * moving[:, None]
    return _from_pose(t, euler, pos, moving, np.full(t.shape, temperature_c), g0)


def warmup(rate: float = 20.0, *, duration_s: float = 2400.0, t_start_c: float = 15.0, t_end_c: float = 35.0,
           tau_s: float = 600.0, tilt_deg: tuple[float, float] = (0.0, 0.0), jitter: float = 0.0,
           g0: float = 9.8189, seed: int = 0) -> Truth:
    """A static device warming up from ``t_start_c`` towards ``t_end_c`` (first order,
    time constant ``tau_s``), as in the paper's temperature experiment (≈40 min, 15 → 35 °C)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate))
    h = _periods(n, rate, jitter, rng)
    t = np.cumsum(h) - h[0]
    span = (t_end_c - t_start_c) / (1 - math.exp(-duration_s / tau_s))
    temp = t_start_c + span * (1 - np.exp(-t / tau_s))
    r, p = np.radians(tilt_deg)
    q = np.tile(quat_from_euler(np.array([r]), np.array([p]), np.array([0.0]))[0], (n, 1))
    zero = np.zeros((n, 3))
    return Truth(t, q, zero, _specific_force(q, zero, g0), zero, np.ones(n, dtype=bool), temp, g0)


def random_motion(duration_s: float = 60.0, rate: float = 200.0, *, motion: str = "mixed", seed: int = 0,
                  rest_s: float = 5.0, max_rate_deg_s: float = 90.0, max_acc: float = 2.0, jitter: float = 0.0,
                  g0: float = 9.8189, initial_tilt_deg: float = 0.0, temperature_c: float = 25.0) -> Truth:
    """Smooth random motion after ``rest_s`` of rest: body rate and position sums of sines.

    ``motion`` is "rotation", "translation", "mixed" or "static".
    """
    if not (duration_s > 0 and rate > 0 and math.isfinite(duration_s) and math.isfinite(rate)):
        raise InputError("duration_s and rate must be positive")
    if motion not in ("rotation", "translation", "mixed", "static"):
        raise InputError(f"motion must be rotation, translation, mixed or static, got {motion!r}")
    if not 0 <= jitter < 1:
        raise InputError("jitter must be in [0, 1)")
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate))
    h = _periods(n, rate, jitter, rng)
    t = np.cumsum(h) - h[0]
    moving = t >= rest_s
    ramp = np.clip((t - rest_s) / 1.0, 0.0, 1.0)
    ramp = ramp * ramp * (3 - 2 * ramp)
    tm = np.maximum(t - rest_s, 0.0)

    def sines(n_terms, amp, fmin, fmax):
        f = rng.uniform(fmin, fmax, (3, n_terms))
        a = rng.uniform(0.3, 1.0, (3, n_terms)) * amp / n_terms
        ph = rng.uniform(0, 2 * np.pi, (3, n_terms))
        arg = 2 * np.pi * f[None] * tm[:, None, None] + ph[None]
        om = 2 * np.pi * f[None]
        return (a * np.sin(arg)).sum(2), (-a * om * om * np.sin(arg)).sum(2)

    w = np.zeros((n, 3))
    if motion in ("rotation", "mixed"):
        s, _ = sines(4, math.radians(max_rate_deg_s), 0.05, 0.8)
        w = s * ramp[:, None]
    acc = np.zeros((n, 3))
    if motion in ("translation", "mixed"):
        _, acc2 = sines(4, 1.0, 0.2, 1.5)
        acc2 *= max_acc / max(np.abs(acc2).max(), 1e-12)
        acc = acc2 * ramp[:, None]
    r0 = math.radians(initial_tilt_deg)
    q = _integrate(w, h, np.array([math.cos(r0 / 2), math.sin(r0 / 2), 0.0, 0.0]))
    return Truth(t, q, w, _specific_force(q, acc, g0), acc, moving, np.full(n, temperature_c), g0)


def shorten(truth: Truth, keep: Optional[np.ndarray]) -> Truth:
    """The truth at the samples in ``keep`` (bool mask), e.g. after dropping samples.

    The rate of a kept sample becomes the constant rate over the gap since the previous one.
    """
    if keep is None:
        return truth
    idx = np.flatnonzero(keep)
    q = truth.quat[idx]
    t = truth.t[idx]
    h = np.concatenate(([t[1] - t[0] if t.size > 1 else 1.0], np.diff(t)))
    return Truth(t, q, _rates_from_quat(q, h), truth.f_body[idx], truth.acc_nav[idx], truth.movement[idx],
                 truth.temperature[idx], truth.g0)


#: Roll, pitch (deg) that put +z, -z, +x, -x, +y, -y of the sensor up.
SIX_POSES = ((0.0, 0.0), (180.0, 0.0), (0.0, -90.0), (0.0, 90.0), (-90.0, 0.0), (90.0, 0.0))


def static_poses(rate: float = 100.0, *, pose_s: float = 10.0, turn_s: float = 3.0,
                 poses: Sequence[tuple[float, float]] = SIX_POSES, temperature_c: float = 25.0,
                 temperature_end_c: Optional[float] = None, g0: float = 9.8189, seed: int = 0) -> Truth:
    """Static poses (roll, pitch in degrees; by default each sensor axis up and down) held
    for ``pose_s`` each, joined by ``turn_s`` turns: the six-position calibration recording.
    The temperature is constant, or ramps linearly to ``temperature_end_c``."""
    segs = []
    for i in range(len(poses)):
        segs.append((pose_s, False))
        if i < len(poses) - 1:
            segs.append((turn_s, True))
    t, seg, ph = _timeline(segs, rate, 0.0, np.random.default_rng(seed))
    pose_of = seg // 2
    nxt = np.minimum(pose_of + 1, len(poses) - 1)
    P = np.radians(np.asarray(poses, dtype=float))
    turning = seg % 2 == 1
    u = np.where(turning, _min_jerk(ph), 0.0)[:, None]
    rp = P[pose_of] * (1 - u) + P[nxt] * u
    euler = np.column_stack((rp, np.zeros(t.size)))
    temp = (np.full(t.size, temperature_c) if temperature_end_c is None
            else np.linspace(temperature_c, temperature_end_c, t.size))
    tr = _from_pose(t, euler, np.zeros((t.size, 3)), turning, temp, g0)
    return tr


def turntable(rate: float = 100.0, *, rates_deg_s: Sequence[float] = (-120.0, -60.0, -20.0, 20.0, 60.0, 120.0),
              spin_s: float = 10.0, pause_s: float = 3.0, temperature_c: float = 25.0, g0: float = 9.8189) -> Truth:
    """Rotation about each sensor axis in turn at each of ``rates_deg_s`` (held ``spin_s``),
    with pauses: the reference-rate recording for the gyroscope calibration (a rate table
    or robot axis turning the sensor about one of its axes at a time)."""
    n_seg = 3 * len(rates_deg_s)
    segs = [(pause_s, False)]
    for _ in range(n_seg):
        segs += [(spin_s, True), (pause_s, False)]
    t, seg, ph = _timeline(segs, rate, 0.0, np.random.default_rng(0))
    h = np.concatenate(([t[1] - t[0]], np.diff(t)))
    w = np.zeros((t.size, 3))
    k = (seg - 1) // 2
    spinning = seg % 2 == 1
    axis = np.clip(k // len(rates_deg_s), 0, 2)
    val = np.radians(np.asarray(rates_deg_s, dtype=float))[np.clip(k % len(rates_deg_s), 0, len(rates_deg_s) - 1)]
    # smooth ramps over the first and last 10 % of each spin
    ramp = np.minimum(1.0, np.minimum(ph, 1 - ph) / 0.1)
    w[np.arange(t.size), axis] = np.where(spinning, val * ramp, 0.0)
    # one continuous orientation: the table turns the sensor about its own axes
    q = _integrate(w, h, np.array([1.0, 0.0, 0.0, 0.0]))
    acc = np.zeros((t.size, 3))
    return Truth(t, q, w, _specific_force(q, acc, g0), acc, spinning, np.full(t.size, temperature_c), g0)
