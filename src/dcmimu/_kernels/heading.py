"""Compiled heading filter: absolute heading from a magnetometer, outside the tilt filter.

The DCM filter gives the orientation ``q_rel`` with a relative yaw. This filter estimates the
heading offset delta that turns it into an absolute one, q_abs = Rz(delta) q_rel (z up, y
magnetic north), together with a hard-iron offset h of the magnetometer (sensor frame). It
reads the DCM filter's output and never writes to it, so the magnetometer cannot change the
inclination or the gyroscope bias. docs/equations.md §9 has the method; in short, per sample:

- prediction: the relative yaw already carries the bias-corrected gyroscope; delta and h are
  random walks (with the optional rate state beta, delta += beta dt);
- measurement: m = R_rel^T Rz(-delta) m_ref + h + noise, m_ref the field in the navigation
  frame (from the first sample: east 0, north B_h, up B_v), the noise a density;
- tests before each update: the norm and dip of m - h against m_ref's, and the innovation's
  Mahalanobis distance. A disturbed sample is not used (the gyroscope alone carries the
  heading); a lasting disturbance rolls delta back a little and the samples after it count less;
- while disturbed, candidate explanations are collected over windows: a new hard-iron offset
  (steady in the sensor frame while the sensor turns: a magnet attached to it) and, optionally,
  a new local field; a drifted heading is recovered (the same discrepancy at every orientation);
- self-calibration: over windows of turns that are mostly disturbed, the field and the hard
  iron are fitted jointly (linear in both with R known), for a magnetometer never calibrated.

The state ``hs`` and configuration ``hc`` are flat float64 arrays with the named slots below.
"""

from __future__ import annotations

import math

from numba import njit

from dcmimu._kernels import dcm as _dcm
from dcmimu._kernels.layout import I_C, I_CY, I_PEND, I_SY
from dcmimu._kernels.layout import _offsets  # the same (slot, length, meaning) declarations as the DCM state

# ---- state: (slot, length, meaning)
HSTATE = (
    ("INIT", 1, "1 once the filter has been started from a magnetometer sample"),
    ("X", 5, "x = (delta, beta, h): heading offset (rad), its rate (rad/s) and hard-iron offset "
              "(sensor frame, field units)"),
    ("P", 25, "covariance of x, 5x5 row-major"),
    ("MREF", 3, "reference field in the navigation frame (east, north, up), field units"),
    ("QPREV", 4, "q_rel of the previous sample (to measure how far the sensor turned)"),
    ("DIST_T", 1, "time the field has been disturbed without a break, s"),
    ("WIN_T", 1, "time in the current candidate window, s"),
    ("WIN_N", 1, "samples in the current candidate window"),
    ("WIN_ROT", 1, "angle the sensor turned in the current candidate window, rad"),
    ("HSUM", 3, "window sums of the hard-iron candidate m - R^T Rz(-delta) m_ref"),
    ("HSQ", 3, "window sums of its squares"),
    ("ESUM", 3, "window sums of the field candidate Rz(delta) R_rel (m - h)"),
    ("ESQ", 3, "window sums of its squares"),
    ("GATE_T", 1, "time in the current recovery window (samples whose norm and dip fit), s"),
    ("GATE_ROT", 1, "angle the sensor turned in that window, rad"),
    ("OFF", 2, "sum and sum of squares, over that window, of the delta each sample implies (relative to "
                "GATE_D0), rad"),
    ("GATE_N", 1, "samples over that time"),
    ("GATE_F", 1, "of which failed the innovation gate"),
    ("GATE_D0", 1, "delta when that window began, rad"),
    ("HOME", 1, "1 while the reference field is the one learnt at the start (not a new field taken over)"),
    ("HIST", 16, "delta every HIST_STEP_S s while undisturbed: the last 16 (a ring)"),
    ("HIST_T", 1, "time since the last entry of HIST, s"),
    ("HIST_I", 1, "index of the newest entry of HIST"),
    ("HIST_N", 1, "entries in HIST"),
    ("ROLLED", 1, "1 once the current disturbance has rolled delta back"),
    ("SINCE", 1, "time since the last disturbance of at least SETTLE_MIN_S ended, s"),
    ("CONF_T", 1, "time the current reference has been confirmed (samples used), s"),
    ("RH_SUM", 3, "re-homing: sums of the field in the current navigation frame since the disturbance began"),
    ("RH_SQ", 3, "re-homing: sums of its squares"),
    ("RH_N", 1, "re-homing: samples"),
    ("RH_T", 1, "re-homing: time, s"),
    ("RH_ROT", 1, "re-homing: angle turned, rad"),
    ("SC_ATA", 21, "self-calibration window: upper triangle of A^T A of m = R^T v + h in (v, h) (6 unknowns)"),
    ("SC_ATB", 6, "self-calibration window: A^T m"),
    ("SC_BTB", 1, "self-calibration window: sum of |m|^2"),
    ("SC_N", 1, "self-calibration window: samples"),
    ("SC_T", 1, "self-calibration window: time, s"),
    ("SC_ROT", 1, "self-calibration window: angle turned, rad"),
    ("SC_DIST", 1, "self-calibration window: samples found disturbed"),
    ("SC_NU2", 1, "self-calibration window: sum of the squared innovations of the current model"),
    ("REGAP", 1, "1 after a gap (GAP_S) until delta has been found again from a field sample that fits"),
    ("SCR", 166, "scratch within one step: R (9), pred, dm_dd, u, nu (3 each), P H^T (15), S^-1 (9), K (15), S (9), "
                 "the self-calibration's matrix and its Cholesky factor (36 each), its solution (6), the turn (1), "
                 "two columns of the inverse and a unit vector (6 each)"),
)

