"""Compiled DCM-IMU step (numba, float64).

Numbers in, numbers out: nothing here imports the rest of the package.

One function, :func:`step`, holds the equations of the filter. The streaming
entry point :func:`stream_update` and the batch loop :func:`run_batch` both call
it, so the two paths cannot drift apart.

Layouts
-------
State vector ``st`` (float64, length ``ST_LEN``)::

    [0:3]   c, the DCM vector (gravity direction in the sensor frame)
    [3:6]   b, gyroscope bias (rad/s)
    [6:42]  P, 6x6 covariance, row-major
    [42]    yaw (rad), [43] cos(yaw), [44] sin(yaw)
    [45:48] first row of the rotation matrix (yaw method "row")
    [48:51] non-gravitational acceleration a = z - g0 c (m/s^2), NaN if no update
    [51]    sample time carried over from skipped gyroscope samples (s)
    [52]    number of skipped gyroscope samples
    [53]    number of steps taken
    [54]    1 once the DCM vector has been initialised from the accelerometer
    [56:59] low-passed accelerometer, carried along by the gyroscope (m/s^2)
    [59:62] low-passed gyroscope for rest detection (rad/s)
    [62:65] low-passed accelerometer for rest detection (m/s^2)
    [65]    time spent at rest so far (s)
    [66]    1 when the latest step was at rest (zero-rate bias update applied)
    [67]    1 once the low-pass states have been initialised
    [68]    weight of data in the carried low-pass, 1 - exp(-t / tau) after t seconds
    [69:72] cache: the last h and the two low-pass gains 1 - exp(-h / tau) for it
    [72:111] the latest prediction, written when cfg[18] = 1 (for the smoother):
            x- (6), upper triangle of P- (21), A (9, row-major) and s (3) of
            F = [[A, -[s]x], [0, I]]
    [112:115] rest detection: the accelerometer low-pass when the current still period began
    [115:117] rest detection: low-passed squared deviations of gyroscope and accelerometer
    [117]   cache: the gain of that low-pass (time constant cfg[17] / 5)
    [120:129] S = d m / d b, how the carried low-pass m depends on the bias estimate (3x3, row-major)
    [129:132] k, gyroscope scale errors (cfg[28] > 0): the rate is w = (1 - k) (g - b)
    [132:177] the 9-state covariance of (c, b, k), upper triangle row by row (cfg[28] > 0; its
            (c, b) block is kept in P above as well)
    [177:186] S_k = d m / d k (3x3, row-major)
    [186]   1 once the 9-state covariance has been built from P
    [187:256] the latest prediction of the 9-state filter, written when cfg[18] = 1: x- (9),
            upper triangle of P- (45), A (9), s (3) and u = g - b (3) of
            F = [[A, -[s]x, -[s]x diag(u)], [0, I, 0], [0, 0, I]]
    [256:259] the bias estimate when motion last resumed after rest (the rest bias)
    [259:262] the offset of the bias learnt in the last long-enough motion from that rest bias
    [262]   1 once that offset has been learnt, [263] time in motion since the last rest (s),
    [264]   1 once [256:259] holds a rest bias, [265] time at rest since the rest began (s)

Configuration ``cfg`` (float64, length ``CFG_LEN``)::

    [0] g0 (m/s^2)        [1] q_dcm2        [2] q_bias2
    [3] r_acc2 (m/s^2)^2  [4] r_a2          [5] S diagonal clamp (0 = off)
    [6] P diagonal increment per step (0 = off)
    [7] 1 = Joseph-form covariance update, 0 = standard form
    [8] yaw method: 0 = published (two rows from yaw), 1 = integrate the first row
    [9] 1 = take c from the first finite, non-zero accelerometer sample (init "accel")
    [10] prediction: 0 = first order c + h (c x w) (paper), 1 = exact rotation over the step
    [11] noise scaling: 0 = Q = h^2 q, R per sample (paper); 1 = Q = h q, R = r / h
    [12] time constant of the carried accelerometer low-pass (s), 0 = off (raw samples)
    [13] rest detection: gyroscope deviation threshold (rad/s), 0 = off
    [14] rest detection: accelerometer deviation threshold (m/s^2)
    [15] rest detection: minimum time at rest (s)
    [16] zero-rate measurement variance of the bias at rest, (rad/s)^2 (times s with [11] = 1)
    [17] rest detection low-pass time constant (s)
    [18] 1 = record the prediction in st[72:111] (used by the smoother)
    [19] gyroscope scale-error noise: Q_cc += cfg[19] |w|^2 h (with [11] = 1) or |w|^2 h^2
    [20] rest detection gate: at rest only if every |glp_i - b_i| < cfg[20] sqrt(P_bb,ii + cfg[21]^2)
         (P_bb,ii capped at cfg[26]^2)
    [21] rest detection: rate tolerated on top of the bias uncertainty in the gate (rad/s)
    [22] rest detection: largest drift of the accelerometer low-pass over a still period (m/s^2)
    [23] accelerometer variance at rest ((m/s^2)^2, times s with [11] = 1): at rest the raw
         sample is the measurement with this variance; 0 = as in motion
    [24] variance of the DCM states once c is taken from the accelerometer (init "accel"),
         0 = keep the initial P
    [25] 1 = model the carried low-pass's dependence on the bias: track S = d m / d b
         (S- = A S - h g0 [c_mid]x, then S *= 1 - k with the low-pass gain k), update with
         H = [I, -S/g0], and move m by S db when the bias estimate changes by db
    [26] rest detection gate: the bias standard deviation used in the gate is capped at this
         (rad/s), 0 = no cap
    [27] variance added to the bias states when motion resumes after rest ((rad/s)^2), 0 = off
    [28] initial variance of the gyroscope scale errors k (dimensionless); 0 = no scale states
         (the 6-state filter)
    [29] scale-error random walk: Q_kk = cfg[29] h (with [11] = 1) or cfg[29] h^2
    [30] motion-bias memory: when rest begins after at least cfg[30] s of motion, keep the
         bias learnt in that motion minus the rest bias before it (each axis clipped to
         3 sqrt(cfg[27])), and add it to the bias when motion next resumes after rest; 0 = off
    [31] accelerometer variance added while the sensor turns slowly, (m/s^2)^2 (times s with
         [11] = 1): R += cfg[31] / (1 + |w|^2 / cfg[32]^2); 0 = off
    [32] the rate (rad/s) at which that extra variance has halved
    [33] bias standard deviation (rad/s) at which it has halved again: it is multiplied by
         1 / (1 + mean bias variance / cfg[33]^2); 0 = not faded
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dcmimu._kernels import _ekf

ST_LEN = 266
I_KDEV = 117
CFG_LEN = 34

I_C = 0
I_B = 3
I_P = 6
I_YAW = 42
I_CY = 43
I_SY = 44
I_ROW = 45
I_ACC = 48
I_PEND = 51
I_SKIP = 52
I_NSTEP = 53
I_INIT = 54
I_M = 56
I_GLP = 59
I_ALP = 62
I_REST_T = 65
I_REST = 66
I_LPINIT = 67
I_W = 68
I_HLAST = 69
I_KLP = 70
I_KREST = 71
I_REC = 72
REC_LEN = 39
I_AREF = 112
I_DEV = 115
I_SLP = 120
I_K = 129
I_P9 = 132
I_SK = 177
I_KON = 186
I_REC9 = 187
REC9_LEN = 69
I_BSTART = 256
I_DOFF = 259
I_DVALID = 262
I_MOVE_T = 263
I_BVALID = 264
I_RESTDUR = 265

STATUS_OK = 0
STATUS_PREDICT_ONLY = 1
STATUS_SKIPPED = 2

_NB = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_NB)
def _load_cov(st):
    """The upper triangle of P (21 values, row by row) as a tuple."""
    P = I_P
    return (st[P + 0], st[P + 1], st[P + 2], st[P + 3], st[P + 4], st[P + 5],
            st[P + 7], st[P + 8], st[P + 9], st[P + 10], st[P + 11],
            st[P + 14], st[P + 15], st[P + 16], st[P + 17],
            st[P + 21], st[P + 22], st[P + 23],
            st[P + 28], st[P + 29],
            st[P + 35])


@njit(**_NB)
def _store_cov(st, U):
    """Write the upper triangle U (21 values) into the symmetric P of st."""
    (p00, p01, p02, p03, p04, p05, p11, p12, p13, p14, p15, p22, p23, p24, p25, p33, p34, p35, p44, p45, p55) = U
    st[I_P + 0] = p00
    st[I_P + 1] = st[I_P + 6] = p01
    st[I_P + 2] = st[I_P + 12] = p02
    st[I_P + 3] = st[I_P + 18] = p03
    st[I_P + 4] = st[I_P + 24] = p04
    st[I_P + 5] = st[I_P + 30] = p05
    st[I_P + 7] = p11
    st[I_P + 8] = st[I_P + 13] = p12
    st[I_P + 9] = st[I_P + 19] = p13
    st[I_P + 10] = st[I_P + 25] = p14
    st[I_P + 11] = st[I_P + 31] = p15
    st[I_P + 14] = p22
    st[I_P + 15] = st[I_P + 20] = p23
    st[I_P + 16] = st[I_P + 26] = p24
    st[I_P + 17] = st[I_P + 32] = p25
    st[I_P + 21] = p33
    st[I_P + 22] = st[I_P + 27] = p34
    st[I_P + 23] = st[I_P + 33] = p35
    st[I_P + 28] = p44
    st[I_P + 29] = st[I_P + 34] = p45
    st[I_P + 35] = p55


_ZERO45 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(**_NB)
def _load_cov9(st):
    """The upper triangle of the 9-state P (45 values, row by row) as a tuple."""
    B = I_P9
    return (st[B + 0], st[B + 1], st[B + 2], st[B + 3], st[B + 4], st[B + 5], st[B + 6], st[B + 7], st[B + 8], st[B + 9], st[B + 10], st[B + 11], st[B + 12], st[B + 13], st[B + 14], st[B + 15], st[B + 16], st[B + 17], st[B + 18], st[B + 19], st[B + 20], st[B + 21], st[B + 22], st[B + 23], st[B + 24], st[B + 25], st[B + 26], st[B + 27], st[B + 28], st[B + 29], st[B + 30], st[B + 31], st[B + 32], st[B + 33], st[B + 34], st[B + 35], st[B + 36], st[B + 37], st[B + 38], st[B + 39], st[B + 40], st[B + 41], st[B + 42], st[B + 43], st[B + 44])


@njit(**_NB)
def _store_cov9(st, U):
    """Write U (45 values) to st[I_P9:] and its (c, b) block to the symmetric 6x6 P of st."""
    st[I_P9 + 0] = st[I_P + 0] = U[0]
    st[I_P9 + 1] = st[I_P + 1] = st[I_P + 6] = U[1]
    st[I_P9 + 2] = st[I_P + 2] = st[I_P + 12] = U[2]
    st[I_P9 + 3] = st[I_P + 3] = st[I_P + 18] = U[3]
    st[I_P9 + 4] = st[I_P + 4] = st[I_P + 24] = U[4]
    st[I_P9 + 5] = st[I_P + 5] = st[I_P + 30] = U[5]
    st[I_P9 + 6] = U[6]
    st[I_P9 + 7] = U[7]
    st[I_P9 + 8] = U[8]
    st[I_P9 + 9] = st[I_P + 7] = U[9]
    st[I_P9 + 10] = st[I_P + 8] = st[I_P + 13] = U[10]
    st[I_P9 + 11] = st[I_P + 9] = st[I_P + 19] = U[11]
    st[I_P9 + 12] = st[I_P + 10] = st[I_P + 25] = U[12]
    st[I_P9 + 13] = st[I_P + 11] = st[I_P + 31] = U[13]
    st[I_P9 + 14] = U[14]
    st[I_P9 + 15] = U[15]
    st[I_P9 + 16] = U[16]
    st[I_P9 + 17] = st[I_P + 14] = U[17]
    st[I_P9 + 18] = st[I_P + 15] = st[I_P + 20] = U[18]
    st[I_P9 + 19] = st[I_P + 16] = st[I_P + 26] = U[19]
    st[I_P9 + 20] = st[I_P + 17] = st[I_P + 32] = U[20]
    st[I_P9 + 21] = U[21]
    st[I_P9 + 22] = U[22]
    st[I_P9 + 23] = U[23]
    st[I_P9 + 24] = st[I_P + 21] = U[24]
    st[I_P9 + 25] = st[I_P + 22] = st[I_P + 27] = U[25]
    st[I_P9 + 26] = st[I_P + 23] = st[I_P + 33] = U[26]
    st[I_P9 + 27] = U[27]
    st[I_P9 + 28] = U[28]
    st[I_P9 + 29] = U[29]
    st[I_P9 + 30] = st[I_P + 28] = U[30]
    st[I_P9 + 31] = st[I_P + 29] = st[I_P + 34] = U[31]
    st[I_P9 + 32] = U[32]
    st[I_P9 + 33] = U[33]
    st[I_P9 + 34] = U[34]
    st[I_P9 + 35] = st[I_P + 35] = U[35]
    st[I_P9 + 36] = U[36]
    st[I_P9 + 37] = U[37]
    st[I_P9 + 38] = U[38]
    st[I_P9 + 39] = U[39]
    st[I_P9 + 40] = U[40]
    st[I_P9 + 41] = U[41]
    st[I_P9 + 42] = U[42]
    st[I_P9 + 43] = U[43]
    st[I_P9 + 44] = U[44]


@njit(**_NB)
def _init_cov9(st, p_scale2):
    """Build the 9-state P from the 6x6 P of st; the scale errors uncorrelated, variance p_scale2."""
    n = 0
    for i in range(9):
        for j in range(i, 9):
            if j < 6:
                st[I_P9 + n] = st[I_P + 6 * i + j]
            else:
                st[I_P9 + n] = p_scale2 if i == j else 0.0
            n += 1
    st[I_KON] = 1.0


@njit(**_NB)
def _add_bias_var9(P, q):
    """P9 with q added to the three bias variances."""
    return (P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12], P[13], P[14], P[15], P[16], P[17], P[18], P[19], P[20], P[21], P[22], P[23], P[24] + q, P[25], P[26], P[27], P[28], P[29], P[30] + q, P[31], P[32], P[33], P[34], P[35] + q, P[36], P[37], P[38], P[39], P[40], P[41], P[42], P[43], P[44])



@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _correct9(st, K, c0, c1, c2, y0, y1, y2):
    """x += K y for the 9x3 gain K (row-major): returns the new c, updates b and k in st."""
    st[3] += K[9] * y0 + K[10] * y1 + K[11] * y2
    st[4] += K[12] * y0 + K[13] * y1 + K[14] * y2
    st[5] += K[15] * y0 + K[16] * y1 + K[17] * y2
    st[I_K] += K[18] * y0 + K[19] * y1 + K[20] * y2
    st[I_K + 1] += K[21] * y0 + K[22] * y1 + K[23] * y2
    st[I_K + 2] += K[24] * y0 + K[25] * y1 + K[26] * y2
    return (c0 + (K[0] * y0 + K[1] * y1 + K[2] * y2), c1 + (K[3] * y0 + K[4] * y1 + K[5] * y2),
            c2 + (K[6] * y0 + K[7] * y1 + K[8] * y2))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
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


@njit(**_NB)
def _record_motion_resumes(st, scaled, q, d0, d1, d2):
    """The bias variance q and bias offset d added as motion resumes belong to the prediction:
    add them to the recorded x- and P- too, so that the smoother takes them for dynamics, not
    for information from a measurement."""
    # recorded x- starts with c, b; P- is an upper triangle whose bias variances sit at
    # (3,3) (4,4) (5,5): entries 24 30 35 of 45 (nine states) or 15 18 20 of 21 (six)
    xb = I_REC9 + 3 if scaled else I_REC + 3
    pv = I_REC9 + 9 if scaled else I_REC + 6
    v0, v1, v2 = (24, 30, 35) if scaled else (15, 18, 20)
    st[xb] += d0
    st[xb + 1] += d1
    st[xb + 2] += d2
    st[pv + v0] += q
    st[pv + v1] += q
    st[pv + v2] += q


@njit(**_NB)
def _set_dcm(st, c1, c2, c3):
    """Set the DCM vector (unit) and the first row of R that goes with yaw = st[I_YAW]."""
    st[0] = c1
    st[1] = c2
    st[2] = c3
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


@njit(**_NB)
def init_state(st, c, b, p_dcm2, p_bias2):
    """Fill ``st`` with DCM vector ``c`` (normalised), bias ``b`` and diagonal P0, yaw 0."""
    st[:] = 0.0
    n = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    for i in range(3):
        st[I_C + i] = c[i] / n
        st[I_B + i] = b[i]
        st[I_P + 7 * i] = p_dcm2
        st[I_P + 7 * (i + 3)] = p_bias2
    st[I_CY] = 1.0
    _set_dcm(st, st[0], st[1], st[2])
    for i in range(3):
        st[I_ACC + i] = np.nan


@njit(**_NB)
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


@njit(**_NB)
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


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _correct(st, K, c0, c1, c2, y0, y1, y2):
    """x += K y for the 6x3 gain K (row-major): returns the new c, updates the bias in st."""
    st[3] += K[9] * y0 + K[10] * y1 + K[11] * y2
    st[4] += K[12] * y0 + K[13] * y1 + K[14] * y2
    st[5] += K[15] * y0 + K[16] * y1 + K[17] * y2
    return (c0 + (K[0] * y0 + K[1] * y1 + K[2] * y2), c1 + (K[3] * y0 + K[4] * y1 + K[5] * y2),
            c2 + (K[6] * y0 + K[7] * y1 + K[8] * y2))


@njit(**_NB)
def _record(st, c0, c1, c2, P, A, s0, s1, s2):
    """Keep the prediction of this step (x-, P-, F) in st[I_REC:] for the smoother."""
    st[I_REC] = c0
    st[I_REC + 1] = c1
    st[I_REC + 2] = c2
    for i in range(3):
        st[I_REC + 3 + i] = st[I_B + i]
    for i in range(21):
        st[I_REC + 6 + i] = P[i]
    for i in range(9):
        st[I_REC + 27 + i] = A[i]
    st[I_REC + 36] = s0
    st[I_REC + 37] = s1
    st[I_REC + 38] = s2


@njit(**_NB)
def _record9(st, c0, c1, c2, P9, A, s0, s1, s2, u0, u1, u2):
    """Keep the prediction of this step of the 9-state filter in st[I_REC9:] for the smoother."""
    R = I_REC9
    st[R] = c0
    st[R + 1] = c1
    st[R + 2] = c2
    for i in range(3):
        st[R + 3 + i] = st[I_B + i]
        st[R + 6 + i] = st[I_K + i]
    for i in range(45):
        st[R + 9 + i] = P9[i]
    for i in range(9):
        st[R + 54 + i] = A[i]
    st[R + 63] = s0
    st[R + 64] = s1
    st[R + 65] = s2
    st[R + 66] = u0
    st[R + 67] = u1
    st[R + 68] = u2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _update_direct(st, cfg, P, r, c0, c1, c2, y0, y1, y2):
    """Update for z/g0 = c + v (H = [I 0]): returns the new c and P (bias updated in st)."""
    # S = Pcc + r I
    s00 = P[0] + r
    s11 = P[6] + r
    s22 = P[11] + r
    if cfg[5] > 0.0:
        s00 = max(s00, cfg[5])
        s11 = max(s11, cfg[5])
        s22 = max(s22, cfg[5])
    i00, i01, i02, i11, i12, i22 = _inv3(s00, P[1], P[2], s11, P[7], s22)
    K = _ekf.gain(P, i00, i01, i02, i11, i12, i22)
    c0, c1, c2 = _correct(st, K, c0, c1, c2, y0, y1, y2)
    if cfg[7] != 0.0:
        P = _ekf.update_cov_joseph(P, K, r)
    else:
        P = _ekf.update_cov(P, K)
    return c0, c1, c2, P


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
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


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _coupling(st, g0, S):
    """G = -S / g0 for the sensitivity S in st[S:S + 9]: the bias (S = I_SLP) or scale (I_SK)
    block of H for the coupled low-pass (9 values, row-major)."""
    f = -1.0 / g0
    return (f * st[S], f * st[S + 1], f * st[S + 2], f * st[S + 3], f * st[S + 4], f * st[S + 5],
            f * st[S + 6], f * st[S + 7], f * st[S + 8])


@njit(**_NB)
def step(st, cfg, gx, gy, gz, ax, ay, az, h):
    """Advance the filter by one sample.

    ``g*`` gyroscope (rad/s), ``a*`` accelerometer (m/s^2), ``h`` sample period (s).
    Returns STATUS_OK, STATUS_PREDICT_ONLY (accelerometer not finite) or
    STATUS_SKIPPED (gyroscope not finite: nothing changes, h is carried over).
    The covariance algebra is expanded in :mod:`._ekf` (generated from the matrix form).
    With every option of ``cfg[10:]`` at 0 this is the published filter.
    """
    st[I_NSTEP] += 1.0
    if not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)):
        st[I_PEND] += h
        st[I_SKIP] += 1.0
        for i in range(3):
            st[I_ACC + i] = np.nan
        return STATUS_SKIPPED
    h = h + st[I_PEND]
    st[I_PEND] = 0.0
    acc_ok = math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
    if cfg[9] != 0.0 and st[I_INIT] == 0.0:
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if math.isfinite(na) and na > 0.0:
            _set_dcm(st, ax / na, ay / na, az / na)
            st[I_INIT] = 1.0
            if cfg[24] > 0.0:  # c is now known to the accuracy of one accelerometer sample
                for i in range(3):
                    for j in range(6):
                        st[I_P + 6 * i + j] = 0.0
                        st[I_P + 6 * j + i] = 0.0
                    st[I_P + 7 * i] = cfg[24]
                    if st[I_KON] != 0.0:
                        for j in range(i, 9):
                            st[I_P9 + i * 9 - i * (i - 1) // 2 + (j - i)] = cfg[24] if j == i else 0.0
    if st[I_LPINIT] == 0.0 and acc_ok:
        st[I_M] = st[I_ALP] = ax
        st[I_M + 1] = st[I_ALP + 1] = ay
        st[I_M + 2] = st[I_ALP + 2] = az
        st[I_GLP] = gx
        st[I_GLP + 1] = gy
        st[I_GLP + 2] = gz
        st[I_LPINIT] = 1.0
    if h != st[I_HLAST]:  # low-pass gains for this period (computed once while h is constant)
        st[I_HLAST] = h
        st[I_KLP] = 1.0 - math.exp(-h / cfg[12]) if cfg[12] > 0.0 else 1.0
        st[I_KREST] = 1.0 - math.exp(-h / cfg[17])
        st[I_KDEV] = 1.0 - math.exp(-5.0 * h / cfg[17])
    g0 = cfg[0]
    density = cfg[11] != 0.0
    coupled = cfg[25] != 0.0 and cfg[12] > 0.0  # the low-pass coupled to the bias estimate
    scaled = cfg[28] > 0.0  # gyroscope scale-error states: the 9-state filter
    if scaled and st[I_KON] == 0.0:
        _init_cov9(st, cfg[28])
    P = _load_cov(st)
    P9 = _load_cov9(st) if scaled else _ZERO45

    # previous a-posteriori c (kept for the published yaw) and bias-corrected rate
    pc0 = st[0]
    pc1 = st[1]
    pc2 = st[2]
    u0 = gx - st[3]
    u1 = gy - st[4]
    u2 = gz - st[5]
    if scaled:
        w0 = (1.0 - st[I_K]) * u0
        w1 = (1.0 - st[I_K + 1]) * u1
        w2 = (1.0 - st[I_K + 2]) * u2
    else:
        w0 = u0
        w1 = u1
        w2 = u2
    qw = cfg[1] + cfg[19] * (w0 * w0 + w1 * w1 + w2 * w2)
    if density:
        qd = h * qw + cfg[6]
        qb = h * cfg[2] + cfg[6]
        qk = h * cfg[29]
    else:
        qd = h * h * qw + cfg[6]
        qb = h * h * cfg[2] + cfg[6]
        qk = h * h * cfg[29]

    # ---- prediction: c- = c + h (c x w) (paper) or c- = exp(-[w]x h) c;  P- = F P F^T + Q(h)
    if cfg[10] == 0.0:
        c0 = pc0 + h * (pc1 * w2 - pc2 * w1)
        c1 = pc1 + h * (pc2 * w0 - pc0 * w2)
        c2 = pc2 + h * (pc0 * w1 - pc1 * w0)
        A = (1.0, h * w2, -h * w1, -h * w2, 1.0, h * w0, h * w1, -h * w0, 1.0)
        s0 = h * pc0
        s1 = h * pc1
        s2 = h * pc2
        if not scaled:
            P = _ekf.predict_cov(P, pc0, pc1, pc2, w0, w1, w2, h, qd, qb)
    else:
        A = rotation(w0, w1, w2, h)
        c0 = A[0] * pc0 + A[1] * pc1 + A[2] * pc2
        c1 = A[3] * pc0 + A[4] * pc1 + A[5] * pc2
        c2 = A[6] * pc0 + A[7] * pc1 + A[8] * pc2
        # d c- / d b = -h [c_mid]x (first order in h, about the middle of the step)
        s0 = 0.5 * h * (pc0 + c0)
        s1 = 0.5 * h * (pc1 + c1)
        s2 = 0.5 * h * (pc2 + c2)
        if not scaled:
            P = _ekf.predict_cov_rot(P, A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8],
                                     s0, s1, s2, qd, qb)
    if scaled:
        P9 = _ekf.predict_cov9(P9, A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8],
                               s0, s1, s2, u0, u1, u2, qd, qb, qk)

    if cfg[18] != 0.0:
        if scaled:
            _record9(st, c0, c1, c2, P9, A, s0, s1, s2, u0, u1, u2)
        else:
            _record(st, c0, c1, c2, P, A, s0, s1, s2)

    # ---- rest detection: gyroscope and accelerometer close to their recent means for long enough
    at_rest = False
    if cfg[13] > 0.0:
        k = st[I_KREST]
        st[I_GLP] += k * (gx - st[I_GLP])
        st[I_GLP + 1] += k * (gy - st[I_GLP + 1])
        st[I_GLP + 2] += k * (gz - st[I_GLP + 2])
        dg = (gx - st[I_GLP]) ** 2 + (gy - st[I_GLP + 1]) ** 2 + (gz - st[I_GLP + 2]) ** 2
        da = 0.0
        if acc_ok:
            st[I_ALP] += k * (ax - st[I_ALP])
            st[I_ALP + 1] += k * (ay - st[I_ALP + 1])
            st[I_ALP + 2] += k * (az - st[I_ALP + 2])
            da = (ax - st[I_ALP]) ** 2 + (ay - st[I_ALP + 1]) ** 2 + (az - st[I_ALP + 2]) ** 2
        # the squared deviations are low-passed too, so that white noise alone (a noisy gyro
        # at a high rate) does not keep interrupting a still period
        kd = st[I_KDEV]  # a fifth of the rest low-pass time constant: noise averages out, motion shows fast
        st[I_DEV] += kd * (dg - st[I_DEV])
        if acc_ok:
            st[I_DEV + 1] += kd * (da - st[I_DEV + 1])
        th2 = cfg[13] * cfg[13]
        still = acc_ok and st[I_DEV] < th2 and st[I_DEV + 1] < cfg[14] * cfg[14]
        if still and cfg[20] > 0.0:
            # a steady rate far from the bias estimate (beyond what its uncertainty and the
            # rest threshold explain) is a steady turn, not a bias
            gate2 = cfg[20] * cfg[20]
            for i in range(3):
                pb = st[I_P + 7 * (i + 3)]
                if cfg[26] > 0.0:
                    pb = min(pb, cfg[26] * cfg[26])
                if (st[I_GLP + i] - st[I_B + i]) ** 2 > gate2 * (pb + cfg[21] * cfg[21]):
                    still = False
        if still and cfg[22] > 0.0:
            # a slow turn across gravity moves the accelerometer's direction over the still
            # period, while rest does not
            if st[I_REST_T] == 0.0:
                st[I_AREF] = st[I_ALP]
                st[I_AREF + 1] = st[I_ALP + 1]
                st[I_AREF + 2] = st[I_ALP + 2]
            elif ((st[I_ALP] - st[I_AREF]) ** 2 + (st[I_ALP + 1] - st[I_AREF + 1]) ** 2
                  + (st[I_ALP + 2] - st[I_AREF + 2]) ** 2) > cfg[22] * cfg[22]:
                still = False
        if still:
            st[I_REST_T] += h
        else:
            st[I_REST_T] = 0.0
        at_rest = st[I_REST_T] >= cfg[15]
    if st[I_REST] == 1.0 and not at_rest:
        # motion resumes. The zero-rate update measured the bias at zero rate; the bias seen in
        # motion differs from it by rate-dependent gyro errors: add their variance cfg[27], and
        # (cfg[30] > 0) start from the offset learnt in the last motion
        q = cfg[27]
        d0 = d1 = d2 = 0.0
        if cfg[30] > 0.0:
            for i in range(3):
                st[I_BSTART + i] = st[3 + i]
            st[I_BVALID] = 1.0
            st[I_MOVE_T] = 0.0
            if st[I_DVALID] != 0.0 and st[I_RESTDUR] >= cfg[15]:  # not after a flicker of rest
                d0 = st[I_DOFF]
                d1 = st[I_DOFF + 1]
                d2 = st[I_DOFF + 2]
                st[3] += d0
                st[4] += d1
                st[5] += d2
                if coupled:  # the low-pass as if turned with the new bias
                    for i in range(3):
                        st[I_M + i] += st[I_SLP + 3 * i] * d0 + st[I_SLP + 3 * i + 1] * d1 + st[I_SLP + 3 * i + 2] * d2
        if q > 0.0:
            if scaled:
                P9 = _add_bias_var9(P9, q)
            else:
                P = (P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12], P[13],
                     P[14], P[15] + q, P[16], P[17], P[18] + q, P[19], P[20] + q)
        if cfg[18] != 0.0:
            _record_motion_resumes(st, scaled, q, d0, d1, d2)
    elif cfg[30] > 0.0 and st[I_REST] == 0.0 and at_rest:
        # rest begins: after enough motion, keep the bias learnt in it minus the rest bias before it
        if st[I_BVALID] != 0.0 and st[I_MOVE_T] >= cfg[30]:
            # the offset is a draw from the motion-bias prior (sigma^2 = cfg[27]): beyond three
            # sigma it is more likely a misestimate than the sensor, and is not believed further
            lim = 3.0 * math.sqrt(cfg[27])
            for i in range(3):
                st[I_DOFF + i] = min(max(st[3 + i] - st[I_BSTART + i], -lim), lim)
            st[I_DVALID] = 1.0
    if cfg[30] > 0.0:
        if at_rest:
            st[I_RESTDUR] = 0.0 if st[I_REST] == 0.0 else st[I_RESTDUR] + h
        else:
            st[I_MOVE_T] += h
    st[I_REST] = 1.0 if at_rest else 0.0

    # ---- measurement: the accelerometer sample, or its low-pass carried along by the gyroscope
    m0 = ax
    m1 = ay
    m2 = az
    if cfg[12] > 0.0:
        m0 = A[0] * st[I_M] + A[1] * st[I_M + 1] + A[2] * st[I_M + 2]
        m1 = A[3] * st[I_M] + A[4] * st[I_M + 1] + A[5] * st[I_M + 2]
        m2 = A[6] * st[I_M] + A[7] * st[I_M + 1] + A[8] * st[I_M + 2]
        if coupled:
            _turn_sensitivity(st, A, g0 * s0, g0 * s1, g0 * s2)
            if scaled:
                _turn_sensitivity_k(st, A, g0 * s0, g0 * s1, g0 * s2, u0, u1, u2)
        if acc_ok:
            # exponential average, normalised by the weight of the data seen so far (so that
            # the first sample does not linger), and R scaled by that weight below
            k = st[I_KLP]
            st[I_W] += k * (1.0 - st[I_W])
            k /= st[I_W]
            m0 += k * (ax - m0)
            m1 += k * (ay - m1)
            m2 += k * (az - m2)
            if coupled:
                for i in range(9):
                    st[I_SLP + i] *= 1.0 - k
                if scaled:
                    for i in range(9):
                        st[I_SK + i] *= 1.0 - k
        st[I_M] = m0
        st[I_M + 1] = m1
        st[I_M + 2] = m2
    if at_rest and cfg[23] > 0.0 and acc_ok:
        # at rest the accelerometer sees gravity alone: the sample itself is the measurement
        m0 = ax
        m1 = ay
        m2 = az

    # ---- update in units of g0: z/g0 = c + v, H = [I 0] (or [I G], G = -S/g0, when the low-pass
    # is coupled to the bias), adaptive R from the raw sample
    status = STATUS_OK
    b0 = st[3]
    b1 = st[4]
    b2 = st[5]
    k0 = st[I_K]
    k1 = st[I_K + 1]
    k2 = st[I_K + 2]
    if acc_ok:
        e0 = ax - g0 * c0
        e1 = ay - g0 * c1
        e2 = az - g0 * c2
        if cfg[12] > 0.0:  # the acceleration left in the measurement actually used
            ea = math.sqrt((m0 - g0 * c0) ** 2 + (m1 - g0 * c1) ** 2 + (m2 - g0 * c2) ** 2)
        else:
            ea = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        r = (cfg[3] + cfg[4] * ea) / (g0 * g0)
        if cfg[31] > 0.0:
            # while the sensor hardly turns, slow linear acceleration in the low-pass looks just
            # like a tilt: more variance, falling off as the rate passes cfg[32]
            wr = (w0 * w0 + w1 * w1 + w2 * w2) / (cfg[32] * cfg[32])
            # leaning on the gyroscope pays only once its bias is known: fade the extra variance
            # out while the mean bias variance is large against cfg[33]^2
            if scaled:
                vb = (P9[24] + P9[30] + P9[35]) / 3.0
            else:
                vb = (P[15] + P[18] + P[20]) / 3.0
            fb = 1.0 / (1.0 + vb / (cfg[33] * cfg[33])) if cfg[33] > 0.0 else 1.0
            r += fb * cfg[31] / (1.0 + wr) / (g0 * g0)
        if at_rest and cfg[23] > 0.0:
            r = cfg[23] / (g0 * g0)
        if density:
            r /= h
        if cfg[12] > 0.0 and not (at_rest and cfg[23] > 0.0):
            r /= st[I_W]
        y0 = m0 / g0 - c0
        y1 = m1 / g0 - c1
        y2 = m2 / g0 - c2
        if scaled:
            g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
            h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
            if coupled and not (at_rest and cfg[23] > 0.0):
                g00, g01, g02, g10, g11, g12, g20, g21, g22 = _coupling(st, g0, I_SLP)
                h00, h01, h02, h10, h11, h12, h20, h21, h22 = _coupling(st, g0, I_SK)
            M9 = _ekf.cross9(P9, g00, g01, g02, g10, g11, g12, g20, g21, g22,
                             h00, h01, h02, h10, h11, h12, h20, h21, h22)
            E = _ekf.innov9(M9, g00, g01, g02, g10, g11, g12, g20, g21, g22,
                            h00, h01, h02, h10, h11, h12, h20, h21, h22)
            i00, i01, i02, i11, i12, i22 = _inv3(E[0] + r, E[1], E[2], E[3] + r, E[4], E[5] + r)
            K9 = _ekf.gain9(M9, i00, i01, i02, i11, i12, i22)
            c0, c1, c2 = _correct9(st, K9, c0, c1, c2, y0, y1, y2)
            P9 = _ekf.update_cov9(P9, K9, M9)
        elif coupled and not (at_rest and cfg[23] > 0.0):
            g00, g01, g02, g10, g11, g12, g20, g21, g22 = _coupling(st, g0, I_SLP)
            M = _ekf.cross_lp(P, g00, g01, g02, g10, g11, g12, g20, g21, g22)
            E = _ekf.innov_lp(M, g00, g01, g02, g10, g11, g12, g20, g21, g22)
            i00, i01, i02, i11, i12, i22 = _inv3(E[0] + r, E[1], E[2], E[3] + r, E[4], E[5] + r)
            K = _ekf.gain_lp(M, i00, i01, i02, i11, i12, i22)
            c0, c1, c2 = _correct(st, K, c0, c1, c2, y0, y1, y2)
            P = _ekf.update_cov_lp(P, K, M)
        else:
            c0, c1, c2, P = _update_direct(st, cfg, P, r, c0, c1, c2, y0, y1, y2)
    else:
        status = STATUS_PREDICT_ONLY
    # ---- at rest: the low-passed gyroscope measures the bias, H = [0 I]
    if at_rest:
        rb = cfg[16] / h if density else cfg[16]
        y0 = st[I_GLP] - st[3]
        y1 = st[I_GLP + 1] - st[4]
        y2 = st[I_GLP + 2] - st[5]
        if scaled:
            # the bias block of P9: (3,3) (3,4) (3,5) (4,4) (4,5) (5,5) at 24 25 26 30 31 35
            i00, i01, i02, i11, i12, i22 = _inv3(P9[24] + rb, P9[25], P9[26], P9[30] + rb, P9[31],
                                                 P9[35] + rb)
            K9 = _ekf.gain_bias9(P9, i00, i01, i02, i11, i12, i22)
            c0, c1, c2 = _correct9(st, K9, c0, c1, c2, y0, y1, y2)
            P9 = _ekf.update_cov_bias9(P9, K9)
        else:
            i00, i01, i02, i11, i12, i22 = _inv3(P[15] + rb, P[16], P[17], P[18] + rb, P[19], P[20] + rb)
            K = _ekf.gain_bias(P, i00, i01, i02, i11, i12, i22)
            c0, c1, c2 = _correct(st, K, c0, c1, c2, y0, y1, y2)
            P = _ekf.update_cov_bias(P, K)

    if coupled:
        # the low-pass was turned with the old bias estimate: move it as if turned with the new one
        d0 = st[3] - b0
        d1 = st[4] - b1
        d2 = st[5] - b2
        for i in range(3):
            st[I_M + i] += st[I_SLP + 3 * i] * d0 + st[I_SLP + 3 * i + 1] * d1 + st[I_SLP + 3 * i + 2] * d2
        if scaled:
            d0 = st[I_K] - k0
            d1 = st[I_K + 1] - k1
            d2 = st[I_K + 2] - k2
            for i in range(3):
                st[I_M + i] += st[I_SK + 3 * i] * d0 + st[I_SK + 3 * i + 1] * d1 + st[I_SK + 3 * i + 2] * d2

    # ---- projection onto |c| = 1:  J = blockdiag((I - u u^T) / L, I), u = c / L
    L = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    u0 = c0 / L
    u1 = c1 / L
    u2 = c2 / L
    st[0] = u0
    st[1] = u1
    st[2] = u2
    if scaled:
        _store_cov9(st, _ekf.project_cov9(P9, u0, u1, u2, L))
    else:
        _store_cov(st, _ekf.project_cov(P, u0, u1, u2, L))

    if status == STATUS_OK:
        st[I_ACC] = ax - g0 * u0
        st[I_ACC + 1] = ay - g0 * u1
        st[I_ACC + 2] = az - g0 * u2
    else:
        for i in range(3):
            st[I_ACC + i] = np.nan

    # ---- relative yaw, from the rate corrected with the a-posteriori bias
    v0 = gx - st[3]
    v1 = gy - st[4]
    v2 = gz - st[5]
    if scaled:
        v0 *= 1.0 - st[I_K]
        v1 *= 1.0 - st[I_K + 1]
        v2 *= 1.0 - st[I_K + 2]
    if cfg[8] == 0.0:
        # published: rebuild two rows of R from the previous yaw and the previous c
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
        R11, R21 = _advance_row(st, A, v0, v1, v2, h, cfg[10] != 0.0)
    st[I_YAW] = math.atan2(R21, R11)
    nr = math.sqrt(R11 * R11 + R21 * R21)
    if nr > 0.0:
        st[I_CY] = R11 / nr
        st[I_SY] = R21 / nr
    return status


@njit(**_NB)
def _advance_row(st, B, v0, v1, v2, h, exact):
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
    u0 = st[0]
    u1 = st[1]
    u2 = st[2]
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


@njit(**_NB)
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

    Returns the step status, -1 for wrong shapes, -2 for a non-finite or non-positive h.
    """
    if g.shape[0] != 3 or a.shape[0] != 3:
        return -1
    if not (h > 0.0 and h < math.inf):
        return -2
    return step(buf[:ST_LEN], buf[ST_LEN:], g[0], g[1], g[2], a[0], a[1], a[2], h)


