"""Absolute heading from a magnetometer: a separate filter after the DCM filter.

The DCM filter estimates tilt and gyroscope bias and integrates a relative yaw. The heading
filter here reads its output orientation ``q_rel`` and the magnetometer, and estimates the
heading offset delta that makes it absolute: ``q_abs = Rz(delta - declination) ⊗ q_rel``,
sensor → ENU (x east, y north, z up). It never writes to the DCM filter: a magnetometer that
fails can only spoil the heading, never roll, pitch or the bias (the paper's design rule).

How it works (``docs/equations.md`` §9 has the equations):

- delta and a hard-iron offset h (sensor frame) are the states of a small Kalman filter; the
  field measured is modelled as the reference field turned into the sensor frame, plus h;
- the reference field (its horizontal and vertical parts) is taken from the first sample and
  then learnt slowly from undisturbed samples; its direction defines magnetic north;
- every sample is tested before it is used: the size and dip of the field against the
  reference's, and the innovation against its covariance. A disturbed sample is left out and
  the heading is carried by the bias-corrected gyroscope alone; a lasting disturbance also
  undoes the last 1.5 s before it was caught, and the samples after it count less for a while;
- a disturbance that turns with the sensor (a magnet or steel fixed to it) is recognised and
  becomes the new hard-iron offset; a magnetometer never calibrated is fitted (field and hard
  iron together) from its first turns; a field that stays put in the room far longer than the
  reference was ever confirmed becomes the reference (the filter started beside a magnet);
- :func:`axes_check` finds a magnetometer whose axes are not the IMU's.

:func:`run` is the batch form, :func:`smooth` the offline one; :class:`dcmimu.DCMIMU` runs the same compiled step per sample.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from dcmimu._kernels import heading as _hk
from dcmimu._kernels.aot import native as _native
from dcmimu.errors import InputError

#: Status of the magnetometer per sample (``Result.mag_status``).
MAG_USED, MAG_DISTURBED, MAG_MISSING, MAG_HARD_IRON, MAG_NEW_FIELD = (
    _hk.USED, _hk.DISTURBED, _hk.NO_MAG, _hk.HARD_IRON, _hk.NEW_FIELD)

_run_batch = _native(_hk.run_batch)  # ahead-of-time compiled when current (dcmimu._kernels.aot)
_periods_taken = _native(_hk.periods_taken)


@dataclass(frozen=True)
class HeadingParams:
    """Parameters of the heading filter. Field sizes are fractions of the reference field's
    magnitude, so they hold for any unit (µT, gauss, counts).

    Attributes
    ----------
    declination : float
        Magnetic declination, rad, positive east: the heading is then relative to true north.
    noise_rel : float
        Noise of one sample on each axis, fraction of the field (0.03: 1.3 µT of 45 µT). It
        sets the innovation test.
    noise_density_rel : float
        Noise density of each axis used by the update, fraction of the field per √Hz: one
        sample's variance is (noise_density_rel·|B|)²/dt, so the heading follows the
        magnetometer equally fast at any sampling rate. Its errors are mostly slow (iron
        left after calibration, the room's field varying from place to place), which this
        weights as they deserve, far below what white noise would earn.
    heading_noise : float
        Random walk of the heading offset, rad/√s: how fast the gyroscope's heading drifts.
        With the other defaults the heading follows the magnetometer with a time constant
        of about 10 s.
    rate_std : float
        Prior standard deviation of the heading's drift rate, rad/s: what the DCM filter
        leaves of the gyroscope's bias about the vertical, which the magnetometer can then
        learn (the DCM filter sees that component only at rest). 0 = no drift-rate state.
    rate_noise : float
        Random walk of that drift rate, rad/s/√s.
    hard_iron_std_rel, hard_iron_noise_rel : float
        Prior standard deviation and random walk (per √s) of the hard-iron offset, fractions
        of the field. 0 (default): the magnetometer is taken as calibrated (``dcmimu
        calibrate mag``) and h changes only when a fixed disturbance is recognised; learning
        it all the time trades heading for offset whenever the sensor turns little.
    norm_tol : float
        A sample is disturbed when |B| differs from the reference by more than this fraction.
    dip_tol : float
        ... or when its dip differs from the reference's by more than this, rad.
    gate : float
        ... or when its innovation is farther than this many standard deviations
        (Mahalanobis distance, 3 axes); 0 turns the test off.
    candidate_s : float
        Length of the windows over which a disturbance is examined, s.
    candidate_std_rel : float
        A disturbance is explained when its candidate varies by less than this (std per axis,
        fraction of the field) over a window.
    candidate_turn : float
        Least rotation of the sensor within a window before a disturbance that turns with it
        counts as a new hard-iron offset, rad (at rest the two kinds look alike); 0 = never.
    new_field_s : float
        Disturbance lasting this long (s) whose field stays put in the room becomes the new
        reference field, its direction taken from the heading carried so far; 0 = never
        (default: a magnet passed slowly looks like a new field, and the true north would be
        lost for good; a moderately different local field passes the tests anyway and is learnt).
    ref_tau_s : float
        Time constant for learning the reference's horizontal and vertical parts, s; 0 = keep
        the first sample's.
    recover : bool
        After the gyroscope carried the heading alone for long (a long disturbance, a gap),
        samples whose size and dip fit but whose direction does not pass the gate are watched:
        when, over a window of ``candidate_s`` while the sensor turns ``candidate_turn``, a
        quarter or more of them fail with the same discrepancy, the heading takes it over (a
        drifted heading gives the same discrepancy at every orientation; a disturbance does not).
    rollback_s : float
        When a disturbance has lasted 3 s, the heading offset goes back to its value this long
        (s) before the disturbance was detected: one that grows slowly (a magnet approached)
        passes the tests for its first seconds and drags the heading along. 0 = off.
    settle_s : float
        After a disturbance of at least 3 s the samples count less for a while: the update's
        noise is multiplied by 1 + 9·exp(−t / settle_s), t the time since it ended (s), since one
        that fades passes the tests before it is gone. 0 = off.
    rehome : bool
        A field that stays put in the room, through at least a full turn of the sensor, for
        three times as long as the reference was ever confirmed (and at least 20 s) becomes the
        reference, its horizontal part north: the filter started in a disturbance (beside a
        magnet or steel) and the reference was that disturbance.
    gap_s : float
        A step longer than this (s; 0 = off) is a gap in the log: the orientation's yaw was not
        turned across it (``Params.gap_s``, the same default), so the heading offset is found
        again from the first field sample after it that has the reference's size and dip (the
        reference field, the hard iron and the rate kept). Without, BROAD trial 07 with 2 s cut
        out stayed 23° off for 20 s, the field declared disturbed.
    self_cal_s, self_cal_turn : float
        Self-calibration of the hard iron: over windows of ``self_cal_s`` (s; 0 = off) in which
        the sensor turns at least ``self_cal_turn`` (rad) and most samples are found disturbed,
        the field and the hard iron are fitted jointly (m = Rᵀ v + h is linear in both, R from
        the gyroscope); a fit that explains the samples and changes the hard iron is taken
        over, heading included. It rescues a magnetometer that was never calibrated.
    """

    declination: float = 0.0
    noise_rel: float = 0.03
    noise_density_rel: float = 0.00177
    heading_noise: float = 0.0005
    rate_std: float = 0.0
    rate_noise: float = 1e-4
    hard_iron_std_rel: float = 0.0
    hard_iron_noise_rel: float = 0.0
    norm_tol: float = 0.05
    dip_tol: float = math.radians(5.0)
    gate: float = 4.0
    candidate_s: float = 2.0
    candidate_std_rel: float = 0.06
    candidate_turn: float = math.radians(30.0)
    new_field_s: float = 0.0
    ref_tau_s: float = 60.0
    recover: bool = True
    rollback_s: float = 1.5
    settle_s: float = 3.0
    rehome: bool = True
    self_cal_s: float = 10.0
    self_cal_turn: float = math.radians(90.0)
    gap_s: float = 0.25

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("recover", "rehome"):
                if not isinstance(v, bool):
                    raise InputError(f"HeadingParams.{f.name} must be True or False, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"HeadingParams.{f.name} must be a finite number, got {v!r}")
            if f.name == "declination":
                if abs(v) > math.pi:
                    raise InputError(f"HeadingParams.declination must be within ±π rad, got {v!r} "
                                     "(it is in radians: math.radians(deg))")
            elif v < 0 or v > 1e6:
                raise InputError(f"HeadingParams.{f.name} must be between 0 and 1e6, got {v!r}")
        for name in ("noise_rel", "noise_density_rel"):
            if getattr(self, name) <= 0:
                raise InputError(f"HeadingParams.{name} must be > 0")

    def to_array(self) -> np.ndarray:
        """The kernel's configuration vector."""
        by_slot = {"SIGMA_REL": self.noise_rel, "DENSITY_REL": self.noise_density_rel,
                   "Q_DELTA": self.heading_noise, "BETA_STD0": self.rate_std, "Q_BETA": self.rate_noise, "Q_H_REL": self.hard_iron_noise_rel,
                   "H_STD0_REL": self.hard_iron_std_rel, "NORM_TOL": self.norm_tol, "DIP_TOL": self.dip_tol,
                   "GATE2": self.gate ** 2, "CAND_S": self.candidate_s, "CAND_STD_REL": self.candidate_std_rel,
                   "CAND_ROT": self.candidate_turn, "NEW_FIELD_S": self.new_field_s, "REF_TAU_S": self.ref_tau_s,
                   "RECOVER": 1.0 if self.recover else 0.0, "ROLLBACK_S": self.rollback_s,
                   "SETTLE_S": self.settle_s, "SELF_S": self.self_cal_s, "SELF_TURN": self.self_cal_turn,
                   "REHOME": 1.0 if self.rehome else 0.0, "GAP_S": self.gap_s}
        return np.array([float(by_slot[row[0]]) for row in _hk.HCONFIG])