HCONFIG = (
    ("SIGMA_REL", "noise of one sample of each field axis, as a fraction of |m_ref| (the innovation gate)"),
    ("DENSITY_REL", "noise density of each field axis used by the update, fraction of |m_ref| per sqrt(Hz): "
                    "the variance of one sample is (DENSITY_REL |m_ref|)^2 / dt, so the heading follows the "
                    "field with the same time constant at any rate"),
    ("Q_DELTA", "random walk of the heading offset, rad/sqrt(s)"),
    ("BETA_STD0", "prior std of the heading offset's rate beta (the bias about the vertical the DCM filter "
                  "leaves), rad/s; 0 = no rate state"),
    ("Q_BETA", "random walk of beta, rad/s/sqrt(s)"),
    ("Q_H_REL", "random walk of the hard-iron offset, fraction of |m_ref| per sqrt(s)"),
    ("H_STD0_REL", "prior std of the hard-iron offset, fraction of |m_ref|"),
    ("NORM_TOL", "disturbance: largest relative deviation of |m - h| from |m_ref|"),
    ("DIP_TOL", "disturbance: largest deviation of the dip from m_ref's, rad"),
    ("GATE2", "disturbance: largest squared Mahalanobis distance of the innovation; 0 = no test"),
    ("CAND_S", "length of a candidate window, s"),
    ("CAND_STD_REL", "largest std (per axis) of a candidate over its window, fraction of |m_ref|"),
    ("CAND_ROT", "least turn of the sensor over a window for a hard-iron candidate, rad; 0 = no hard iron"),
    ("NEW_FIELD_S", "disturbance time after which a new local field may be taken over, s; 0 = never"),
    ("REF_TAU_S", "time constant for learning |m_ref|'s horizontal and vertical parts, s; 0 = fixed"),
    ("RECOVER", "1 = take a heading discrepancy that holds at every orientation over (recovery after a drift)"),
    ("ROLLBACK_S", "when a disturbance has lasted ROLLBACK_AFTER_S, delta goes back to its value this long before "
                   "it was detected (a slowly growing disturbance passes the tests at first), s; 0 = off"),
    ("REHOME", "1 = a field steady in the room through turns for three times as long as the reference was ever "
               "confirmed (and REHOME_MIN_S) becomes the reference, heading included (a start in a disturbance)"),
    ("SELF_S", "self-calibration: length of its windows, s; 0 = off"),
    ("SELF_TURN", "self-calibration: least turn of the sensor over a window, rad"),
    ("SETTLE_S", "after a disturbance of at least SETTLE_MIN_S the update's noise is inflated by "
                 "1 + 9 exp(-t / SETTLE_S) (a fading disturbance passes the tests before it is gone), s; 0 = off"),
    ("GAP_S", "a step longer than this, s, is a gap: delta is found again from the next field sample that fits "
              "the reference; 0 = off"),
)


HSTATE_OFFSETS, HST_LEN = _offsets(HSTATE)
HCFG_LEN = len(HCONFIG)
# the slot constants, by name (a slot missing from HSTATE or HCONFIG, or one not named here, fails at import)
(J_INIT, J_X, J_P, J_MREF, J_QPREV, J_DIST_T, J_WIN_T, J_WIN_N, J_WIN_ROT, J_HSUM, J_HSQ, J_ESUM, J_ESQ,
 J_GATE_T, J_HOME, J_GATE_ROT, J_OFF, J_GATE_N, J_GATE_F, J_GATE_D0, J_HIST, J_HIST_T, J_HIST_I, J_HIST_N,
 J_ROLLED, J_SINCE, J_CONF_T, J_RH_SUM, J_RH_SQ, J_RH_N, J_RH_T, J_RH_ROT, J_SC_ATA, J_SC_ATB, J_SC_BTB, J_SC_N, J_SC_T, J_SC_ROT, J_SC_DIST, J_SC_NU2, J_REGAP,
 J_SCR) = (
    HSTATE_OFFSETS[n] for n in (
    "INIT", "X", "P", "MREF", "QPREV", "DIST_T", "WIN_T", "WIN_N", "WIN_ROT", "HSUM", "HSQ", "ESUM", "ESQ",
    "GATE_T", "HOME", "GATE_ROT", "OFF", "GATE_N", "GATE_F", "GATE_D0", "HIST", "HIST_T", "HIST_I", "HIST_N",
    "ROLLED", "SINCE", "CONF_T", "RH_SUM", "RH_SQ", "RH_N", "RH_T", "RH_ROT", "SC_ATA", "SC_ATB", "SC_BTB", "SC_N", "SC_T", "SC_ROT", "SC_DIST", "SC_NU2", "REGAP",
    "SCR"))
_CI = {row[0]: k for k, row in enumerate(HCONFIG)}
(D_SIGMA_REL, D_DENSITY_REL, D_Q_DELTA, D_BETA_STD0, D_Q_BETA, D_Q_H_REL, D_H_STD0_REL, D_NORM_TOL, D_DIP_TOL, D_GATE2, D_CAND_S, D_CAND_STD_REL,
 D_CAND_ROT, D_NEW_FIELD_S, D_REF_TAU_S, D_RECOVER, D_ROLLBACK_S, D_REHOME, D_SELF_S, D_SELF_TURN, D_SETTLE_S, D_GAP_S) = (
    _CI[n] for n in (
    "SIGMA_REL", "DENSITY_REL", "Q_DELTA", "BETA_STD0", "Q_BETA", "Q_H_REL", "H_STD0_REL", "NORM_TOL", "DIP_TOL", "GATE2", "CAND_S", "CAND_STD_REL",
    "CAND_ROT", "NEW_FIELD_S", "REF_TAU_S", "RECOVER", "ROLLBACK_S", "REHOME", "SELF_S", "SELF_TURN", "SETTLE_S", "GAP_S"))

# scratch offsets inside SCR
_S_R, _S_PRED, _S_DMDD, _S_U, _S_NU, _S_PHT, _S_SI, _S_K, _S_S, _S_M, _S_L, _S_TH, _S_TURN, _S_C0, _S_C1, _S_E = (
    0, 9, 12, 15, 18, 21, 36, 45, 60, 69, 105, 141, 147, 148, 154, 160)
SELF_GAIN = 4.0  #: a self-calibration must explain the window this many times better than the current model
SELF_DELTA_STD = math.radians(1.0)  #: a self-calibration must pin the heading down to this (1 sigma), rad

HIST_STEP_S = 0.25        #: period of the delta history, s
ROLLBACK_AFTER_S = 3.0    #: a disturbance this long rolls delta back
REHOME_MIN_S = 20.0       #: the least time a new field must hold before it can become the reference, s
REHOME_FACTOR = 3.0       #: ... and this many times as long as the reference was ever confirmed
SETTLE_MIN_S = 3.0        #: a disturbance this long makes the next samples count less for a while