@njit(**_NB)
def run_batch(st, cfg, gyr, acc, dt, out_x, out_pd, out_euler, out_q, out_a, out_P, out_status):
    """Run :func:`step` over every row of ``gyr``/``acc`` and record the outputs.

    ``out_pd`` receives the three bias variances.

    ``out_P`` has either zero rows (covariance not wanted) or one per sample.
    """
    n = gyr.shape[0]
    want_P = out_P.shape[0] > 0
    for k in range(n):
        out_status[k] = step(st, cfg, gyr[k, 0], gyr[k, 1], gyr[k, 2],
                             acc[k, 0], acc[k, 1], acc[k, 2], dt[k])
        for i in range(6):
            out_x[k, i] = st[i]
        for i in range(3):
            out_pd[k, i] = st[I_P + 7 * (i + 3)]
        for i in range(3):
            out_a[k, i] = st[I_ACC + i]
        c0 = st[0]
        c1 = st[1]
        c2 = st[2]
        out_euler[k, 0] = math.atan2(c1, c2)
        out_euler[k, 1] = math.asin(min(1.0, max(-1.0, -c0)))
        out_euler[k, 2] = st[I_YAW]
        quat_from_state(c0, c1, c2, st[I_CY], st[I_SY], out_q[k])
        if want_P:
            for i in range(6):
                for j in range(6):
                    out_P[k, i, j] = st[I_P + 6 * i + j]
