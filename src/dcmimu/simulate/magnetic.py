"""A simulated magnetometer: the Earth's field, the sensor's iron, and disturbances, with truth.

The navigation frame of the simulations is ENU with y along magnetic north, so the truth
quaternion is directly what a heading filter should find (declination 0). The field the
magnetometer reads, in its own frame, is

    m = A (R^T (b_earth + d_room(t)) + d_body(t)) + h + noise

with R the true orientation (sensor → navigation), b_earth the Earth's field, d_room a
disturbance fixed in the room (a magnet or steel nearby), d_body one fixed to the sensor (a
magnet attached), A the soft iron (symmetric, near I) and h the hard iron. µT throughout.

>>> from dcmimu.simulate import platform_recording
>>> from dcmimu.simulate.magnetic import measure_mag, StationaryMagnet
>>> sim = platform_recording("handheld", 100.0)                       # doctest: +SKIP
>>> mag = measure_mag(sim.truth, disturbances=[StationaryMagnet(40.0, 30.0)])  # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from dcmimu.errors import InputError
from dcmimu.orientation import quat_conj, quat_rotate
from dcmimu.simulate.trajectories import Truth


def earth_field(norm_uT: float = 50.0, dip_deg: float = 65.0) -> np.ndarray:
    """The Earth's field in the navigation frame (east, north, up), µT; dip > 0 points down
    (northern hemisphere)."""
    d = math.radians(dip_deg)
    return np.array([0.0, norm_uT * math.cos(d), -norm_uT * math.sin(d)])


def _bump(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    """0 outside [start, start + duration], rising as sin² to 1 in the middle: a pass by."""
    x = np.clip((t - start) / duration, 0.0, 1.0)
    return np.sin(math.pi * x) ** 2


@dataclass(frozen=True)
class StationaryMagnet:
    """A magnet fixed in the room that the sensor passes: a field in the navigation frame that
    grows to ``peak_uT`` (direction ``direction``, navigation frame) and fades again over
    ``duration_s`` from ``start_s``."""

    start_s: float
    duration_s: float = 30.0
    peak_uT: float = 40.0
    direction: tuple[float, float, float] = (1.0, -0.3, 0.5)

    def room(self, t: np.ndarray) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        return _bump(t, self.start_s, self.duration_s)[:, None] * (self.peak_uT * d / np.linalg.norm(d))

    def active(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.start_s) & (t <= self.start_s + self.duration_s)


@dataclass(frozen=True)
class AttachedMagnet:
    """A magnet fixed to the sensor from ``start_s`` to ``end_s``: a constant extra field in
    the sensor frame (a change of hard iron), µT."""

    start_s: float
    end_s: float
    offset_uT: tuple[float, float, float] = (-6.5, -1.2, 57.8)  # as BROAD's trial 32 measures

    def body(self, t: np.ndarray) -> np.ndarray:
        on = ((t >= self.start_s) & (t < self.end_s)).astype(float)
        return on[:, None] * np.asarray(self.offset_uT, dtype=float)

    def active(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.start_s) & (t < self.end_s)


@dataclass(frozen=True)
class FerrousFloor:
    """Steel under the floor from ``start_s`` to ``end_s``: a steady change of the local field
    in the navigation frame, µT (it bends the field's direction and dip)."""

    start_s: float
    end_s: float
    change_uT: tuple[float, float, float] = (6.0, -4.0, -12.0)

    def room(self, t: np.ndarray) -> np.ndarray:
        on = ((t >= self.start_s) & (t < self.end_s)).astype(float)
        return on[:, None] * np.asarray(self.change_uT, dtype=float)

    def active(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.start_s) & (t < self.end_s)


Disturbance = Union[StationaryMagnet, AttachedMagnet, FerrousFloor]


@dataclass(frozen=True)
class MagRecording:
    """A simulated magnetometer and its truth."""

    mag: np.ndarray          #: (N, 3) measured field, sensor frame, µT (NaN where there is no sample)
    field: np.ndarray        #: (3,) the Earth's field, navigation frame (east, north, up), µT
    hard_iron: np.ndarray    #: (3,) µT
    soft_iron: np.ndarray    #: (3, 3)
    disturbed: np.ndarray    #: (N,) bool: some disturbance is active


def measure_mag(truth: Truth, *, field: Sequence[float] = tuple(earth_field()), hard_iron=(0.0, 0.0, 0.0),
                soft_iron=None, noise_uT: float = 0.5, disturbances: Sequence[Disturbance] = (),
                every: int = 1, seed: int = 0) -> MagRecording:
    """The magnetometer along ``truth`` (seeded). ``noise_uT`` is the per-sample standard
    deviation; ``every`` = k keeps one sample in k (a slower magnetometer; the others NaN)."""
    if every < 1 or int(every) != every:
        raise InputError(f"every must be a whole number >= 1, got {every!r}")
    if noise_uT < 0:
        raise InputError("noise_uT must be >= 0")
    rng = np.random.default_rng(seed)
    t = truth.t
    b = np.asarray(field, dtype=float)
    room = np.broadcast_to(b, (t.size, 3)).copy()
    body = np.zeros((t.size, 3))
    disturbed = np.zeros(t.size, dtype=bool)
    for d in disturbances:
        if hasattr(d, "room"):
            room += d.room(t)
        if hasattr(d, "body"):
            body += d.body(t)
        disturbed |= d.active(t)
    A = np.eye(3) if soft_iron is None else np.asarray(soft_iron, dtype=float)
    if A.shape != (3, 3):
        raise InputError("soft_iron must be 3×3")
    h = np.asarray(hard_iron, dtype=float)
    m = (quat_rotate(quat_conj(truth.quat), room) + body) @ A.T + h + noise_uT * rng.standard_normal((t.size, 3))
    if every > 1:
        keep = np.zeros(t.size, dtype=bool)
        keep[::int(every)] = True
        m[~keep] = np.nan
    return MagRecording(m, b, h, A, disturbed)