#: positions in x: the heading offset, its rate, the hard iron (3)
XD, XB, XH = 0, 1, 2
NX = 5

#: flags written per sample
USED, DISTURBED, NO_MAG, HARD_IRON, NEW_FIELD = 0, 1, 2, 3, 4

_NB = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)  # no allocations: no reference counting


@njit(**_NB)
def _rot(q, R):
    """Rotation matrix (body -> navigation) of the unit quaternion q (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(**_NB)
def _start(hs, hc, R, m):
    """Start from one field sample: delta turns its horizontal part to north, beta = h = 0."""
    e0 = R[0, 0] * m[0] + R[0, 1] * m[1] + R[0, 2] * m[2]
    e1 = R[1, 0] * m[0] + R[1, 1] * m[1] + R[1, 2] * m[2]
    e2 = R[2, 0] * m[0] + R[2, 1] * m[1] + R[2, 2] * m[2]
    bh = math.hypot(e0, e1)
    if bh <= 1e-9 * (abs(e2) + 1e-300):
        return
    for i in range(NX):
        hs[J_X + i] = 0.0
    _adopt(hs, e0, e1, e2, 0.0)
    b = math.sqrt(bh * bh + e2 * e2)
    P = hs[J_P:J_P + NX * NX].reshape((NX, NX))
    P[:, :] = 0.0
    P[XD, XD] = (hc[D_SIGMA_REL] * b / bh) ** 2  # one sample's angle variance
    P[XB, XB] = hc[D_BETA_STD0] ** 2
    for i in range(3):
        P[XH + i, XH + i] = (hc[D_H_STD0_REL] * b) ** 2
    hs[J_SINCE] = 1e9
    hs[J_INIT] = 1.0


@njit(**_NB)
def _adopt(hs, e0, e1, e2, delta0):
    """The field e (in the navigation frame that delta0 gives) becomes the reference: delta turns
    its horizontal part to north, m_ref = (0, |e_h|, e_up). Returns |e_h|."""
    bh = math.hypot(e0, e1)
    hs[J_X + XD] = delta0 + 0.5 * math.pi - math.atan2(e1, e0)
    hs[J_MREF] = 0.0
    hs[J_MREF + 1] = bh
    hs[J_MREF + 2] = e2
    hs[J_HOME] = 1.0
    return bh


@njit(**_NB)
def _predict(hs, hc, b, dt):
    """delta += beta dt; P = F P F^T + Q (P row-major at J_P, indexed directly: no views in
    the per-sample path)."""
    if hc[D_BETA_STD0] > 0.0:
        hs[J_X + XD] += hs[J_X + XB] * dt
        for j in range(NX):          # rows: F P
            hs[J_P + XD * NX + j] += dt * hs[J_P + XB * NX + j]
        for i in range(NX):          # columns: (F P) F^T
            hs[J_P + i * NX + XD] += dt * hs[J_P + i * NX + XB]
        hs[J_P + XB * NX + XB] += hc[D_Q_BETA] ** 2 * dt
    hs[J_P + XD * NX + XD] += hc[D_Q_DELTA] ** 2 * dt
    qh = (hc[D_Q_H_REL] * b) ** 2 * dt
    if qh > 0.0:
        for i in range(3):
            hs[J_P + (XH + i) * (NX + 1)] += qh


@njit(**_NB)
def _clear_window(hs):
    hs[J_WIN_T] = 0.0
    hs[J_WIN_N] = 0.0
    hs[J_WIN_ROT] = 0.0
    for i in range(3):
        hs[J_HSUM + i] = 0.0
        hs[J_HSQ + i] = 0.0
        hs[J_ESUM + i] = 0.0
        hs[J_ESQ + i] = 0.0


@njit(**_NB)
def _window_std(hs, j_sum, j_sq, n):
    """Largest per-axis std of a candidate from its n-sample sums (at j_sum) and sums of squares (at j_sq)."""
    worst = 0.0
    for i in range(3):
        mu = hs[j_sum + i] / n
        var = max(hs[j_sq + i] / n - mu * mu, 0.0)
        worst = max(worst, math.sqrt(var))
    return worst


@njit(**_NB)
def _inv3(hs, s0, i0):
    """hs[i0:i0+9] = inverse of the symmetric 3x3 at hs[s0:s0+9] (cofactors); False when singular."""
    a, b_, c = hs[s0], hs[s0 + 1], hs[s0 + 2]
    d, e, f = hs[s0 + 4], hs[s0 + 5], hs[s0 + 8]
    c00 = d * f - e * e
    c01 = c * e - b_ * f
    c02 = b_ * e - c * d
    det = a * c00 + b_ * c01 + c * c02
    if not (det > 0.0):
        return False
    inv = 1.0 / det
    hs[i0] = c00 * inv
    hs[i0 + 1] = hs[i0 + 3] = c01 * inv
    hs[i0 + 2] = hs[i0 + 6] = c02 * inv
    hs[i0 + 4] = (a * f - c * c) * inv
    hs[i0 + 5] = hs[i0 + 7] = (b_ * c - a * e) * inv
    hs[i0 + 8] = (a * d - b_ * b_) * inv
    return True


@njit(**_NB)
def _update(hs, hc, sc, b, dt, rscale):
    """EKF update of x with the innovation nu (3) and H = [dm_dd, 0, I]. Returns the squared
    Mahalanobis distance (with one sample's noise SIGMA_REL) and whether the gate passed; the
    update (with the noise density DENSITY_REL) is applied only then: x += K nu,
    P -= K (P H^T)^T, symmetrised. P, P H^T, S, S^-1 and K are indexed in hs directly; dm_dd
    and nu come from the scratch sc."""
    dm_dd = (sc[_S_DMDD], sc[_S_DMDD + 1], sc[_S_DMDD + 2])
    nu = (sc[_S_NU], sc[_S_NU + 1], sc[_S_NU + 2])
    p0 = J_P
    pht = J_SCR + _S_PHT     # P H^T, NX x 3
    si = J_SCR + _S_SI       # S^-1, 3 x 3
    kk = J_SCR + _S_K        # K, NX x 3
    ss = J_SCR + _S_S        # S, 3 x 3
    r = (hc[D_DENSITY_REL] * b) ** 2 / dt
    r_gate = max(r, (hc[D_SIGMA_REL] * b) ** 2)
    r *= rscale
    for i in range(NX):
        pd = hs[p0 + i * NX + XD]
        for j in range(3):
            hs[pht + 3 * i + j] = pd * dm_dd[j] + hs[p0 + i * NX + XH + j]
    for i in range(3):
        for j in range(3):
            hs[ss + 3 * i + j] = dm_dd[i] * hs[pht + 3 * XD + j] + hs[pht + 3 * (XH + i) + j]
        hs[ss + 4 * i] += r_gate
    if not _inv3(hs, ss, si):
        return math.inf, False
    d2 = 0.0
    for i in range(3):
        for j in range(3):
            d2 += nu[i] * hs[si + 3 * i + j] * nu[j]
    if hc[D_GATE2] > 0.0 and d2 > hc[D_GATE2]:
        return d2, False
    if r != r_gate:
        for i in range(3):
            hs[ss + 4 * i] += r - r_gate
        if not _inv3(hs, ss, si):
            return d2, False
    for i in range(NX):
        a0, a1, a2 = hs[pht + 3 * i], hs[pht + 3 * i + 1], hs[pht + 3 * i + 2]
        for j in range(3):
            hs[kk + 3 * i + j] = a0 * hs[si + j] + a1 * hs[si + 3 + j] + a2 * hs[si + 6 + j]
        hs[J_X + i] += hs[kk + 3 * i] * nu[0] + hs[kk + 3 * i + 1] * nu[1] + hs[kk + 3 * i + 2] * nu[2]
    for i in range(NX):
        for j in range(i, NX):
            v = hs[p0 + i * NX + j] - (hs[kk + 3 * i] * hs[pht + 3 * j] + hs[kk + 3 * i + 1] * hs[pht + 3 * j + 1]
                                      + hs[kk + 3 * i + 2] * hs[pht + 3 * j + 2])
            w = hs[p0 + j * NX + i] - (hs[kk + 3 * j] * hs[pht + 3 * i] + hs[kk + 3 * j + 1] * hs[pht + 3 * i + 1]
                                      + hs[kk + 3 * j + 2] * hs[pht + 3 * i + 2])
            hs[p0 + i * NX + j] = hs[p0 + j * NX + i] = 0.5 * (v + w)
    return d2, True


@njit(**_NB)
def step(hs, hc, q, m, dt):
    """One sample: q the DCM filter's q_rel (w, x, y, z), m the field (sensor frame, NaN if
    missing), dt in s. Returns the flag (USED, DISTURBED, NO_MAG, HARD_IRON, NEW_FIELD)."""
    flag = _step_core(hs, hc, q, m, dt)
    if hc[D_SELF_S] > 0.0 and flag != NO_MAG and hs[J_INIT] != 0.0:
        if _self_calibrate(hs, hc, m, dt, flag):
            return HARD_IRON
    return flag


@njit(**_NB)
def _self_calibrate(hs, hc, m, dt, flag):
    """Joint heading and hard-iron fit over a window, for a magnetometer whose hard iron is not
    known (never calibrated, or changed): with the relative orientation R from the gyroscope,
    m = R^T v + h is linear in the field v (relative navigation frame) and h. When the window
    has turned enough, most of its samples were found disturbed, and the fit explains them
    (residual within the candidate tolerance), its v and h are taken over. Returns True then."""
    if hs[J_SC_N] == 0.0 and flag != DISTURBED:
        return False  # a window begins with a disturbed sample
    R = hs[J_SCR + _S_R:J_SCR + _S_R + 9].reshape((3, 3))
    ata = hs[J_SC_ATA:J_SC_ATA + 21]
    atb = hs[J_SC_ATB:J_SC_ATB + 6]
    for i in range(3):   # the row of m_i: (R[0, i], R[1, i], R[2, i], e_i)
        row = (R[0, i], R[1, i], R[2, i], 1.0 if i == 0 else 0.0, 1.0 if i == 1 else 0.0, 1.0 if i == 2 else 0.0)
        k = 0
        for a in range(6):
            ra = row[a]
            atb[a] += ra * m[i]
            for c in range(a, 6):
                ata[k] += ra * row[c]
                k += 1
    hs[J_SC_BTB] += m[0] * m[0] + m[1] * m[1] + m[2] * m[2]
    hs[J_SC_N] += 1.0
    hs[J_SC_T] += dt
    hs[J_SC_ROT] += hs[J_SCR + _S_TURN]
    if flag == DISTURBED:
        hs[J_SC_DIST] += 1.0
    nu = hs[J_SCR + _S_NU:J_SCR + _S_NU + 3]
    hs[J_SC_NU2] += nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2]
    if hs[J_SC_T] < hc[D_SELF_S]:
        return False
    n = hs[J_SC_N]
    enough = hs[J_SC_ROT] >= hc[D_SELF_TURN] and hs[J_SC_DIST] >= 0.5 * n
    done = False
    if enough:
        done = _self_solve(hs, hc, n)
    for i in range(21):
        ata[i] = 0.0
    for i in range(6):
        atb[i] = 0.0
    hs[J_SC_BTB] = hs[J_SC_N] = hs[J_SC_T] = hs[J_SC_ROT] = hs[J_SC_DIST] = hs[J_SC_NU2] = 0.0
    return done


@njit(**_NB)
def _self_factor(hs, M, L):
    """M = the window's A^T A, and L the Cholesky factor of M + ridge I (the ridge, 1e-6 of the
    mean diagonal, for what the turns left undetermined). False when it is not positive."""
    ata = hs[J_SC_ATA:J_SC_ATA + 21]
    k = 0
    tr = 0.0
    for a in range(6):
        for c in range(a, 6):
            M[a, c] = M[c, a] = ata[k]
            k += 1
        tr += M[a, a]
    ridge = 1e-6 * tr / 6.0
    for i in range(6):
        for j in range(i + 1):
            v = M[i, j] + (ridge if i == j else 0.0)
            for q in range(j):
                v -= L[i, q] * L[j, q]
            if i == j:
                if v <= 0.0:
                    return False
                L[i, i] = math.sqrt(v)
            else:
                L[i, j] = v / L[j, j]
    return True


@njit(**_NB)
def _chol_solve(L, b, x):
    """x = (L L^T)^-1 b for the 6x6 lower factor L."""
    for i in range(6):
        v = b[i]
        for q in range(i):
            v -= L[i, q] * x[q]
        x[i] = v / L[i, i]
    for i in range(5, -1, -1):
        v = x[i]
        for q in range(i + 1, 6):
            v -= L[q, i] * x[q]
        x[i] = v / L[i, i]


@njit(**_NB)
def _self_solve(hs, hc, n):
    """Solve the window's normal equations (a little ridge for what the turns left undetermined)
    and take the fit over if it explains the samples and changes the hard iron."""
    M = hs[J_SCR + _S_M:J_SCR + _S_M + 36].reshape((6, 6))
    L = hs[J_SCR + _S_L:J_SCR + _S_L + 36].reshape((6, 6))
    if not _self_factor(hs, M, L):
        return False
    th = hs[J_SCR + _S_TH:J_SCR + _S_TH + 6]
    atb = hs[J_SC_ATB:J_SC_ATB + 6]
    _chol_solve(L, atb, th)
    # residual of the fit: |m|^2 - 2 th.A^T m + th^T A^T A th
    rss = hs[J_SC_BTB]
    for a in range(6):
        rss -= 2.0 * th[a] * atb[a]
        for c in range(6):
            rss += th[a] * M[a, c] * th[c]
    bv = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    bh = math.hypot(th[0], th[1])
    if not (bv > 0.0 and bh > 0.05 * bv):
        return False
    sigma = math.sqrt(max(rss, 0.0) / (3.0 * n))
    tol = hc[D_CAND_STD_REL] * bv
    # how well the window's turns determine the heading: the fit's variance of atan2(v1, v0)
    c0 = hs[J_SCR + _S_C0:J_SCR + _S_C0 + 6]
    c1 = hs[J_SCR + _S_C1:J_SCR + _S_C1 + 6]
    e = hs[J_SCR + _S_E:J_SCR + _S_E + 6]
    for i in range(6):
        e[i] = 0.0
    e[0] = 1.0
    _chol_solve(L, e, c0)
    e[0] = 0.0
    e[1] = 1.0
    _chol_solve(L, e, c1)
    g0, g1 = -th[1] / (bh * bh), th[0] / (bh * bh)
    var_delta = max(sigma, hc[D_SIGMA_REL] * bv) ** 2 * (g0 * g0 * c0[0] + 2.0 * g0 * g1 * c0[1] + g1 * g1 * c1[1])
    if not (var_delta <= SELF_DELTA_STD ** 2):
        return False
    dh = math.sqrt((th[3] - hs[J_X + XH]) ** 2 + (th[4] - hs[J_X + XH + 1]) ** 2 + (th[5] - hs[J_X + XH + 2]) ** 2)
    # it must explain the samples, far better than the current model does (a room whose field
    # varies from place to place also leaves the current model disturbed, but a fit of it only
    # halves the misfit), and move the hard iron by more than a calibration leaves
    current = math.sqrt(hs[J_SC_NU2] / (3.0 * n))
    if sigma > tol or sigma * SELF_GAIN > current or dh <= 2.0 * tol:
        return False
    _self_take_over(hs, hc, th, bh, bv, sigma, var_delta)
    return True


@njit(**_NB)
def _self_take_over(hs, hc, th, bh, bv, sigma, var_delta):
    """The self-calibration's fit th = (v, h) becomes the state: v = Rz(-delta) (0, B_h, B_v)."""
    _adopt(hs, th[0], th[1], th[2], 0.0)
    for i in range(3):
        hs[J_X + XH + i] = th[3 + i]
    P = hs[J_P:J_P + NX * NX].reshape((NX, NX))
    P[:, :] = 0.0
    P[XD, XD] = var_delta
    P[XB, XB] = hc[D_BETA_STD0] ** 2
    for i in range(3):
        P[XH + i, XH + i] = sigma * sigma / 4.0 + (hc[D_H_STD0_REL] * bv) ** 2
    hs[J_DIST_T] = 0.0
    _clear_window(hs)
    _clear_gate(hs)


