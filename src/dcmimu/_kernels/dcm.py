"""Compiled DCM-IMU step (numba, float64).

Numbers in, numbers out: nothing here imports the rest of the package.

:func:`step` advances the filter by one sample as a short sequence of stages (start,
predict, record, rest detection, rest transitions, carried low-pass, accelerometer variance,
accelerometer update, zero-rate update, low-pass shift, projection, yaw), each a function
of its own. The six-state filter (c, b) and the nine-state one with gyroscope scale errors
(c, b, k) run the same stages; they differ only in which generated covariance algebra
(:mod:`._ekf`) a stage calls. The streaming entry point :func:`stream_update` and the batch
loop :func:`run_batch` both call :func:`step`, so the two paths cannot drift apart.

The state ``st`` and configuration ``cfg`` layouts are declared once, in :mod:`.layout`
(``docs/layout.md``); the method is written out in ``docs/equations.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dcmimu._kernels import _ekf
from dcmimu._kernels.layout import *  # noqa: F403 (the I_* and C_* slot constants)
from dcmimu._kernels.layout import tri as _tri

STATUS_OK = 0
STATUS_PREDICT_ONLY = 1
STATUS_SKIPPED = 2
STATUS_RESTARTED = 3

#: Readings beyond any inertial sensor's range are invalid samples, not motion: no MEMS
#: gyroscope reads more than about 100 rad/s (6000 deg/s), no IMU accelerometer more than a few
#: hundred g. A gyroscope reading past GYR_LIMIT is skipped like a missing one, an
#: accelerometer reading past ACC_LIMIT means predict only.
GYR_LIMIT = 1000.0
ACC_LIMIT = 1.0e4
#: Sample periods the filter accepts, s: from 1 MHz to about a day between samples (outside
#: these the low-pass gains round to 0 or 1 and the state would not be finite).
H_MIN = 1e-6
H_MAX = 1e5
#: In a still start with REST_START_TILT, the drift test's tolerance times this: its reference,
#: set after one low-pass time constant, is a mean of fewer samples than the later low-pass.
START_DRIFT_TOL = 1.5

# _nrt=False: these kernels allocate nothing, and without numba's reference counting the
# stage functions can pass ``st`` and take views of it for free (with it, the atomic
# increments and decrements cost 0.1-0.2 us a step)
_NB = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)
#: The stage functions and their helpers are inlined into :func:`step` (numba IR inlining): a
#: call passes every array as seven values and keeps the compiler from optimising across the
#: stages; inlined, the published filter runs in about three quarters of the time
#: (``benchmarks/speed.py``). :func:`step` itself stays a function, called once per sample.
_STAGE = dict(_NB, inline="always")
#: Position of (i, j), i <= j, in an n x n upper triangle (compiled, for the kernels).
tri = njit(**_STAGE)(_tri)

#: Upper-triangle positions of the bias variances (3,3), (4,4), (5,5) and of the (b, b) block,
#: for the 6- and the 9-state covariance.
BB6 = (_tri(3, 3, 6), _tri(3, 4, 6), _tri(3, 5, 6), _tri(4, 4, 6), _tri(4, 5, 6), _tri(5, 5, 6))
BB9 = (_tri(3, 3, 9), _tri(3, 4, 9), _tri(3, 5, 9), _tri(4, 4, 9), _tri(4, 5, 9), _tri(5, 5, 9))
#: Positions of (0,0), (0,1), (0,2), (1,1), (1,2), (2,2) in the 6-state triangle (the (c, c) block).
CC6 = (_tri(0, 0, 6), _tri(0, 1, 6), _tri(0, 2, 6), _tri(1, 1, 6), _tri(1, 2, 6), _tri(2, 2, 6))
T6 = _tri(5, 5, 6) + 1
T9 = _tri(8, 8, 9) + 1


@njit(**_STAGE)
def n_states(st):
    """6, or 9 once the covariance holds the scale-error states."""
    return 9 if st[I_NINE] != 0.0 else 6


@njit(**_STAGE)
def rotation(w0, w1, w2, h):
    """Transition matrix A (row-major 9-tuple) of a vector fixed in the world, seen from a
    frame turning at w (rad/s) for h (s): v(t + h) = A v(t), A = exp(-[w]x h) exactly."""
    n2 = w0 * w0 + w1 * w1 + w2 * w2
    th2 = n2 * h * h
    if th2 < 0.01:
        # series of sin(th)/|w| and (1 - cos(th))/|w|^2 for th < 0.1 rad: the first omitted
        # terms are below 3e-14 relative, so this is exact in float64 and needs no sqrt/sin/cos
        sn = h * (1.0 - th2 * (1.0 / 6.0 - th2 * (1.0 / 120.0 - th2 * (1.0 / 5040.0))))
        cs = h * h * (0.5 - th2 * (1.0 / 24.0 - th2 * (1.0 / 720.0 - th2 * (1.0 / 40320.0))))
        ct = 1.0 - n2 * cs
    else:
        n = math.sqrt(n2)
        th = n * h
        sn = math.sin(th) / n
        ct = math.cos(th)
        cs = (1.0 - ct) / n2
    return (ct + cs * w0 * w0, sn * w2 + cs * w0 * w1, -sn * w1 + cs * w0 * w2,
            -sn * w2 + cs * w1 * w0, ct + cs * w1 * w1, sn * w0 + cs * w1 * w2,
            sn * w1 + cs * w2 * w0, -sn * w0 + cs * w2 * w1, ct + cs * w2 * w2)


@njit(**_STAGE)
def _inv3(s00, s01, s02, s11, s12, s22):
    """Upper triangle of the inverse of a symmetric 3x3 matrix, by its adjugate."""
    i00 = s11 * s22 - s12 * s12
    i01 = s02 * s12 - s01 * s22
    i02 = s01 * s12 - s02 * s11
    i11 = s00 * s22 - s02 * s02
    i12 = s01 * s02 - s00 * s12
    i22 = s00 * s11 - s01 * s01
    idet = 1.0 / (s00 * i00 + s01 * i01 + s02 * i02)
    return i00 * idet, i01 * idet, i02 * idet, i11 * idet, i12 * idet, i22 * idet


@njit(**_STAGE)
def set_dcm(st, c1, c2, c3):
    """Set the DCM vector (unit) and the first row of R that goes with the yaw of CY, SY."""
    st[I_C] = c1
    st[I_C + 1] = c2
    st[I_C + 2] = c3
    d = math.sqrt(c2 * c2 + c3 * c3)
    cy = st[I_CY]
    sy = st[I_SY]
    if d < 1e-9:  # pitch of +-90 deg: roll is undefined, take it as 0
        st[I_ROW] = 0.0
        st[I_ROW + 1] = -sy
        st[I_ROW + 2] = -c1 * cy
        return
    st[I_ROW] = cy * d
    st[I_ROW + 1] = -(c3 * sy + c1 * c2 * cy) / d
    st[I_ROW + 2] = (c2 * sy - c1 * c3 * cy) / d


@njit(**_STAGE)
def _turn_sensitivity(st, A, n0, n1, n2):
    """S- = A S - [n]x for the low-pass sensitivity S = d m / d b (n = h g0 c_mid)."""
    S = I_SLP
    s00, s01, s02 = st[S], st[S + 1], st[S + 2]
    s10, s11, s12 = st[S + 3], st[S + 4], st[S + 5]
    s20, s21, s22 = st[S + 6], st[S + 7], st[S + 8]
    st[S + 0] = A[0] * s00 + A[1] * s10 + A[2] * s20
    st[S + 1] = A[0] * s01 + A[1] * s11 + A[2] * s21 + n2
    st[S + 2] = A[0] * s02 + A[1] * s12 + A[2] * s22 - n1
    st[S + 3] = A[3] * s00 + A[4] * s10 + A[5] * s20 - n2
    st[S + 4] = A[3] * s01 + A[4] * s11 + A[5] * s21
    st[S + 5] = A[3] * s02 + A[4] * s12 + A[5] * s22 + n0
    st[S + 6] = A[6] * s00 + A[7] * s10 + A[8] * s20 + n1
    st[S + 7] = A[6] * s01 + A[7] * s11 + A[8] * s21 - n0
    st[S + 8] = A[6] * s02 + A[7] * s12 + A[8] * s22


@njit(**_STAGE)
def _turn_sensitivity_k(st, A, n0, n1, n2, u0, u1, u2):
    """S_k- = A S_k - [n]x diag(u) for the low-pass sensitivity S_k = d m / d k (n = h g0 c_mid)."""
    S = I_SK
    s00, s01, s02 = st[S], st[S + 1], st[S + 2]
    s10, s11, s12 = st[S + 3], st[S + 4], st[S + 5]
    s20, s21, s22 = st[S + 6], st[S + 7], st[S + 8]
    st[S + 0] = A[0] * s00 + A[1] * s10 + A[2] * s20
    st[S + 1] = A[0] * s01 + A[1] * s11 + A[2] * s21 + n2 * u1
    st[S + 2] = A[0] * s02 + A[1] * s12 + A[2] * s22 - n1 * u2
    st[S + 3] = A[3] * s00 + A[4] * s10 + A[5] * s20 - n2 * u0
    st[S + 4] = A[3] * s01 + A[4] * s11 + A[5] * s21
    st[S + 5] = A[3] * s02 + A[4] * s12 + A[5] * s22 + n0 * u2
    st[S + 6] = A[6] * s00 + A[7] * s10 + A[8] * s20 + n1 * u0
    st[S + 7] = A[6] * s01 + A[7] * s11 + A[8] * s21 - n0 * u1
    st[S + 8] = A[6] * s02 + A[7] * s12 + A[8] * s22


@njit(**_STAGE)
def init_state(st, c, b, p_dcm2, p_bias2):
    """Fill ``st`` with DCM vector ``c`` (normalised), bias ``b`` and diagonal P0, yaw 0."""
    st[:] = 0.0
    n = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    for i in range(3):
        st[I_C + i] = c[i] / n
        st[I_B + i] = b[i]
        st[I_P + tri(i, i, 6)] = p_dcm2
        st[I_P + tri(3 + i, 3 + i, 6)] = p_bias2
    st[I_CY] = 1.0
    st[I_P0C] = p_dcm2
    st[I_P0B] = p_bias2
    set_dcm(st, st[I_C], st[I_C + 1], st[I_C + 2])
    for i in range(3):
        st[I_ACC + i] = np.nan


@njit(**_STAGE)
def _state_finite(st):
    """Are x, the covariance's diagonal, the yaw's cosine and sine and the low-pass finite? (one
    sum: a NaN or inf shows; one that starts off the diagonal reaches it, and c, within a step)"""
    n = 9 if st[I_NINE] != 0.0 else 6
    acc = st[I_CY] + st[I_SY] + st[I_M] + st[I_M + 1] + st[I_M + 2]
    for i in range(n):
        acc += st[I_C + i] + st[I_P + tri(i, i, n)]
    return math.isfinite(acc)


@njit(**_STAGE)
def _restart(st, cfg, ax, ay, az, acc_ok):
    """Start the filter again, as at its first sample, after a step that would have left the
    state non-finite: c from this accelerometer sample (else vertical), b = 0, P0, the yaw kept
    where it was (NaN-safe), counters kept."""
    yaw = math.atan2(st[I_SY], st[I_CY])
    if not math.isfinite(yaw):
        yaw = 0.0
    nstep = st[I_NSTEP]
    nskip = st[I_SKIP]
    p0c = st[I_P0C]
    p0b = st[I_P0B]
    na = math.sqrt(ax * ax + ay * ay + az * az) if acc_ok else 0.0
    c = (ax / na, ay / na, az / na) if acc_ok and na > 0.0 and math.isfinite(na) else (0.0, 0.0, 1.0)
    init_state(st, c, (0.0, 0.0, 0.0), p0c, p0b)
    if cfg[C_SCALE_P0] > 0.0:
        init_cov9(st, cfg[C_SCALE_P0])
    st[I_INIT] = 1.0
    st[I_CY] = math.cos(yaw)
    st[I_SY] = math.sin(yaw)
    st[I_NSTEP] = nstep
    st[I_SKIP] = nskip
    return STATUS_RESTARTED


@njit(**_STAGE)
def _across_gap(st, cfg, h):
    """Stage 0: a step longer than GAP_S. The motion across it is unknown: this sample's rate
    over the whole gap would turn c by an angle the sensor never turned (a hand at 50 deg/s
    over 2 s: 100 deg), and the follow and slow-innovation statistics would take that jump
    for the accelerometer not following gravity. The sample's rate stands for the last GAP_S
    of the gap only (the period returned, to integrate it over); c's variance (per axis)
    grows by the tilt the sensor may have made over the rest of it, dh = h - GAP_S: D dh^2 / 3 (D
    the mean squared tilt rate of the follow statistics), but no more than two tilts drawn
    from the spread the recent past showed differ by, 2 CVAR / 3 (a vehicle's tilt stays
    within a few degrees however long the gap, a hand's does not); at most 1; c is no
    longer correlated with b and k. The carried low-pass starts again from the next sample
    (its samples were carried by a rotation nobody measured), as do the follow window, the
    direction-noise differences and the still period. b, k, their covariance (grown by
    their random walk over dh) and the yaw are kept."""
    n = 9 if st[I_NINE] != 0.0 else 6
    hs = cfg[C_GAP_S]
    # the tilt: c uncorrelated with b and k, its variance grown
    D = st[I_TILT2] if cfg[C_HOLD] > 0.0 else 0.0
    dh = h - hs  # what this sample's rate does not stand for
    grow = min(D * dh * dh, 2.0 * st[I_CVAR]) / 3.0 if D > 0.0 else 0.0
    for i in range(3):
        for j in range(3, n):
            st[I_P + tri(i, j, n)] = 0.0
        v = st[I_P + tri(i, i, n)]
        st[I_P + tri(i, i, n)] = max(v, min(v + grow, 1.0))  # 1: a unit vector's components
    f = dh if cfg[C_DENSITY] != 0.0 else h * h - hs * hs  # the prediction adds the rest
    for i in range(3, 6):
        st[I_P + tri(i, i, n)] += f * cfg[C_Q_BIAS2]
    if n == 9:
        for i in range(6, 9):
            st[I_P + tri(i, i, n)] += f * cfg[C_Q_SCALE_K]
    # the carried low-pass and its sensitivities start again (not the start window: c is kept)
    st[I_W] = 0.0
    st[I_WSTART] = 0.0
    st[I_WEXT] = 0.0
    for i in range(9):
        st[I_SLP + i] = 0.0
        st[I_SK + i] = 0.0
    # a new follow window (from the next sample), new second differences, a new still period
    _put3(st[I_APREV:I_APREV + 3], 0.0, 0.0, 0.0)
    _put3(st[I_ELAST:I_ELAST + 3], 0.0, 0.0, 0.0)
    st[I_FOLT] = 0.0
    st[I_REST_T] = 0.0
    return hs


@njit(**_STAGE)
def init_cov9(st, p_scale2):
    """Turn the 6-state triangle in P into the 9-state one; the scale errors uncorrelated,
    variance p_scale2."""
    for i in range(T6):  # the old triangle to scratch first: the new one overwrites it
        st[I_GAIN + i] = st[I_P + i]
    for i in range(9):
        for j in range(i, 9):
            st[I_P + tri(i, j, 9)] = st[I_GAIN + tri(i, j, 6)] if j < 6 else (p_scale2 if i == j else 0.0)
    st[I_NINE] = 1.0


@njit(**_STAGE)
def _start(st, cfg, gx, gy, gz, ax, ay, az, acc_ok, h):
    """Stage 1: c from the first accelerometer sample, the low-passes' first values, the
    low-pass gains for this period (once while h stays the same), the 9-state covariance."""
    if cfg[C_INIT_ACCEL] != 0.0 and st[I_INIT] == 0.0:
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if math.isfinite(na) and na > 0.0:
            set_dcm(st, ax / na, ay / na, az / na)
            st[I_INIT] = 1.0
            _reset_c_cov(st, cfg)  # c is now known to the accuracy of one sample
    if st[I_LPINIT] == 0.0 and acc_ok:
        st[I_M] = st[I_ALP] = ax
        st[I_M + 1] = st[I_ALP + 1] = ay
        st[I_M + 2] = st[I_ALP + 2] = az
        st[I_GLP] = gx
        st[I_GLP + 1] = gy
        st[I_GLP + 2] = gz
        st[I_LPINIT] = 1.0
        on = cfg[C_START_S] > 0.0 and cfg[C_ACC_LP_S] > 0.0 and cfg[C_INIT_ACCEL] != 0.0
        st[I_WSTART] = 1.0 - math.exp(-cfg[C_START_S] / cfg[C_ACC_LP_S]) if on else 0.0
        on = on and cfg[C_START_EXTEND_S] > cfg[C_START_S]
        st[I_WEXT] = 1.0 - math.exp(-cfg[C_START_EXTEND_S] / cfg[C_ACC_LP_S]) if on else 0.0
    if h != st[I_HLAST]:
        st[I_HLAST] = h
        st[I_KLP] = 1.0 - math.exp(-h / cfg[C_ACC_LP_S]) if cfg[C_ACC_LP_S] > 0.0 else 1.0
        st[I_KREST] = 1.0 - math.exp(-h / cfg[C_REST_LP_S])
        st[I_KDEV] = 1.0 - math.exp(-5.0 * h / cfg[C_REST_LP_S])
        st[I_KGSLOW] = 1.0 - math.exp(-0.25 * h / cfg[C_REST_LP_S])
        st[I_KNORM] = 1.0 - math.exp(-h / cfg[C_SUSTAINED_TAU_S]) if cfg[C_SUSTAINED_R_S] > 0.0 else 0.0
        on = cfg[C_SLOWINN_R_S] > 0.0
        st[I_KINS] = 1.0 - math.exp(-h / cfg[C_SLOWINN_SMOOTH_S]) if on else 0.0
        st[I_KINV] = 1.0 - math.exp(-h / cfg[C_SLOWINN_TAU_S]) if on else 0.0
        on = cfg[C_HOLD] > 0.0 and cfg[C_HOLD_NOISE_Z] > 0.0
        st[I_KNOISE] = 1.0 - math.exp(-h / cfg[C_FOLLOW_S]) if on else 0.0
    if cfg[C_SCALE_P0] > 0.0 and st[I_NINE] == 0.0:
        init_cov9(st, cfg[C_SCALE_P0])


@njit(**_STAGE)
def _reset_c_cov(st, cfg):
    """The rows of c in P: variance P_DCM2_ACCEL, uncorrelated (P_DCM2_ACCEL 0: unchanged)."""
    if cfg[C_P_DCM2_ACCEL] > 0.0:
        n = n_states(st)
        for i in range(3):
            for j in range(i, n):
                st[I_P + tri(i, j, n)] = cfg[C_P_DCM2_ACCEL] if j == i else 0.0


@njit(**_STAGE)
def _predict(st, cfg, gx, gy, gz, h, nine):
    """Stage 2: c- = c + h (c x w) (paper) or exp(-[w]x h) c, P- = F P F^T + Q(h). Leaves the
    previous c in PC, u = g - b in U, w in WR, A and s of F in A and S, c- in C."""
    pc0 = st[I_C]
    pc1 = st[I_C + 1]
    pc2 = st[I_C + 2]
    u0 = gx - st[I_B]
    u1 = gy - st[I_B + 1]
    u2 = gz - st[I_B + 2]
    if nine:
        w0 = (1.0 - st[I_K]) * u0
        w1 = (1.0 - st[I_K + 1]) * u1
        w2 = (1.0 - st[I_K + 2]) * u2
    else:
        w0 = u0
        w1 = u1
        w2 = u2
    qw = cfg[C_Q_DCM2] + cfg[C_Q_SCALE2] * (w0 * w0 + w1 * w1 + w2 * w2)
    f = h if cfg[C_DENSITY] != 0.0 else h * h  # Q = h q (densities) or h^2 q (paper)
    qd = f * qw + cfg[C_P_INCREMENT]
    qb = f * cfg[C_Q_BIAS2] + cfg[C_P_INCREMENT]
    qk = f * cfg[C_Q_SCALE_K]
    P = st[I_P:I_P + T9]
    if cfg[C_EXACT] == 0.0:
        c0 = pc0 + h * (pc1 * w2 - pc2 * w1)
        c1 = pc1 + h * (pc2 * w0 - pc0 * w2)
        c2 = pc2 + h * (pc0 * w1 - pc1 * w0)
        A = (1.0, h * w2, -h * w1, -h * w2, 1.0, h * w0, h * w1, -h * w0, 1.0)
        s0 = h * pc0
        s1 = h * pc1
        s2 = h * pc2
        if not nine:
            _ekf.predict_cov(P, pc0, pc1, pc2, w0, w1, w2, h, qd, qb)
    else:
        A = rotation(w0, w1, w2, h)
        c0 = A[0] * pc0 + A[1] * pc1 + A[2] * pc2
        c1 = A[3] * pc0 + A[4] * pc1 + A[5] * pc2
        c2 = A[6] * pc0 + A[7] * pc1 + A[8] * pc2
        # d c- / d b = -h [c_mid]x (first order in h, about the middle of the step)
        s0 = 0.5 * h * (pc0 + c0)
        s1 = 0.5 * h * (pc1 + c1)
        s2 = 0.5 * h * (pc2 + c2)
        if not nine:
            _ekf.predict_cov_rot(P, A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8], s0, s1, s2, qd, qb)
    if nine:
        _ekf.predict_cov9(P, A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8],
                          s0, s1, s2, u0, u1, u2, qd, qb, qk)
    _put3(st[I_PC:I_PC + 3], pc0, pc1, pc2)
    _put3(st[I_U:I_U + 3], u0, u1, u2)
    _put3(st[I_WR:I_WR + 3], w0, w1, w2)
    _put3(st[I_S:I_S + 3], s0, s1, s2)
    _put3(st[I_C:I_C + 3], c0, c1, c2)
    for i in range(9):
        st[I_A + i] = A[i]


@njit(**_STAGE)
def _put3(v, v0, v1, v2):
    """v[0:3] = v0, v1, v2 (v a 3-slot view of st: one compiled version for every slot)."""
    v[0] = v0
    v[1] = v1
    v[2] = v2


@njit(**_STAGE)
def _record(st, nine):
    """Stage 3 (smoother only): keep x-, P-, A, s (and u) of this step in REC."""
    n = 9 if nine else 6
    T = T9 if nine else T6
    R = I_REC
    for i in range(n):
        st[R + i] = st[I_C + i]
    for i in range(T):
        st[R + n + i] = st[I_P + i]
    for i in range(9):
        st[R + n + T + i] = st[I_A + i]
    for i in range(3):
        st[R + n + T + 9 + i] = st[I_S + i]
        if nine:
            st[R + n + T + 12 + i] = st[I_U + i]


@njit(**_STAGE)
def _detect_rest(st, cfg, gx, gy, gz, ax, ay, az, acc_ok, h, pb0, pb1, pb2):
    """Stage 4: at rest when the gyroscope and the accelerometer have stayed close to their
    low-passes for REST_MIN_S, the steady rate is explained by the bias (gate, with the bias
    variances pb of the previous step) and the accelerometer has not drifted."""
    if cfg[C_REST_GYR] <= 0.0:
        return False
    # weight-normalised: begun as the first sample, the low-passes would carry its noise for a
    # time constant, and the deviations from them would take a still start for motion
    st[I_RW] += st[I_KREST] * (1.0 - st[I_RW])
    k = st[I_KREST] / st[I_RW]
    st[I_GLP] += k * (gx - st[I_GLP])
    st[I_GLP + 1] += k * (gy - st[I_GLP + 1])
    st[I_GLP + 2] += k * (gz - st[I_GLP + 2])
    st[I_RWSLOW] += st[I_KGSLOW] * (1.0 - st[I_RWSLOW])
    ks = st[I_KGSLOW] / st[I_RWSLOW]
    st[I_GSLOW] += ks * (gx - st[I_GSLOW])
    st[I_GSLOW + 1] += ks * (gy - st[I_GSLOW + 1])
    st[I_GSLOW + 2] += ks * (gz - st[I_GSLOW + 2])
    dg = (gx - st[I_GLP]) ** 2 + (gy - st[I_GLP + 1]) ** 2 + (gz - st[I_GLP + 2]) ** 2
    da = 0.0
    if acc_ok:
        st[I_ALP] += k * (ax - st[I_ALP])
        st[I_ALP + 1] += k * (ay - st[I_ALP + 1])
        st[I_ALP + 2] += k * (az - st[I_ALP + 2])
        da = (ax - st[I_ALP]) ** 2 + (ay - st[I_ALP + 1]) ** 2 + (az - st[I_ALP + 2]) ** 2
    # the squared deviations are low-passed too, so that white noise alone does not keep
    # interrupting a still period
    kd = st[I_KDEV]
    st[I_DEV] += kd * (dg - st[I_DEV])
    if acc_ok:
        st[I_DEV + 1] += kd * (da - st[I_DEV + 1])
    still = (acc_ok and st[I_DEV] < cfg[C_REST_GYR] * cfg[C_REST_GYR]
             and st[I_DEV + 1] < cfg[C_REST_ACC] * cfg[C_REST_ACC])
    # not still by the deviations alone: vibration, or the start of a turn? A turn moves GLP
    # away from the slower GSLOW (a step of the rate by d shows as up to 0.47 d), vibration
    # does not; a turn about the vertical could go on unseen in a later still period
    moved = not still and (cfg[C_REST_GATE] <= 0.0 or _rate_moved(st, cfg))
    still_dev = still
    if still and cfg[C_REST_GATE] > 0.0:
        # a steady rate far from the bias estimate (beyond its uncertainty and the tolerated
        # rate) is a steady turn, not a bias
        gate2 = cfg[C_REST_GATE] * cfg[C_REST_GATE]
        tol2 = cfg[C_REST_RATE_TOL] * cfg[C_REST_RATE_TOL]
        cap = cfg[C_REST_GATE_BIAS_MAX]
        for i in range(3):
            pb = pb0 if i == 0 else (pb1 if i == 1 else pb2)
            if cap > 0.0:
                pb = min(pb, cap * cap)
            if (st[I_GLP + i] - st[I_B + i]) ** 2 > gate2 * (pb + tol2):
                still = False
    if still and cfg[C_REST_ACC_DRIFT] > 0.0:
        # a slow turn across gravity moves the accelerometer's direction over the still period
        # the reference: the low-pass when the still period began; in a still start, once it has
        # settled (weight-normalised, it holds few samples at first: one time constant with
        # REST_START_TILT, three before, which left the test nothing to act on before REST_MIN_S)
        tilt = cfg[C_REST_START_TILT]
        start = st[I_MOVED] == 0.0
        settle = (1.0 if tilt > 0.0 else 3.0) * cfg[C_REST_LP_S]
        if st[I_REST_T] == 0.0 or (start and st[I_REST_T] < settle):
            for i in range(3):
                st[I_AREF + i] = st[I_ALP + i]
                st[I_ASNAP + i] = st[I_ALP + i]
            st[I_TREF] = st[I_REST_T]
            st[I_TSNAP] = st[I_REST_T]
            st[I_TILT] = 0.0
            st[I_TILTR] = 0.0
        else:
            if start and tilt > 0.0 and st[I_REST_T] - st[I_TSNAP] >= cfg[C_REST_LP_S]:
                # the rate over the last lowpass_s: a tilt's drift grows steadily, a
                # translation's jumps (averaged since the reference, it would pass for a tilt)
                ds = math.sqrt((st[I_ALP] - st[I_ASNAP]) ** 2 + (st[I_ALP + 1] - st[I_ASNAP + 1]) ** 2
                               + (st[I_ALP + 2] - st[I_ASNAP + 2]) ** 2)
                st[I_TILTR] = ds / (cfg[C_G0] * (st[I_REST_T] - st[I_TSNAP]))
                for i in range(3):
                    st[I_ASNAP + i] = st[I_ALP + i]
                st[I_TSNAP] = st[I_REST_T]
            d2 = ((st[I_ALP] - st[I_AREF]) ** 2 + (st[I_ALP + 1] - st[I_AREF + 1]) ** 2
                  + (st[I_ALP + 2] - st[I_AREF + 2]) ** 2)
            tol = _drift_tol(st, cfg)
            if start and tilt > 0.0:
                tol *= START_DRIFT_TOL  # the reference is a mean of fewer samples
            if d2 > tol * tol:
                # a tilt; in a still start slower than REST_START_TILT, a weaker rest (a hand
                # holding the sensor "still" turns it by a degree or two a second): the zero-rate
                # update takes the rate it shows as its error (:func:`_zero_rate_update`)
                rate = max(math.sqrt(d2) / (cfg[C_G0] * (st[I_REST_T] - st[I_TREF] + h)), st[I_TILTR])
                if start and rate < tilt:
                    st[I_TILT] = rate
                else:
                    still = False
    if still_dev and not still:  # the gate or the drift test: a steady turn, or a tilt
        moved = True
    st[I_REST_T] = st[I_REST_T] + h if still else 0.0
    if moved:
        st[I_MOVED] = 1.0
    return st[I_REST_T] >= cfg[C_REST_MIN_S]


@njit(**_STAGE)
def _rate_moved(st, cfg):
    """Has the low-passed rate moved away from the slower one by more than 0.47 times what the
    rest gate forgives once the bias is known (REST_GATE * REST_RATE_TOL) on some axis?"""
    lim = 0.47 * cfg[C_REST_GATE] * cfg[C_REST_RATE_TOL]
    for i in range(3):
        if abs(st[I_GLP + i] - st[I_GSLOW + i]) > lim:
            return True
    return False


@njit(**_STAGE)
def _drift_tol(st, cfg):
    """How far the accelerometer's low-pass may move over a still period, m/s^2: REST_ACC_DRIFT
    plus REST_DRIFT_VIB times the RMS vibration beyond a quiet accelerometer (sqrt(DEV[1] -
    REST_QUIET^2)), which aliases into the low-pass; and at least sqrt(REST_ACC_DRIFT^2 + z^2
    sigma^2), z = REST_DRIFT_NOISE, sigma^2 = 2 k/(2 - k) min(DEV[1], REST_QUIET^2) the variance
    of the difference of two values of the low-pass (gain k) of white noise of that deviation."""
    drift = cfg[C_REST_ACC_DRIFT]
    vib2 = st[I_DEV + 1] - cfg[C_REST_QUIET] * cfg[C_REST_QUIET]
    tol = drift + cfg[C_REST_DRIFT_VIB] * math.sqrt(vib2) if vib2 > 0.0 else drift
    z = cfg[C_REST_DRIFT_NOISE]
    if z > 0.0:
        k = st[I_KREST]
        q2 = min(st[I_DEV + 1], cfg[C_REST_QUIET] * cfg[C_REST_QUIET])
        tol = max(tol, math.sqrt(drift * drift + z * z * 2.0 * k / (2.0 - k) * q2))
    return tol


@njit(**_STAGE)
def _motion_resumes(st, cfg, nine, coupled):
    """Stage 5a: the zero-rate update measured the bias at zero rate; in motion the bias
    differs by rate-dependent errors: add their variance, and (memory on) start from the
    offset learnt in the last motion. Both belong to the prediction, so the record gets them too."""
    q = cfg[C_MOTION_BIAS_VAR]
    d0 = d1 = d2 = 0.0
    if cfg[C_MEMORY_S] > 0.0:
        for i in range(3):
            st[I_BSTART + i] = st[I_B + i]
        st[I_BVALID] = 1.0
        st[I_MOVE_T] = 0.0
        if st[I_DVALID] != 0.0 and st[I_RESTDUR] >= cfg[C_REST_MIN_S]:  # not after a flicker of rest
            d0 = st[I_DOFF]
            d1 = st[I_DOFF + 1]
            d2 = st[I_DOFF + 2]
            st[I_B] += d0
            st[I_B + 1] += d1
            st[I_B + 2] += d2
            if coupled:  # the low-pass as if turned with the new bias
                _shift_by(st, I_SLP, d0, d1, d2)
    bb = BB9 if nine else BB6
    n = 9 if nine else 6
    if q > 0.0:
        st[I_P + bb[0]] += q
        st[I_P + bb[3]] += q
        st[I_P + bb[5]] += q
    if cfg[C_RECORD] != 0.0:
        st[I_REC + 3] += d0
        st[I_REC + 4] += d1
        st[I_REC + 5] += d2
        st[I_REC + n + bb[0]] += q
        st[I_REC + n + bb[3]] += q
        st[I_REC + n + bb[5]] += q


@njit(**_STAGE)
def _rest_transitions(st, cfg, at_rest, nine, coupled, h):
    """Stage 5: motion resuming (5a), rest beginning (keep the motion-bias offset), and the
    clocks of the motion-bias memory."""
    memory = cfg[C_MEMORY_S] > 0.0
    if st[I_REST] == 1.0 and not at_rest:
        _motion_resumes(st, cfg, nine, coupled)
    elif memory and st[I_REST] == 0.0 and at_rest:
        # rest begins: after enough motion, keep the bias learnt in it minus the rest bias
        # before it; beyond three sigma of the motion-bias prior it is likelier a misestimate
        if st[I_BVALID] != 0.0 and st[I_MOVE_T] >= cfg[C_MEMORY_S]:
            lim = 3.0 * math.sqrt(cfg[C_MOTION_BIAS_VAR])
            # (memory_follow) as far as the accelerometer followed gravity: the hold is open
            kept = 1.0 - _hold_shut(st, cfg) if cfg[C_MEMORY_FOLLOW] != 0.0 else 1.0
            for i in range(3):
                st[I_DOFF + i] = kept * min(max(st[I_B + i] - st[I_BSTART + i], -lim), lim)
            st[I_DVALID] = 1.0
    if memory:
        if at_rest:
            st[I_RESTDUR] = 0.0 if st[I_REST] == 0.0 else st[I_RESTDUR] + h
        else:
            st[I_MOVE_T] += h
    st[I_REST] = 1.0 if at_rest else 0.0


@njit(**_STAGE)
def _shift_by(st, S, d0, d1, d2):
    """m += S d for the 3x3 sensitivity at st[S:S + 9]."""
    for i in range(3):
        st[I_M + i] += st[S + 3 * i] * d0 + st[S + 3 * i + 1] * d1 + st[S + 3 * i + 2] * d2


#: The accelerometer direction is compared with the gyroscope's prediction over windows of at
#: least this long, s: over a single sample at 1 kHz the direction moves by far less than
#: sensor noise and motor vibration move it, and the vibration of the gyroscope and of the
#: accelerometer (one shaking) would correlate; over 20 ms vibration averages out of both.
FOLLOW_WINDOW_S = 0.02
#: Width of the ramp of the hold's opening in the follow weight w (see HOLD_OPEN).
HOLD_RAMP = 0.4
#: rv / trace(S) of the zero-rate update along c before rest.vertical_s (no information)
VERTICAL_UNKNOWN = 1e6


@njit(**_STAGE)
def _follow_stats(st, cfg, ax, ay, az, h):
    """Low-passed statistics of how the accelerometer direction moves, per window of at least
    FOLLOW_WINDOW_S: D = |p|^2 / T^2 and N = (d . p) / T^2, with d the direction's measured
    change over the window (duration T) and p the change the gyroscope predicts for a
    direction fixed in the world (its start direction turned by every step's A); averages over
    the windows so far, the older ones forgotten with time constant follow_s."""
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if not n > 0.0:
        return
    u0 = ax / n
    u1 = ay / n
    u2 = az / n
    v0 = st[I_APREV]
    v1 = st[I_APREV + 1]
    v2 = st[I_APREV + 2]
    if v0 == 0.0 and v1 == 0.0 and v2 == 0.0:  # the first sample starts the first window
        _put3(st[I_APREV:I_APREV + 3], u0, u1, u2)
        _put3(st[I_ACAR:I_ACAR + 3], u0, u1, u2)
        _put3(st[I_ULAST:I_ULAST + 3], u0, u1, u2)
        st[I_FOLT] = 0.0
        return
    A = st[I_A:I_A + 9]
    if cfg[C_HOLD_NOISE_Z] > 0.0:
        _direction_noise(st, u0, u1, u2, A)
    c0 = st[I_ACAR]
    c1 = st[I_ACAR + 1]
    c2 = st[I_ACAR + 2]
    w0 = A[0] * c0 + A[1] * c1 + A[2] * c2
    w1 = A[3] * c0 + A[4] * c1 + A[5] * c2
    w2 = A[6] * c0 + A[7] * c1 + A[8] * c2
    T = st[I_FOLT] + h
    if T < FOLLOW_WINDOW_S:
        _put3(st[I_ACAR:I_ACAR + 3], w0, w1, w2)
        st[I_FOLT] = T
        return
    p0 = w0 - v0
    p1 = w1 - v1
    p2 = w2 - v2
    # once per window; normalised by the weight of the data seen so far, as the accelerometer
    # low-pass is, so that w means the same after the first windows as after minutes (else D
    # starts at zero and the hold stays shut for the first follow_s seconds of every recording)
    k = 1.0 - math.exp(-T / cfg[C_FOLLOW_S])
    st[I_FOLW] += k * (1.0 - st[I_FOLW])
    k /= st[I_FOLW]
    it2 = 1.0 / (T * T)
    st[I_TILT2] += k * ((p0 * p0 + p1 * p1 + p2 * p2) * it2 - st[I_TILT2])
    st[I_KAPK] = k / (2.0 - k)
    st[I_KAPT] = T
    st[I_KAPN] += k * (((u0 - v0) * p0 + (u1 - v1) * p1 + (u2 - v2) * p2) * it2 - st[I_KAPN])
    _put3(st[I_APREV:I_APREV + 3], u0, u1, u2)
    _put3(st[I_ACAR:I_ACAR + 3], u0, u1, u2)
    st[I_FOLT] = 0.0


@njit(**_STAGE)
def _mean_spread(st, k, iw, im, iv, ix):
    """The mean st[im:im + 3] of the 3-vector st[ix:ix + 3] and its spread st[iv] = |x -
    mean|^2, low-passed with gain k and normalised by the weight of the data so far, st[iw]."""
    st[iw] += k * (1.0 - st[iw])
    k /= st[iw]
    v = 0.0
    for i in range(3):
        st[im + i] += k * (st[ix + i] - st[im + i])
        d = st[ix + i] - st[im + i]
        v += d * d
    st[iv] += k * (v - st[iv])


@njit(**_STAGE)
def _tilt_spread(st):
    """CMEAN, CVAR: c and its spread over follow_s (the gain of UNOISE), for :func:`_across_gap`."""
    _mean_spread(st, st[I_KNOISE], I_CW, I_CMEAN, I_CVAR, I_C)


@njit(**_STAGE)
def _minus_turned(A, v0, v1, v2, st, i):
    """v - A st[i:i + 3]."""
    l0 = st[i]
    l1 = st[i + 1]
    l2 = st[i + 2]
    return (v0 - (A[0] * l0 + A[1] * l1 + A[2] * l2), v1 - (A[3] * l0 + A[4] * l1 + A[5] * l2),
            v2 - (A[6] * l0 + A[7] * l1 + A[8] * l2))


@njit(**_STAGE)
def _direction_noise(st, u0, u1, u2, A):
    """UNOISE: the accelerometer direction's noise variance per axis, low-passed over follow_s,
    from its second differences turned by the gyroscope, e_k - A e_(k-1) with e_k = u_k - A
    u_(k-1): a rotation the gyroscope measures and a smooth acceleration drop out, white noise
    of variance s^2 per axis gives 18 s^2 (vibration more: conservative)."""
    e0, e1, e2 = _minus_turned(A, u0, u1, u2, st, I_ULAST)
    s0, s1, s2 = _minus_turned(A, e0, e1, e2, st, I_ELAST)
    _put3(st[I_ULAST:I_ULAST + 3], u0, u1, u2)
    _put3(st[I_ELAST:I_ELAST + 3], e0, e1, e2)
    st[I_UNOISE] += st[I_KNOISE] * ((s0 * s0 + s1 * s1 + s2 * s2) / 18.0 - st[I_UNOISE])


@njit(**_STAGE)
def _carry_lowpass(st, cfg, ax, ay, az, acc_ok, coupled, nine, raw_at_rest):
    """Stage 6: the measurement Z. With the low-pass on, m is turned by A, its sensitivities
    to b (and k) are turned with it, the sample enters with a weight-normalised gain; at rest
    (REST_ACC_R2 > 0) the raw sample is the measurement."""
    m0 = ax
    m1 = ay
    m2 = az
    if cfg[C_ACC_LP_S] > 0.0:
        A = st[I_A:I_A + 9]
        m0 = A[0] * st[I_M] + A[1] * st[I_M + 1] + A[2] * st[I_M + 2]
        m1 = A[3] * st[I_M] + A[4] * st[I_M + 1] + A[5] * st[I_M + 2]
        m2 = A[6] * st[I_M] + A[7] * st[I_M + 1] + A[8] * st[I_M + 2]
        if coupled:
            g0 = cfg[C_G0]
            n0 = g0 * st[I_S]
            n1 = g0 * st[I_S + 1]
            n2 = g0 * st[I_S + 2]
            _turn_sensitivity(st, A, n0, n1, n2)
            if nine:
                _turn_sensitivity_k(st, A, n0, n1, n2, st[I_U], st[I_U + 1], st[I_U + 2])
        if acc_ok:
            # exponential average normalised by the weight of the data seen so far (so that
            # the first sample does not linger); R is scaled by that weight
            k = st[I_KLP]
            st[I_W] += k * (1.0 - st[I_W])
            k /= st[I_W]
            m0 += k * (ax - m0)
            m1 += k * (ay - m1)
            m2 += k * (az - m2)
            if coupled:
                for i in range(9):
                    st[I_SLP + i] *= 1.0 - k
                if nine:
                    for i in range(9):
                        st[I_SK + i] *= 1.0 - k
        _put3(st[I_M:I_M + 3], m0, m1, m2)
    if raw_at_rest and acc_ok:
        _put3(st[I_Z:I_Z + 3], ax, ay, az)
    else:
        _put3(st[I_Z:I_Z + 3], m0, m1, m2)


@njit(**_STAGE)
def _acc_variance(st, cfg, ax, ay, az, raw_at_rest, nine, h):
    """Stage 7: the accelerometer variance r (units of g0^2): adaptive in the acceleration
    left in the measurement, larger while turning slowly (faded while the bias is unknown),
    while a sustained acceleration shows (7a) and while the accelerometer does not follow
    gravity and the innovation varies slowly (7b), the rest value at rest, a density over h,
    over the low-pass weight (that penalty waived as far as the bias hold is open: FILL_FOLLOW)."""
    g0 = cfg[C_G0]
    c0 = st[I_C]
    c1 = st[I_C + 1]
    c2 = st[I_C + 2]
    if cfg[C_ACC_LP_S] > 0.0:  # the acceleration left in the measurement actually used
        ea = math.sqrt((st[I_Z] - g0 * c0) ** 2 + (st[I_Z + 1] - g0 * c1) ** 2 + (st[I_Z + 2] - g0 * c2) ** 2)
    else:
        e0 = ax - g0 * c0
        e1 = ay - g0 * c1
        e2 = az - g0 * c2
        ea = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    r = (cfg[C_R_ACC2] + cfg[C_R_A2] * ea) / (g0 * g0)
    if cfg[C_R_STILL] > 0.0:
        w0 = st[I_WR]
        w1 = st[I_WR + 1]
        w2 = st[I_WR + 2]
        wr = (w0 * w0 + w1 * w1 + w2 * w2) / (cfg[C_R_STILL_RATE] * cfg[C_R_STILL_RATE])
        vb = _bias_var(st, nine)
        sb = cfg[C_R_STILL_BIAS_STD]
        fb = 1.0 / (1.0 + vb / (sb * sb)) if sb > 0.0 else 1.0
        r += fb * cfg[C_R_STILL] / (1.0 + wr) / (g0 * g0)
    if cfg[C_SUSTAINED_R_S] > 0.0:
        r += _sustained_variance(st, cfg) / (g0 * g0)
    if cfg[C_SLOWINN_R_S] > 0.0:
        r += _slow_innovation_variance(st, cfg)
    if raw_at_rest:
        r = cfg[C_REST_ACC_R2] / (g0 * g0)
    if cfg[C_DENSITY] != 0.0:
        r /= h
    if cfg[C_ACC_LP_S] > 0.0 and not raw_at_rest:
        w = st[I_W]
        if cfg[C_FILL_FOLLOW] != 0.0 and cfg[C_HOLD] > 0.0 and w < 1.0:
            # the penalty of a mean of few samples, waived as far as the hold is open
            w += (1.0 - w) * (1.0 - _hold_shut(st, cfg) / cfg[C_HOLD])
        r /= w
    return r


@njit(**_STAGE)
def _sustained_variance(st, cfg):
    """Stage 7a: a horizontal acceleration a raises the specific force to sqrt(g0^2 + a^2), by
    about a^2 / (2 g0), and tilts the apparent vertical by a / g0; zero-mean motion leaves no
    lasting excess once low-passed. The excess beyond what the sensor's own errors explain
    (SUSTAINED_TOL) gives a^2 = 2 g0 excess, and its variance, ((m/s^2)^2 s), SUSTAINED_R_S a^2."""
    g0 = cfg[C_G0]
    z0 = st[I_Z]  # the measurement the update uses (low-passed, or raw at rest)
    z1 = st[I_Z + 1]
    z2 = st[I_Z + 2]
    st[I_DNORM] += st[I_KNORM] * (math.sqrt(z0 * z0 + z1 * z1 + z2 * z2) - g0 - st[I_DNORM])
    return cfg[C_SUSTAINED_R_S] * 2.0 * g0 * max(0.0, st[I_DNORM] - cfg[C_SUSTAINED_TOL])


@njit(**_STAGE)
def _slow_innovation_variance(st, cfg):
    """Stage 7b: where the accelerometer does not follow gravity (u = (1 - kappa) D / E from
    :func:`_follow_parts`), the innovation y = z/g0 - c is acceleration: y low-passed twice
    over SLOWINN_SMOOTH_S (second order), its variance v about its mean over SLOWINN_TAU_S
    (weight-normalised); returns SLOWINN_R_S v u (units of g0^2, times s)."""
    g0 = cfg[C_G0]
    ks = st[I_KINS]
    for i in range(3):
        y = st[I_Z + i] / g0 - st[I_C + i]
        st[I_INS + i] += ks * (y - st[I_INS + i])
        st[I_INS2 + i] += ks * (st[I_INS + i] - st[I_INS2 + i])
    _mean_spread(st, st[I_KINV], I_INW, I_INM, I_INV, I_INS2)
    kap, D, E = _follow_parts(st, cfg)
    u = (1.0 - kap) * D / E  # shown not to follow gravity (0 without data)
    return cfg[C_SLOWINN_R_S] * st[I_INV] * u


@njit(**_STAGE)
def _correct(st, n, y0, y1, y2):
    """x += K y for the n x 3 gain in GAIN (x = c, b and, n = 9, k)."""
    K = st[I_GAIN:I_GAIN + 27]
    for i in range(n):
        st[I_C + i] += K[3 * i] * y0 + K[3 * i + 1] * y1 + K[3 * i + 2] * y2


@njit(**_STAGE)
def _coupling(st, g0, S):
    """G = -S / g0 for the sensitivity at st[S:S + 9] (SLP: bias, SK: scale), row-major."""
    f = -1.0 / g0
    return (f * st[S], f * st[S + 1], f * st[S + 2], f * st[S + 3], f * st[S + 4], f * st[S + 5],
            f * st[S + 6], f * st[S + 7], f * st[S + 8])


@njit(**_STAGE)
def _hold_bias(st, nine, f, hz, K, M, y0, y1, y2):
    """Take back the fraction f of the correction of the bias (and scale) states, K_x y for
    the rows x = 3.., after the standard update with K (of the bias components across c only
    the fraction hz of that), and keep P honest for the gain actually used, K' = K - D with
    D = f B K_x in those rows (B = c c^T/|c|^2 + hz (I - c c^T/|c|^2) for the bias, 1 for the
    scale): P = P_std + D S D^T, i.e. P_xx += f^2 (B M_x)(B K_x)^T (K S = M = P H^T)."""
    n = 9 if nine else 6
    P = st[I_P:I_P + T9]
    if hz < 1.0:
        _project_hold_rows(st, K, M, hz)
    q = f * f
    for i in range(3, n):
        a0 = K[3 * i]
        a1 = K[3 * i + 1]
        a2 = K[3 * i + 2]
        st[I_C + i] -= f * (a0 * y0 + a1 * y1 + a2 * y2)
        u0 = q * M[3 * i]
        u1 = q * M[3 * i + 1]
        u2 = q * M[3 * i + 2]
        for j in range(i, n):
            P[tri(i, j, n)] += u0 * K[3 * j] + u1 * K[3 * j + 1] + u2 * K[3 * j + 2]


@njit(**_STAGE)
def held_bias(c0, c1, c2, v0, v1, v2, hz):
    """B v for a bias vector v: its component along c plus hz times its component across c,
    B = c c^T/|c|^2 + hz (I - c c^T/|c|^2) (the bias hold's split; also the smoother's)."""
    ic = 1.0 / (c0 * c0 + c1 * c1 + c2 * c2)
    d = (1.0 - hz) * (c0 * v0 + c1 * v1 + c2 * v2) * ic
    return hz * v0 + d * c0, hz * v1 + d * c1, hz * v2 + d * c2


@njit(**_STAGE)
def _project_hold_rows(st, K, M, hz):
    """Replace the bias rows (3-5) of K and M, column by column, by B times them
    (:func:`held_bias`)."""
    c0 = st[I_C]
    c1 = st[I_C + 1]
    c2 = st[I_C + 2]
    for X in (K, M):
        for col in range(3):
            X[9 + col], X[12 + col], X[15 + col] = held_bias(c0, c1, c2, X[9 + col], X[12 + col], X[15 + col], hz)


@njit(**_STAGE)
def _follow_parts(st, cfg):
    """(kappa, D, E): kappa = N / D less HOLD_NOISE_Z of its standard errors, clipped to [0, 1]
    (0 before any data), how far the accelerometer direction moves as the gyroscope turns a
    world-fixed direction; D / E = D /
    (D + HOLD_TILT_RATE^2), whether it turns fast enough to be told from acceleration (with
    the rate condition off, 1 once there is data, else 0)."""
    D = st[I_TILT2]
    kap = st[I_KAPN] / D if D > 0.0 else 0.0
    z = cfg[C_HOLD_NOISE_Z]
    if z > 0.0 and D > 0.0:
        # its standard error: N's noise per window is 2 s^2 |p|^2 / T^4 (s^2 = UNOISE), and
        # the low-pass keeps KAPK of it; over D, sqrt(2 s^2 KAPK / D) / T
        kap -= z * math.sqrt(2.0 * st[I_UNOISE] * st[I_KAPK] / D) / st[I_KAPT]
    kap = min(1.0, max(0.0, kap))
    rho = cfg[C_HOLD_TILT_RATE]
    if rho > 0.0:
        return kap, D, D + rho * rho
    return kap, D, D if D > 0.0 else 1.0


@njit(**_STAGE)
def _follow_weight(st, cfg):
    """w = kappa D / E in [0, 1] (:func:`_follow_parts`): the accelerometer direction follows
    gravity, and fast enough to be told from acceleration."""
    kap, D, E = _follow_parts(st, cfg)
    return kap * D / E


@njit(**_STAGE)
def _bias_var(st, nine):
    """Mean of the three bias variances."""
    bb = BB9 if nine else BB6
    return (st[I_P + bb[0]] + st[I_P + bb[3]] + st[I_P + bb[5]]) / 3.0


@njit(**_STAGE)
def _hold_shut(st, cfg):
    """HOLD (1 - w), w from :func:`_follow_weight`, ramped open from HOLD_OPEN - HOLD_RAMP to
    HOLD_OPEN: how far the hold is shut before any fade (0 without the hold)."""
    w = _follow_weight(st, cfg)
    u = 1.0 - w
    top = cfg[C_HOLD_OPEN]
    if top > 0.0:  # open once the accelerometer clearly follows: full at top - HOLD_RAMP, none at top
        u *= min(1.0, max(0.0, (top - w) / HOLD_RAMP))
    return cfg[C_HOLD] * u


@njit(**_STAGE)
def _rest_fade(st, cfg, nine):
    """Once a rest has measured the bias, vb / (vb + HOLD_BIAS_STD^2) with vb the mean bias
    variance: how far the bias is still unknown after what the rest measured; 1 before any
    rest or with HOLD_BIAS_STD 0 (no fade)."""
    sr = cfg[C_HOLD_BIAS_STD]
    if sr > 0.0 and st[I_RESTSEEN] != 0.0:
        vb = _bias_var(st, nine)
        return vb / (vb + sr * sr)
    return 1.0


@njit(**_STAGE)
def _hold_fraction(st, cfg, nine):
    """How much of the accelerometer's correction of the bias (and scale) states to take back:
    :func:`_hold_shut` times the fade of :func:`_rest_fade` (the hold fades as far as the rest
    made the bias known; learning in motion alone does not fade it), the fade undone by the
    fraction v / (v + SLOWINN_HOLD) of the slow innovation variance v (a sustained acceleration
    moves even a known bias)."""
    fade = _rest_fade(st, cfg, nine)
    if fade < 1.0 and cfg[C_SLOWINN_HOLD] > 0.0:
        v = st[I_INV]
        fade += (1.0 - fade) * v / (v + cfg[C_SLOWINN_HOLD])
    return _hold_shut(st, cfg) * fade


@njit(**_STAGE)
def _horizontal_share(st, cfg, nine):
    """The part of the hold applied across c: HOLD_HORIZONTAL; with HOLD_HZ_FADE, 1 - (1 -
    HOLD_HORIZONTAL) times the fade of :func:`_rest_fade`, from the bias variance after the
    update (the share let through fades as far as a rest made the bias known)."""
    hz = cfg[C_HOLD_HORIZONTAL]
    if cfg[C_HOLD_HZ_FADE] != 0.0 and hz < 1.0:
        fade = _rest_fade(st, cfg, nine)
        if fade < 1.0:
            hz = 1.0 - (1.0 - hz) * fade
    return hz


@njit(**_STAGE)
def _acc_update(st, cfg, r, nine, through_lowpass, in_motion):
    """Stage 8: z/g0 = c + v with H = [I 0] (raw sample or uncoupled low-pass), or H = [I G]
    (G = -S/g0) through the coupled low-pass; the 9-state filter always takes H = [I G Gk].
    In motion, the fraction :func:`_hold_fraction` of the bias and scale corrections is taken back
    (in the updates through M = P H^T; the direct update, no low-pass and 6 states, has none)."""
    g0 = cfg[C_G0]
    y0 = st[I_Z] / g0 - st[I_C]
    y1 = st[I_Z + 1] / g0 - st[I_C + 1]
    y2 = st[I_Z + 2] / g0 - st[I_C + 2]
    P = st[I_P:I_P + T9]
    K = st[I_GAIN:I_GAIN + 27]
    M = st[I_PHT:I_PHT + 27]
    # (from the bias variance before this update)
    hold = _hold_fraction(st, cfg, nine) if in_motion and cfg[C_HOLD] > 0.0 else 0.0
    if nine:
        g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
        h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
        if through_lowpass:
            g00, g01, g02, g10, g11, g12, g20, g21, g22 = _coupling(st, g0, I_SLP)
            h00, h01, h02, h10, h11, h12, h20, h21, h22 = _coupling(st, g0, I_SK)
        _ekf.cross9(P, g00, g01, g02, g10, g11, g12, g20, g21, g22,
                    h00, h01, h02, h10, h11, h12, h20, h21, h22, M)
        E = _ekf.innov9(M, g00, g01, g02, g10, g11, g12, g20, g21, g22,
                        h00, h01, h02, h10, h11, h12, h20, h21, h22)
        i00, i01, i02, i11, i12, i22 = _inv3(E[0] + r, E[1], E[2], E[3] + r, E[4], E[5] + r)
        _ekf.gain9(M, i00, i01, i02, i11, i12, i22, K)
        _correct(st, 9, y0, y1, y2)
        _ekf.update_cov9(P, K, M)
    elif through_lowpass:
        g00, g01, g02, g10, g11, g12, g20, g21, g22 = _coupling(st, g0, I_SLP)
        _ekf.cross_lp(P, g00, g01, g02, g10, g11, g12, g20, g21, g22, M)
        E = _ekf.innov_lp(M, g00, g01, g02, g10, g11, g12, g20, g21, g22)
        i00, i01, i02, i11, i12, i22 = _inv3(E[0] + r, E[1], E[2], E[3] + r, E[4], E[5] + r)
        _ekf.gain_lp(M, i00, i01, i02, i11, i12, i22, K)
        _correct(st, 6, y0, y1, y2)
        _ekf.update_cov_lp(P, K, M)
    else:
        _update_direct(st, cfg, P, K, r, y0, y1, y2)
        return
    if hold > 0.0:
        _hold_bias(st, nine, hold, _horizontal_share(st, cfg, nine), K, M, y0, y1, y2)
        st[I_HOLDF] = hold


@njit(**_STAGE)
def _update_direct(st, cfg, P, K, r, y0, y1, y2):
    """H = [I 0] (6 states): S = Pcc + r I (diagonal clamped to S_CLAMP), standard or Joseph form."""
    s00 = P[CC6[0]] + r
    s11 = P[CC6[3]] + r
    s22 = P[CC6[5]] + r
    clamp = cfg[C_S_CLAMP]
    if clamp > 0.0:
        s00 = max(s00, clamp)
        s11 = max(s11, clamp)
        s22 = max(s22, clamp)
    i00, i01, i02, i11, i12, i22 = _inv3(s00, P[CC6[1]], P[CC6[2]], s11, P[CC6[4]], s22)
    _ekf.gain(P, i00, i01, i02, i11, i12, i22, K)
    _correct(st, 6, y0, y1, y2)
    if cfg[C_JOSEPH] != 0.0:
        _ekf.update_cov_joseph(P, K, r)
    else:
        _ekf.update_cov(P, K)


@njit(**_STAGE)
def _in_start(st, cfg):
    """Stage 8s: is c still the mean (:func:`_start_from_mean`)? While the low-pass holds less
    than WSTART of data; after that, while it holds less than WEXT and the mean's magnitude is
    off g0 by more than START_NORM_TOL (it holds an acceleration). Once over, over for good."""
    if st[I_W] < st[I_WSTART]:
        return True
    if st[I_WEXT] > 0.0:
        if st[I_W] < st[I_WEXT]:
            nm = math.sqrt(st[I_M] * st[I_M] + st[I_M + 1] * st[I_M + 1] + st[I_M + 2] * st[I_M + 2])
            if abs(nm - cfg[C_G0]) > cfg[C_START_NORM_TOL]:
                return True
        st[I_WEXT] = 0.0
    return False


@njit(**_STAGE)
def _start_from_mean(st, cfg):
    """Stage 8s (start.window_s): while the low-pass holds less than WSTART of data, c is its
    direction m/|m|, the gyroscope-turned mean of the samples so far, instead of an update.
    Only c is set: the yaw stage turns the first row and projects it onto the new c, as after
    an update, so the change of c is a tilt and does not turn the heading. (Rebuilt from the
    yaw angle and c instead, the row kept the Euler yaw through each change of c, which is
    not a tilt: a multirotor logged in flight, whose mean swings by 10-18 deg over its 2 s
    window, gained 6 deg of heading error there.)"""
    m0 = st[I_M]
    m1 = st[I_M + 1]
    m2 = st[I_M + 2]
    nm = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    if nm > 0.0:
        _put3(st[I_C:I_C + 3], m0 / nm, m1 / nm, m2 / nm)
        _reset_c_cov(st, cfg)


@njit(**_STAGE)
def _zero_rate_update(st, cfg, nine, h):
    """Stage 9: at rest the low-passed gyroscope measures the bias, H = [0 I (0)], with the
    variance REST_BIAS_R2 (per second with DENSITY), shrunk where the gyroscope is quiet
    (deviation² DEV below REST_QUIET_GYR2: by DEV / REST_QUIET_GYR2, to REST_QUIET_MIN)."""
    st[I_RESTSEEN] = 1.0
    rb = cfg[C_REST_BIAS_R2] / h if cfg[C_DENSITY] != 0.0 else cfg[C_REST_BIAS_R2]
    q2 = cfg[C_REST_QUIET_GYR2]
    if q2 > 0.0:  # a quiet gyroscope: the still period is still, and the low-pass measures the bias
        rb *= min(1.0, max(cfg[C_REST_QUIET_MIN], st[I_DEV] / q2))
    if st[I_TILT] > 0.0:  # a still start that tilts: the low-passed rate is off the bias by about
        # that rate, an error the samples of the still period share (their information is capped)
        rb += st[I_TILT] * st[I_TILT] * max(1.0, st[I_REST_T] / h)
    y0 = st[I_GLP] - st[I_B]
    y1 = st[I_GLP + 1] - st[I_B + 1]
    y2 = st[I_GLP + 2] - st[I_B + 2]
    P = st[I_P:I_P + T9]
    K = st[I_GAIN:I_GAIN + 27]
    bb = BB9 if nine else BB6
    s00 = P[bb[0]] + rb
    s01 = P[bb[1]]
    s02 = P[bb[2]]
    s11 = P[bb[3]] + rb
    s12 = P[bb[4]]
    s22 = P[bb[5]] + rb
    c0 = st[I_C]
    c1 = st[I_C + 1]
    c2 = st[I_C + 2]
    if st[I_REST_T] < cfg[C_REST_VERTICAL_S] and st[I_MOVED] != 0.0:
        # not yet along c: R + rv c c^T with rv far above S (a steady turn about the vertical
        # is not told from a bias yet; a still start is: no turn has begun); across c the
        # update is as it would be without it
        rv = VERTICAL_UNKNOWN * (s00 + s11 + s22)
        s00 += rv * c0 * c0
        s01 += rv * c0 * c1
        s02 += rv * c0 * c2
        s11 += rv * c1 * c1
        s12 += rv * c1 * c2
        s22 += rv * c2 * c2
    i00, i01, i02, i11, i12, i22 = _inv3(s00, s01, s02, s11, s12, s22)
    if nine:
        _ekf.gain_bias9(P, i00, i01, i02, i11, i12, i22, K)
        _correct(st, 9, y0, y1, y2)
        _ekf.update_cov_bias9(P, K)
    else:
        _ekf.gain_bias(P, i00, i01, i02, i11, i12, i22, K)
        _correct(st, 6, y0, y1, y2)
        _ekf.update_cov_bias(P, K)


@njit(**_STAGE)
def _project(st, nine, updated, ax, ay, az, g0):
    """Stage 11: c onto |c| = 1, P <- J P J^T with J = blockdiag((I - u u^T)/L, I); the
    non-gravitational acceleration of this sample (NaN without an update)."""
    c0 = st[I_C]
    c1 = st[I_C + 1]
    c2 = st[I_C + 2]
    L = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    u0 = c0 / L
    u1 = c1 / L
    u2 = c2 / L
    _put3(st[I_C:I_C + 3], u0, u1, u2)
    P = st[I_P:I_P + T9]
    if nine:
        _ekf.project_cov9(P, u0, u1, u2, L)
    else:
        _ekf.project_cov(P, u0, u1, u2, L)
    if updated:
        _put3(st[I_ACC:I_ACC + 3], ax - g0 * u0, ay - g0 * u1, az - g0 * u2)
    else:
        _put3(st[I_ACC:I_ACC + 3], np.nan, np.nan, np.nan)


@njit(**_STAGE)
def _yaw(st, cfg, gx, gy, gz, h, nine):
    """Stage 12: relative yaw from the rate corrected with the a-posteriori bias (and scale):
    published (two rows of R rebuilt from the previous yaw and c) or the turned first row.
    The state keeps its cosine and sine (CY, SY) only; the yaw, atan2(SY, CY), is made where
    it is read."""
    v0 = gx - st[I_B]
    v1 = gy - st[I_B + 1]
    v2 = gz - st[I_B + 2]
    if nine:
        v0 *= 1.0 - st[I_K]
        v1 *= 1.0 - st[I_K + 1]
        v2 *= 1.0 - st[I_K + 2]
    if cfg[C_YAW_ROW] == 0.0:
        pc0 = st[I_PC]
        pc1 = st[I_PC + 1]
        pc2 = st[I_PC + 2]
        cy = st[I_CY]
        sy = st[I_SY]
        d = math.sqrt(pc1 * pc1 + pc2 * pc2)
        if d < 1e-12:
            d = 1e-12
        dinv = 1.0 / d
        R11 = cy * d
        R12 = -(pc2 * sy + pc0 * pc1 * cy) * dinv
        R13 = (pc1 * sy - pc0 * pc2 * cy) * dinv
        R21 = sy * d
        R22 = (pc2 * cy - pc0 * pc1 * sy) * dinv
        R23 = -(pc1 * cy + pc0 * pc2 * sy) * dinv
        R11 += h * (v2 * R12 - v1 * R13)
        R21 += h * (v2 * R22 - v1 * R23)
    else:
        R11, R21 = advance_row(st, st[I_A:I_A + 9], v0, v1, v2, h, cfg[C_EXACT] != 0.0)
    nr = math.sqrt(R11 * R11 + R21 * R21)
    if nr < 1e-100:
        # at a pitch of +-90 deg both are tiny, and their squares near the underflow keep too
        # few digits for (CY, SY) to come out of unit length: scale them first
        sc = max(abs(R11), abs(R21))
        if sc > 0.0:
            R11 /= sc
            R21 /= sc
            nr = math.sqrt(R11 * R11 + R21 * R21)
    if nr > 0.0:
        st[I_CY] = R11 / nr
        st[I_SY] = R21 / nr


@njit(**_STAGE)
def _skip(st, h):
    """A sample without a finite gyroscope reading: nothing changes, h is carried over."""
    st[I_PEND] += h
    st[I_SKIP] += 1.0
    _put3(st[I_ACC:I_ACC + 3], np.nan, np.nan, np.nan)
    return STATUS_SKIPPED


@njit(**_STAGE)
def _glitch(st, cfg, gx, gy, gz):
    """Is this gyroscope sample a glitch? It is when it lies further than GYR_JUMP from the last
    sample taken and the sample before was not skipped as one: a single wild reading (a bus
    error, a full-scale spike) is skipped like a missing one, a real jump of the rate is
    taken from its second sample on (the skipped sample's time goes to it). Keeps GLAST."""
    jump = cfg[C_GYR_JUMP]
    if jump > 0.0 and st[I_NSTEP] > 1.0 and st[I_JUMPED] == 0.0:
        d0 = gx - st[I_GLAST]
        d1 = gy - st[I_GLAST + 1]
        d2 = gz - st[I_GLAST + 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > jump * jump:
            st[I_JUMPED] = 1.0
            return True
    st[I_JUMPED] = 0.0
    _put3(st[I_GLAST:I_GLAST + 3], gx, gy, gz)
    return False


@njit(**_NB)
def step(st, cfg, gx, gy, gz, ax, ay, az, h):
    """Advance the filter by one sample: ``g*`` gyroscope (rad/s), ``a*`` accelerometer
    (m/s^2), ``h`` sample period (s). Returns STATUS_OK, STATUS_PREDICT_ONLY (accelerometer
    not finite, or beyond ACC_LIMIT), STATUS_SKIPPED (gyroscope not finite, beyond
    GYR_LIMIT or a glitch, :func:`_glitch`: nothing changes, h is carried over) or
    STATUS_RESTARTED (the step would have left the state non-finite: the filter starts again
    from this sample; or, with an update, h with what skipped samples carried over is longer
    than GAP_S: :func:`_across_gap`). With every option of ``cfg`` off this is the published
    filter."""
    st[I_NSTEP] += 1.0
    st[I_HOLDF] = 0.0
    if not (abs(gx) < GYR_LIMIT and abs(gy) < GYR_LIMIT and abs(gz) < GYR_LIMIT):  # also NaN
        return _skip(st, h)
    if _glitch(st, cfg, gx, gy, gz):
        return _skip(st, h)
    h = h + st[I_PEND]
    st[I_PEND] = 0.0
    gap = cfg[C_GAP_S] > 0.0 and h > cfg[C_GAP_S] and st[I_NSTEP] > 1.0
    if gap:
        h = _across_gap(st, cfg, h)
    acc_ok = abs(ax) < ACC_LIMIT and abs(ay) < ACC_LIMIT and abs(az) < ACC_LIMIT
    _start(st, cfg, gx, gy, gz, ax, ay, az, acc_ok, h)
    nine = st[I_NINE] != 0.0
    coupled = cfg[C_COUPLING] != 0.0 and cfg[C_ACC_LP_S] > 0.0
    bb = BB9 if nine else BB6
    # the rest gate uses the bias variances after the previous step
    pb0 = st[I_P + bb[0]]
    pb1 = st[I_P + bb[3]]
    pb2 = st[I_P + bb[5]]
    _predict(st, cfg, gx, gy, gz, h, nine)
    if cfg[C_RECORD] != 0.0:
        _record(st, nine)
    at_rest = _detect_rest(st, cfg, gx, gy, gz, ax, ay, az, acc_ok, h, pb0, pb1, pb2)
    _rest_transitions(st, cfg, at_rest, nine, coupled, h)
    # the raw accelerometer sample is gravity alone only at a quiet rest (not vibrating)
    raw_at_rest = at_rest and cfg[C_REST_ACC_R2] > 0.0 and st[I_DEV + 1] < cfg[C_REST_QUIET] * cfg[C_REST_QUIET]
    _carry_lowpass(st, cfg, ax, ay, az, acc_ok, coupled, nine, raw_at_rest)
    if acc_ok and cfg[C_HOLD] > 0.0:
        _follow_stats(st, cfg, ax, ay, az, h)
    b0 = st[I_B]
    b1 = st[I_B + 1]
    b2 = st[I_B + 2]
    k0 = st[I_K]
    k1 = st[I_K + 1]
    k2 = st[I_K + 2]
    status = STATUS_PREDICT_ONLY
    if acc_ok:
        if _in_start(st, cfg):
            _start_from_mean(st, cfg)
        else:
            r = _acc_variance(st, cfg, ax, ay, az, raw_at_rest, nine, h)
            _acc_update(st, cfg, r, nine, coupled and not raw_at_rest, not at_rest)
        status = STATUS_OK
    if at_rest:
        _zero_rate_update(st, cfg, nine, h)
    if coupled:
        # stage 10: the low-pass was turned with the old estimates; move it as if turned with the new
        _shift_by(st, I_SLP, st[I_B] - b0, st[I_B + 1] - b1, st[I_B + 2] - b2)
        if nine:
            _shift_by(st, I_SK, st[I_K] - k0, st[I_K + 1] - k1, st[I_K + 2] - k2)
    _project(st, nine, status == STATUS_OK, ax, ay, az, cfg[C_G0])
    if st[I_KNOISE] > 0.0 and cfg[C_GAP_S] > 0.0:
        _tilt_spread(st)
    _yaw(st, cfg, gx, gy, gz, h, nine)
    if not _state_finite(st):
        return _restart(st, cfg, ax, ay, az, acc_ok)
    return STATUS_RESTARTED if gap and status == STATUS_OK else status


@njit(**_STAGE)
def advance_row(st, B, v0, v1, v2, h, exact):
    """Turn the first row r1 of R (north axis in the sensor frame) over h, re-orthogonalise
    it against the current c; return R11 and R21 = (c x r1)[0]. ``exact``: by the transition
    matrix B (that of the prediction); else first order with the rate v."""
    r0 = st[I_ROW]
    r1 = st[I_ROW + 1]
    r2 = st[I_ROW + 2]
    if exact:
        n0 = B[0] * r0 + B[1] * r1 + B[2] * r2
        n1 = B[3] * r0 + B[4] * r1 + B[5] * r2
        n2 = B[6] * r0 + B[7] * r1 + B[8] * r2
    else:
        n0 = r0 + h * (r1 * v2 - r2 * v1)
        n1 = r1 + h * (r2 * v0 - r0 * v2)
        n2 = r2 + h * (r0 * v1 - r1 * v0)
    u0 = st[I_C]
    u1 = st[I_C + 1]
    u2 = st[I_C + 2]
    dp = n0 * u0 + n1 * u1 + n2 * u2
    n0 -= dp * u0
    n1 -= dp * u1
    n2 -= dp * u2
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not nn > 1e-9:  # degenerate (the row was along c): any unit vector across c
        if abs(u0) < 0.9:
            n0, n1, n2 = 0.0, u2, -u1
        else:
            n0, n1, n2 = -u2, 0.0, u0
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0 /= nn
    n1 /= nn
    n2 /= nn
    st[I_ROW] = n0
    st[I_ROW + 1] = n1
    st[I_ROW + 2] = n2
    return n0, u1 * n2 - u2 * n1


@njit(**_STAGE)
def quat_from_state(c0, c1, c2, cy, sy, q):
    """Write the sensor-to-navigation quaternion (w, x, y, z) of DCM vector c and yaw into q."""
    cp = math.sqrt(c1 * c1 + c2 * c2)
    sp = -c0
    if cp > 1e-12:
        cr = c2 / cp
        sr = c1 / cp
    else:
        cr = 1.0
        sr = 0.0
    r00 = cy * cp
    r01 = cy * sp * sr - sy * cr
    r02 = cy * sp * cr + sy * sr
    r10 = sy * cp
    r11 = sy * sp * sr + cy * cr
    r12 = sy * sp * cr - cy * sr
    r20 = c0
    r21 = c1
    r22 = c2
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w = 0.25 * s
        x = (r21 - r12) / s
        y = (r02 - r20) / s
        z = (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w = (r21 - r12) / s
        x = 0.25 * s
        y = (r01 + r10) / s
        z = (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w = (r02 - r20) / s
        x = (r01 + r10) / s
        y = 0.25 * s
        z = (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w = (r10 - r01) / s
        x = (r02 + r20) / s
        y = (r12 + r21) / s
        z = 0.25 * s
    if w < 0.0:
        w = -w
        x = -x
        y = -y
        z = -z
    q[0] = w
    q[1] = x
    q[2] = y
    q[3] = z


@njit(**_NB)
def stream_update(buf, g, a, h):
    """One streaming step on ``buf`` = state (ST_LEN) followed by configuration (CFG_LEN).

    Returns the step status, -1 for wrong shapes, -2 for h outside [H_MIN, H_MAX] (or NaN).
    """
    if g.shape[0] != 3 or a.shape[0] != 3:
        return -1
    if not (h >= H_MIN and h <= H_MAX):
        return -2
    return step(buf[:ST_LEN], buf[ST_LEN:], g[0], g[1], g[2], a[0], a[1], a[2], h)


@njit(**_NB)
def cov_into(st, out):
    """The leading block of the covariance of x, as large as ``out`` (square), into ``out``."""
    n = n_states(st)
    m = out.shape[0]
    for i in range(m):
        for j in range(i, m):
            v = st[I_P + tri(i, j, n)]
            out[i, j] = v
            out[j, i] = v


@njit(**_NB)
def run_batch(st, cfg, gyr, acc, dt, out_x, out_pd, out_cs, out_a, out_P, out_status):
    """Run :func:`step` over every row of ``gyr``/``acc`` and record the state after each.

    ``out_x`` receives c and b, ``out_pd`` the three bias variances, ``out_cs`` the yaw's cosine
    and sine (from which the yaw is atan2(sine, cosine), and :func:`quats` makes the
    quaternions), ``out_a`` the non-gravitational acceleration. ``out_P`` has either zero rows
    (covariance not wanted) or one per sample. The yaw, roll, pitch and the quaternions are
    derived from these afterwards, when asked for (not in this loop).
    """
    n = gyr.shape[0]
    want_P = out_P.shape[0] > 0
    for k in range(n):
        out_status[k] = step(st, cfg, gyr[k, 0], gyr[k, 1], gyr[k, 2],
                             acc[k, 0], acc[k, 1], acc[k, 2], dt[k])
        for i in range(6):
            out_x[k, i] = st[I_C + i]
        bb = BB9 if st[I_NINE] != 0.0 else BB6
        out_pd[k, 0] = st[I_P + bb[0]]
        out_pd[k, 1] = st[I_P + bb[3]]
        out_pd[k, 2] = st[I_P + bb[5]]
        for i in range(3):
            out_a[k, i] = st[I_ACC + i]
        out_cs[k, 0] = st[I_CY]
        out_cs[k, 1] = st[I_SY]
        if want_P:
            cov_into(st, out_P[k])


@njit(**_NB)
def quats(dcm, cs, out_q):
    """Quaternions (:func:`quat_from_state`) of every row of ``dcm`` (c) and ``cs`` (the yaw's
    cosine and sine, as :func:`run_batch` records them) into ``out_q``."""
    for k in range(dcm.shape[0]):
        quat_from_state(dcm[k, 0], dcm[k, 1], dcm[k, 2], cs[k, 0], cs[k, 1], out_q[k])