@dataclass(frozen=True)
class HeadingRun:
    """The heading filter over a recording: absolute quaternions and what went into them."""

    quat: np.ndarray        #: (N, 4) w, x, y, z, sensor → ENU (true north with the declination)
    offset: np.ndarray      #: (N,) delta - declination: absolute yaw = relative yaw + offset, rad
    heading_std: np.ndarray  #: (N,) standard deviation of the heading, rad
    status: np.ndarray      #: (N,) int8 MAG_* per sample
    state: np.ndarray       #: the kernel state after the last sample


def _good_rows(m: np.ndarray) -> np.ndarray:
    """The rows of an N×3 magnetometer array that are a sample: finite and not zero."""
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.linalg.norm(m, axis=1)
    return np.isfinite(size) & (size > 0)


def usable(mag: np.ndarray) -> bool:
    """Whether a magnetometer array (N×3) has at least one finite, non-zero sample (loggers
    without a magnetometer often write zeros in its columns)."""
    return bool(_good_rows(np.asarray(mag, dtype=float)).any())


def as_mag(mag, n: int, require_sample: bool = True) -> np.ndarray:
    """The magnetometer as an (n, 3) float64 array (rows of NaN = no sample), or InputError
    (also when no row is usable, unless ``require_sample`` is False: a later part of a recording)."""
    if np.iscomplexobj(mag):
        raise InputError("mag must be real numbers, got complex values")
    try:
        m = np.ascontiguousarray(mag, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("mag must be an N×3 array of numbers") from None
    if m.ndim != 2 or m.shape[1] != 3:
        raise InputError(f"mag must be N×3 (one row per gyroscope sample), got shape {m.shape}")
    if m.shape[0] != n:
        raise InputError(f"mag has {m.shape[0]} rows but the gyroscope {n}: give one row per IMU sample, "
                         "NaN where there is no magnetometer sample (dcmimu.io aligns slower magnetometers)")
    m = m.copy()
    m[~np.isfinite(m).all(axis=1)] = np.nan
    size = np.linalg.norm(m, axis=1)
    if np.nanmax(size, initial=0.0) > 1e9:
        raise InputError(f"mag reaches {np.nanmax(size):.3g}: no magnetometer reads that (wrong column?)")
    good = _good_rows(m)
    if require_sample and not good.any():
        raise InputError("mag has no finite, non-zero sample: nothing to take a heading from")
    m[~good] = np.nan
    return m


def run(q_rel: np.ndarray, mag: np.ndarray, dt: np.ndarray, params: Optional[HeadingParams] = None,
        state: Optional[np.ndarray] = None) -> HeadingRun:
    """The heading filter over a whole recording.

    Parameters
    ----------
    q_rel : (N, 4) ndarray
        The DCM filter's orientations (``Result.quat`` without a magnetometer).
    mag : (N, 3) ndarray
        Magnetometer, sensor frame, any unit; NaN rows where there is no sample.
    dt : (N,) ndarray
        Sample periods, s.
    params : HeadingParams, optional
    state : ndarray, optional
        A kernel state to continue from (``HeadingRun.state``).
    """
    params = params or HeadingParams()
    q_rel = np.ascontiguousarray(q_rel, dtype=np.float64)
    mag = np.ascontiguousarray(mag, dtype=np.float64)
    dt = np.ascontiguousarray(dt, dtype=np.float64)
    n = q_rel.shape[0] if q_rel.ndim == 2 else -1
    if q_rel.shape != (n, 4) or mag.shape != (n, 3) or dt.shape != (n,):
        raise InputError(f"q_rel, mag and dt must have shapes (N, 4), (N, 3) and (N,), got "
                         f"{q_rel.shape}, {mag.shape} and {dt.shape}")
    hs = np.zeros(_hk.HST_LEN) if state is None else np.array(state, dtype=np.float64)
    if hs.shape != (_hk.HST_LEN,):
        raise InputError(f"state must have {_hk.HST_LEN} entries, got shape {hs.shape}")
    out_q = np.empty((n, 4))
    delta = np.empty(n)
    std = np.empty(n)
    status = np.empty(n, dtype=np.int8)
    _run_batch(hs, params.to_array(), q_rel, mag, dt, float(params.declination), out_q, delta, std, status)
    return HeadingRun(out_q, delta - params.declination, std, status, hs)


def periods_taken(dt: np.ndarray, status: np.ndarray, pend: float = 0.0) -> np.ndarray:
    """The periods to run the heading filter with, from the DCM filter's: a sample the DCM
    filter took gets its own period plus the time its skipped gyroscope samples
    (``status`` 2) carried over before it (``pend`` from before the first row), as the DCM
    filter integrated it; a run of skipped samples longer than ``HeadingParams.gap_s`` is
    then a gap for the heading filter as well."""
    dt = np.ascontiguousarray(dt, dtype=np.float64)
    status = np.ascontiguousarray(status, dtype=np.int8)
    out = np.empty_like(dt)
    _periods_taken(dt, status, float(pend), out)
    return out


def disturbance_margins(status: np.ndarray, dt: np.ndarray, before_s: float, after_s: float,
                        min_s: float = _hk.SETTLE_MIN_S) -> np.ndarray:
    """Samples within ``before_s`` before and ``after_s`` after each disturbance (a run of
    MAG_DISTURBED, magnetometer-less samples not breaking it) that lasted at least ``min_s``:
    where a disturbance that grows or fades slowly still passes the tests."""
    t = np.cumsum(dt)
    out = np.zeros(status.shape[0], dtype=bool)
    disturbed = status == MAG_DISTURBED
    seen = status != MAG_MISSING
    idx = np.flatnonzero(seen)
    if idx.size == 0:
        return out
    d = disturbed[idx]
    edges = np.flatnonzero(np.diff(np.concatenate(([0], d.astype(np.int8), [0]))))
    for a, e in zip(edges[::2], edges[1::2]):   # runs [a, e) of disturbed samples among those seen
        i0, i1 = idx[a], idx[e - 1]
        if t[i1] - t[i0] < min_s:
            continue
        out[(t >= t[i0] - before_s) & (t < t[i0])] = True
        out[(t > t[i1]) & (t <= t[i1] + after_s)] = True
    return out


def smooth(q_rel: np.ndarray, mag: np.ndarray, dt: np.ndarray, params: Optional[HeadingParams] = None) -> HeadingRun:
    """Offline heading: the filter run forward and backward in time, the two offsets combined
    by their variances (a two-filter smoother), so that a disturbed stretch is filled from both
    sides. Looking at the whole record, it also leaves out the seconds just before and after
    each lasting disturbance (``2·rollback_s`` before, ``settle_s`` after), where its edges
    still pass the tests: a first forward pass finds them."""
    params = params or HeadingParams()
    first = run(q_rel, mag, dt, params)
    edge = disturbance_margins(first.status, dt, 2.0 * params.rollback_s, params.settle_s)
    if edge.any():
        mag = mag.copy()
        mag[edge] = np.nan
    fw = run(q_rel, mag, dt, params)
    bw = run(q_rel[::-1], mag[::-1], dt[::-1], params)
    vf, vb = fw.heading_std ** 2, bw.heading_std[::-1] ** 2
    df, db = fw.offset, bw.offset[::-1]
    diff = np.angle(np.exp(1j * (db - df)))  # the backward offset relative to the forward one, wrapped
    w = vf / np.maximum(vf + vb, 1e-300)
    off = df + w * diff
    std = np.sqrt(vf * vb / np.maximum(vf + vb, 1e-300))
    from dcmimu.orientation import quat_about_z, quat_mul

    q = quat_mul(quat_about_z(off), q_rel)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    status = np.where(fw.status == MAG_USED, fw.status, bw.status[::-1]).astype(np.int8)
    status[edge] = MAG_DISTURBED
    return HeadingRun(q, off, std, status, fw.state)


#: The 48 signed permutations of the axes (rows of a matrix A: mag_in_imu_axes = A · mag).
def _signed_permutations() -> list[np.ndarray]:
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            A = np.zeros((3, 3))
            for row, (col, sg) in enumerate(zip(perm, signs)):
                A[row, col] = sg
            out.append(A)
    return out


def axes_name(A: np.ndarray) -> str:
    """A signed permutation as the CLI writes it, e.g. "y,x,-z" (row i: which magnetometer axis
    is the IMU's axis i)."""
    parts = []
    for row in np.asarray(A):
        j = int(np.flatnonzero(row)[0])
        parts.append(("-" if row[j] < 0 else "") + "xyz"[j])
    return ",".join(parts)


def parse_axes(text: str) -> np.ndarray:
    """ "y,x,-z" -> the signed permutation matrix (InputError for anything else)."""
    parts = [p.strip().lower() for p in str(text).split(",")]
    A = np.zeros((3, 3))
    seen = set()
    for i, p in enumerate(parts if len(parts) == 3 else []):
        sign = -1.0 if p.startswith("-") else 1.0
        ax = p.lstrip("+-")
        if ax not in ("x", "y", "z") or ax in seen:
            break
        seen.add(ax)
        A[i, "xyz".index(ax)] = sign
    if len(seen) != 3:
        raise InputError(f"magnetometer axes must name x, y and z once each with an optional sign, "
                         f"e.g. y,x,-z (CLI: --mag-axes), got {text!r}")
    return A


def axes_check(q_rel: np.ndarray, mag: np.ndarray, dt: np.ndarray, window_s: float = 10.0) -> tuple[np.ndarray, float]:
    """Which signed permutation of the magnetometer's axes fits the IMU's best.

    Over windows of ``window_s``, the field seen through the gyroscope's orientation R must be
    m = Rᵀ v + h (v the field, h the hard iron; both fitted per window, linear). Returns the
    best of the 48 signed permutations A (use A · mag) and how much better it fits than the
    axes as given (the ratio of the residuals; about 1 when the axes are right or the
    recording turns too little to tell).
    """
    from scipy.spatial.transform import Rotation

    ok = np.isfinite(mag).all(axis=1)
    t = np.cumsum(dt)
    R = Rotation.from_quat(np.asarray(q_rel)[:, [1, 2, 3, 0]]).as_matrix()  # body -> navigation
    perms = _signed_permutations()
    rss = np.zeros(len(perms))
    edges = np.arange(t[0], t[-1] + window_s, window_s)
    for a, b in zip(edges[:-1], edges[1:]):
        k = np.flatnonzero(ok & (t >= a) & (t < b))
        if k.size < 20:
            continue
        Rt = R[k].transpose(0, 2, 1)                       # navigation -> body
        # rows of m_i = sum_j Rt[i, j] v_j + h_i: design (3n x 6)
        D = np.zeros((3 * k.size, 6))
        for i in range(3):
            D[i::3, :3] = Rt[:, i, :]
            D[i::3, 3 + i] = 1.0
        pinv = np.linalg.pinv(D)
        for n, A in enumerate(perms):
            y = (mag[k] @ A.T).reshape(-1)
            r = y - D @ (pinv @ y)
            rss[n] += float(r @ r)
    if not rss.any():
        return np.eye(3), 1.0
    best = int(np.argmin(rss))
    given = next(n for n, A in enumerate(perms) if np.array_equal(A, np.eye(3)))
    return perms[best], float(np.sqrt(rss[given] / max(rss[best], 1e-300)))