@njit(**_NB)
def _across_gap(hs):
    """A gap: the relative yaw was not turned across it, so delta is to be found again
    (:func:`_find_again`), and every window that sums samples in the relative navigation
    frame (hard-iron candidates, recovery, re-homing, self-calibration) and the history of
    delta (the roll-back's) begin again."""
    hs[J_REGAP] = 1.0
    _clear_window(hs)
    _clear_gate(hs)
    _clear_rehome(hs)
    hs[J_HIST_N] = 0.0
    for i in range(J_SC_ATA, J_SC_NU2 + 1):
        hs[i] = 0.0


@njit(**_NB)
def _find_again(hs, hc, R, u, b):
    """After a gap: delta from this field sample u = m - h (which fits the reference's size and
    dip), so that its horizontal part points where the reference's does; its variance one
    sample's, uncorrelated with the rest; the reference, the hard iron and the rate kept."""
    e0 = R[0, 0] * u[0] + R[0, 1] * u[1] + R[0, 2] * u[2]
    e1 = R[1, 0] * u[0] + R[1, 1] * u[1] + R[1, 2] * u[2]
    bh = math.hypot(e0, e1)
    hs[J_REGAP] = 0.0
    if not bh > 0.0:
        return
    ref = math.atan2(hs[J_MREF + 1], hs[J_MREF])
    hs[J_X + XD] = ref - math.atan2(e1, e0)
    for i in range(NX):
        hs[J_P + XD * NX + i] = 0.0
        hs[J_P + i * NX + XD] = 0.0
    hs[J_P + XD * NX + XD] = (hc[D_SIGMA_REL] * b / bh) ** 2


@njit(**_NB)
def _step_core(hs, hc, q, m, dt):
    """:func:`step` without the self-calibration."""
    sc = hs[J_SCR:J_SCR + 166]
    R = sc[_S_R:_S_R + 9].reshape((3, 3))
    _rot(q, R)
    turned = _turned(hs, q)
    mr0, mr1, mr2 = hs[J_MREF], hs[J_MREF + 1], hs[J_MREF + 2]
    b = math.sqrt(mr0 * mr0 + mr1 * mr1 + mr2 * mr2)
    if hs[J_INIT] != 0.0:
        _predict(hs, hc, b, dt)
        if hc[D_GAP_S] > 0.0 and dt > hc[D_GAP_S]:
            _across_gap(hs)
    if not (math.isfinite(m[0]) and math.isfinite(m[1]) and math.isfinite(m[2])):
        return NO_MAG
    if hs[J_INIT] == 0.0:
        _start(hs, hc, R, m)
        return USED if hs[J_INIT] != 0.0 else NO_MAG
    hs[J_WIN_ROT] += turned
    delta = hs[J_X + XD]
    cd, sd = math.cos(delta), math.sin(delta)
    r0, r1 = _predict_field(hs, sc, R, m, cd, sd)
    u = (sc[_S_U], sc[_S_U + 1], sc[_S_U + 2])   # m - h
    # disturbance tests: norm and dip of m - h (independent of the heading), then the innovation
    up = R[2, 0] * u[0] + R[2, 1] * u[1] + R[2, 2] * u[2]
    ok = _fits_reference(hs, hc, u, up, b)
    if ok and hs[J_REGAP] != 0.0:
        _find_again(hs, hc, R, u, b)
        cd, sd = math.cos(hs[J_X + XD]), math.sin(hs[J_X + XD])
        r0, r1 = _predict_field(hs, sc, R, m, cd, sd)
    if ok:
        rscale = 1.0
        if hc[D_SETTLE_S] > 0.0 and hs[J_SINCE] < 20.0 * hc[D_SETTLE_S]:
            rscale += 9.0 * math.exp(-hs[J_SINCE] / hc[D_SETTLE_S])
        d2, ok = _update(hs, hc, sc, b, dt, rscale)
        if hs[J_HOME] != 0.0 and hc[D_RECOVER] != 0.0 and _recover(hs, hc, R, u, r0, r1, b, dt, turned, not ok):
            ok = True
    else:
        _clear_gate(hs)
    if ok:
        _used(hs, hc, R, u, up, dt)
        return USED
    return _disturbed(hs, hc, sc, R, m, u, b, dt, cd, sd)


@njit(**_NB)
def _turned(hs, q):
    """The angle the sensor turned since the previous sample (rad); q kept for the next."""
    dot = abs(q[0] * hs[J_QPREV] + q[1] * hs[J_QPREV + 1] + q[2] * hs[J_QPREV + 2] + q[3] * hs[J_QPREV + 3])
    turned = 2.0 * math.sqrt(max(1.0 - dot * dot, 0.0))  # 2 sin(angle / 2): the angle, for the small turns of one step
    hs[J_SCR + _S_TURN] = turned
    for i in range(4):
        hs[J_QPREV + i] = q[i]
    return turned


@njit(**_NB)
def _predict_field(hs, sc, R, m, cd, sd):
    """Into the scratch: the predicted field R^T Rz(-delta) m_ref + h, its derivative by delta,
    u = m - h and the innovation. Returns (r0, r1): Rz(-delta) m_ref's horizontal part."""
    mr0, mr1, mr2 = hs[J_MREF], hs[J_MREF + 1], hs[J_MREF + 2]
    r0 = cd * mr0 + sd * mr1
    r1 = -sd * mr0 + cd * mr1
    d0, d1 = r1, -r0   # d/d(delta) of (r0, r1)
    for i in range(3):
        h = hs[J_X + XH + i]
        sc[_S_PRED + i] = R[0, i] * r0 + R[1, i] * r1 + R[2, i] * mr2 + h
        sc[_S_DMDD + i] = R[0, i] * d0 + R[1, i] * d1
        sc[_S_U + i] = m[i] - h
        sc[_S_NU + i] = m[i] - sc[_S_PRED + i]
    return r0, r1


@njit(**_NB)
def _fits_reference(hs, hc, u, up, b):
    """Whether u = m - h has the reference's size and dip (within NORM_TOL and DIP_TOL)."""
    mr0, mr1, mr2 = hs[J_MREF], hs[J_MREF + 1], hs[J_MREF + 2]
    un = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    dip = math.atan2(-up, math.sqrt(max(un * un - up * up, 0.0)))
    dip_ref = math.atan2(-mr2, math.hypot(mr0, mr1))
    return abs(un / b - 1.0) <= hc[D_NORM_TOL] and abs(dip - dip_ref) <= hc[D_DIP_TOL]


@njit(**_NB)
def _used(hs, hc, R, u, up, dt):
    """Bookkeeping after a sample was used, and the reference's sizes learnt from it (never its
    direction)."""
    if hs[J_DIST_T] >= SETTLE_MIN_S:
        hs[J_SINCE] = 0.0
    hs[J_SINCE] += dt
    hs[J_DIST_T] = 0.0
    hs[J_ROLLED] = 0.0
    hs[J_CONF_T] += dt
    if hs[J_RH_N] != 0.0:
        _clear_rehome(hs)
    _remember(hs, dt)
    if hs[J_WIN_N] != 0.0 or hs[J_WIN_ROT] != 0.0:
        _clear_window(hs)
    tau = hc[D_REF_TAU_S]
    if tau <= 0.0:
        return
    mr0, mr1, mr2 = hs[J_MREF], hs[J_MREF + 1], hs[J_MREF + 2]
    e0 = R[0, 0] * u[0] + R[0, 1] * u[1] + R[0, 2] * u[2]   # the horizontal part's size does not
    e1 = R[1, 0] * u[0] + R[1, 1] * u[1] + R[1, 2] * u[2]   # depend on delta
    k = dt / (tau + dt)
    bh = math.hypot(mr0, mr1)
    bh_new = bh + k * (math.hypot(e0, e1) - bh)
    hs[J_MREF] = mr0 * bh_new / bh
    hs[J_MREF + 1] = mr1 * bh_new / bh
    hs[J_MREF + 2] = mr2 + k * (up - mr2)


@njit(**_NB)
def _remember(hs, dt):
    """Keep delta in the history every HIST_STEP_S."""
    hs[J_HIST_T] += dt
    if hs[J_HIST_T] < HIST_STEP_S and hs[J_HIST_N] > 0.0:
        return
    hs[J_HIST_T] = 0.0
    i = (int(hs[J_HIST_I]) + 1) % 16
    hs[J_HIST + i] = hs[J_X + XD]
    hs[J_HIST_I] = i
    hs[J_HIST_N] = min(hs[J_HIST_N] + 1.0, 16.0)


@njit(**_NB)
def _roll_back(hs, hc):
    """delta as it was ROLLBACK_S before the disturbance was detected (as far back as the history goes)."""
    n = int(hs[J_HIST_N])
    if n == 0:
        return
    back = min(int(round(hc[D_ROLLBACK_S] / HIST_STEP_S)), n - 1)
    hs[J_X + XD] = hs[J_HIST + (int(hs[J_HIST_I]) - back) % 16]


@njit(**_NB)
def _clear_gate(hs):
    hs[J_GATE_T] = 0.0
    hs[J_GATE_ROT] = 0.0
    hs[J_OFF] = 0.0
    hs[J_OFF + 1] = 0.0
    hs[J_GATE_N] = 0.0
    hs[J_GATE_F] = 0.0


@njit(**_NB)
def _recover(hs, hc, R, u, r0, r1, b, dt, turned, failed):
    """Watch the samples whose size and dip fit the reference (home only): if over a window of
    cand_s a quarter or more of them fail the innovation gate with the same heading discrepancy while the
    sensor turns cand_turn, the heading drifted while the gyroscope carried it alone (a
    disturbance that only turns the field would not give the same discrepancy at every
    orientation): delta takes the window's mean discrepancy over. Returns True when it did."""
    if hs[J_GATE_N] == 0.0 and not failed:
        return False  # a window begins with a sample that fails the gate
    e0 = R[0, 0] * u[0] + R[0, 1] * u[1] + R[0, 2] * u[2]
    e1 = R[1, 0] * u[0] + R[1, 1] * u[1] + R[1, 2] * u[2]
    off = math.atan2(r0 * e1 - r1 * e0, r0 * e0 + r1 * e1)  # measured minus predicted heading
    if hs[J_GATE_N] == 0.0:
        hs[J_GATE_D0] = hs[J_X + XD]
    off = off - (hs[J_X + XD] - hs[J_GATE_D0])   # as if delta had stayed at GATE_D0 (updates go on)
    hs[J_GATE_T] += dt
    hs[J_GATE_ROT] += turned
    hs[J_OFF] += off
    hs[J_OFF + 1] += off * off
    hs[J_GATE_N] += 1.0
    if failed:
        hs[J_GATE_F] += 1.0
    if hs[J_GATE_T] < hc[D_CAND_S]:
        return False
    n = hs[J_GATE_N]
    mu = hs[J_OFF] / n
    std = math.sqrt(max(hs[J_OFF + 1] / n - mu * mu, 0.0))
    bh2 = max(hs[J_MREF] ** 2 + hs[J_MREF + 1] ** 2, 1e-300)
    tol = hc[D_CAND_STD_REL] * b / math.sqrt(bh2)
    jump = hs[J_GATE_F] >= 0.25 * n and hs[J_GATE_ROT] >= hc[D_CAND_ROT] and std <= tol
    _clear_gate(hs)
    if not jump:
        return False
    # the field's direction is turned by +mu from the one predicted with GATE_D0: delta = GATE_D0 - mu
    hs[J_X + XD] = hs[J_GATE_D0] - mu
    P = hs[J_P:J_P + NX * NX].reshape((NX, NX))
    for j in range(NX):
        P[XD, j] = 0.0
        P[j, XD] = 0.0
    P[XD, XD] = max(std * std, (hc[D_SIGMA_REL] * b) ** 2 / (n * bh2))
    return True


@njit(**_NB)
def _clear_rehome(hs):
    for i in range(3):
        hs[J_RH_SUM + i] = 0.0
        hs[J_RH_SQ + i] = 0.0
    hs[J_RH_N] = hs[J_RH_T] = hs[J_RH_ROT] = 0.0


@njit(**_NB)
def _rehome(hs, hc, e, b, dt):
    """A field e (in the current navigation frame) that has held steady through turns for
    three times as long as the reference was ever confirmed, and at least REHOME_MIN_S: the reference
    itself was the disturbance (the filter started near a magnet or steel). It becomes the
    reference, and its horizontal part north. Returns True then."""
    for i in range(3):
        hs[J_RH_SUM + i] += e[i]
        hs[J_RH_SQ + i] += e[i] * e[i]
    hs[J_RH_N] += 1.0
    hs[J_RH_T] += dt
    hs[J_RH_ROT] += hs[J_SCR + _S_TURN]
    if hs[J_RH_T] < max(REHOME_MIN_S, REHOME_FACTOR * hs[J_CONF_T]) or hs[J_RH_ROT] < 2.0 * math.pi:
        return False
    n = hs[J_RH_N]
    mu = (hs[J_RH_SUM] / n, hs[J_RH_SUM + 1] / n, hs[J_RH_SUM + 2] / n)
    worst = _window_std(hs, J_RH_SUM, J_RH_SQ, n)
    if worst > hc[D_CAND_STD_REL] * b:
        _clear_rehome(hs)   # not steady: start again
        return False
    if not (math.hypot(mu[0], mu[1]) > 1e-9):
        _clear_rehome(hs)
        return False
    bh = _adopt(hs, mu[0], mu[1], mu[2], hs[J_X + XD])
    for j in range(NX):  # delta starts again from the window's field: no correlation with the rest
        hs[J_P + XD * NX + j] = 0.0
        hs[J_P + j * NX + XD] = 0.0
    hs[J_P + XD * (NX + 1)] = (worst / bh) ** 2 + (hc[D_SIGMA_REL] * b / bh) ** 2 / n
    hs[J_CONF_T] = hs[J_RH_T]
    hs[J_DIST_T] = 0.0
    _clear_rehome(hs)
    _clear_window(hs)
    _clear_gate(hs)
    return True


@njit(**_NB)
def _disturbed(hs, hc, sc, R, m, u, b, dt, cd, sd):
    """A rejected sample: collect the candidates, and take one over when it holds."""
    hs[J_DIST_T] += dt
    hs[J_SINCE] += dt
    if hc[D_ROLLBACK_S] > 0.0 and hs[J_ROLLED] == 0.0 and hs[J_DIST_T] >= ROLLBACK_AFTER_S:
        _roll_back(hs, hc)
        hs[J_ROLLED] = 1.0
    hs[J_WIN_T] += dt
    hs[J_WIN_N] += 1.0
    for i in range(3):
        hcand = m[i] - (sc[_S_PRED + i] - hs[J_X + XH + i])  # m - R^T Rz(-delta) m_ref
        hs[J_HSUM + i] += hcand
        hs[J_HSQ + i] += hcand * hcand
    e0 = R[0, 0] * u[0] + R[0, 1] * u[1] + R[0, 2] * u[2]
    e1 = R[1, 0] * u[0] + R[1, 1] * u[1] + R[1, 2] * u[2]
    e = (cd * e0 - sd * e1, sd * e0 + cd * e1, R[2, 0] * u[0] + R[2, 1] * u[1] + R[2, 2] * u[2])
    for i in range(3):
        hs[J_ESUM + i] += e[i]
        hs[J_ESQ + i] += e[i] * e[i]
    if hc[D_REHOME] != 0.0 and _rehome(hs, hc, e, b, dt):
        return NEW_FIELD
    if hs[J_WIN_T] < hc[D_CAND_S]:
        return DISTURBED
    n = hs[J_WIN_N]
    tol = hc[D_CAND_STD_REL] * b
    flag = DISTURBED
    P = hs[J_P:J_P + NX * NX].reshape((NX, NX))
    std_body = _window_std(hs, J_HSUM, J_HSQ, n)
    std_room = _window_std(hs, J_ESUM, J_ESQ, n)
    if (hc[D_CAND_ROT] > 0.0 and hs[J_WIN_ROT] >= hc[D_CAND_ROT] and std_body <= tol
            and std_body <= 0.5 * std_room):
        # a new hard-iron offset: the rest of the field turns with the sensor as the reference
        # does, and far more steadily than a disturbance fixed in the room would
        for i in range(3):
            mu = hs[J_HSUM + i] / n
            hs[J_X + XH + i] = mu
            var = max(hs[J_HSQ + i] / n - mu * mu, 0.0)
            for j in range(NX):
                P[XH + i, j] = 0.0
                P[j, XH + i] = 0.0
            P[XH + i, XH + i] = var + P[XD, XD] * b * b
        flag = HARD_IRON
    elif hc[D_NEW_FIELD_S] > 0.0 and hs[J_DIST_T] >= hc[D_NEW_FIELD_S] and std_room <= tol:
        # a new local field that stays put in the navigation frame: it becomes the reference
        for i in range(3):
            hs[J_MREF + i] = hs[J_ESUM + i] / n
        hs[J_HOME] = 0.0
        flag = NEW_FIELD
    if flag != DISTURBED:
        hs[J_DIST_T] = 0.0
    _clear_window(hs)
    return flag


@njit(**_NB)
def _absolute(hs, q, decl):
    """Rz(delta - decl) q as a tuple (w, x, y, z), w >= 0: the absolute orientation (z up, y
    true north with decl)."""
    a = 0.5 * (hs[J_X + XD] - decl)
    cw, sz = math.cos(a), math.sin(a)
    w = cw * q[0] - sz * q[3]
    sign = -1.0 if w < 0.0 else 1.0
    return (sign * w, sign * (cw * q[1] - sz * q[2]), sign * (cw * q[2] + sz * q[1]), sign * (cw * q[3] + sz * q[0]))


@njit(**_NB)
def absolute(hs, q, decl, out_q):
    """out_q = Rz(delta - decl) q (see :func:`_absolute`)."""
    r = _absolute(hs, q, decl)
    for i in range(4):
        out_q[i] = r[i]


@njit(**_NB)
def run_batch(hs, hc, q, mag, h, decl, out_q, out_delta, out_std, out_flag):
    """Every sample through :func:`step`; writes the absolute quaternion, delta, its std and the
    flag. (Rows are handed on as tuples: a view per row would cost more than the step's maths.)"""
    for k in range(q.shape[0]):
        qk = (q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        out_flag[k] = step(hs, hc, qk, (mag[k, 0], mag[k, 1], mag[k, 2]), h[k])
        r = _absolute(hs, qk, decl)
        for i in range(4):
            out_q[k, i] = r[i]
        out_delta[k] = hs[J_X + XD]
        out_std[k] = math.sqrt(max(hs[J_P], 0.0))  # P[XD, XD]


@njit(**_NB)
def stream_update(buf, hs, hc, hq, g, a, m, h):
    """One streaming step of both filters: the DCM filter on ``buf`` (state then configuration,
    as :func:`dcmimu._kernels.dcm.stream_update`), then the heading filter on its orientation
    (``hq`` receives q_rel). Returns (DCM status or a negative error, magnetometer flag).
    The heading step is given the period the DCM filter integrated (:func:`period_taken`)."""
    pend = buf[I_PEND]
    rc = _dcm.stream_update(buf, g, a, h)
    if rc < 0 or m.shape[0] != 3:
        return (rc if rc < 0 else -1), NO_MAG
    _dcm.quat_from_state(buf[I_C], buf[I_C + 1], buf[I_C + 2], buf[I_CY], buf[I_SY], hq)
    if hq[0] < 0.0:
        for i in range(4):
            hq[i] = -hq[i]
    return rc, step(hs, hc, hq, m, period_taken(h, pend, rc))


@njit(**_NB)
def period_taken(h, pend, rc):
    """The period to give the heading step of a sample of period ``h`` that the DCM filter
    took with status ``rc``, ``pend`` the time its skipped gyroscope samples had carried
    over before it: h + pend when it was taken, so that a run of skipped samples longer
    than GAP_S, which the relative yaw was not turned across, is a gap here as well; h
    when it was skipped (its own magnetometer sample is still used)."""
    return h if rc == _dcm.STATUS_SKIPPED else h + pend


@njit(**_NB)
def periods_taken(h, status, pend, out):
    """:func:`period_taken` of every row of a run with periods ``h`` and DCM statuses
    ``status``, ``pend`` carried over before the first row, into ``out``."""
    for k in range(h.shape[0]):
        out[k] = period_taken(h[k], pend, status[k])
        pend = pend + h[k] if status[k] == _dcm.STATUS_SKIPPED else 0.0
