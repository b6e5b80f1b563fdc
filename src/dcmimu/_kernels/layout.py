"""The kernel's state and configuration vectors, declared once as named slots.

The compiled step keeps everything in two float64 arrays: the state ``st`` and the
configuration ``cfg``. This module is their only declaration. From it come

- the index constants (``I_<SLOT>`` into ``st``, ``C_<SLOT>`` into ``cfg``) that the kernels,
  :mod:`dcmimu.filter` and the tests use; numba reads module-level integers as compile-time
  constants, so a name costs nothing;
- :func:`pack`, which fills ``cfg`` from a :class:`dcmimu.Params`;
- :func:`describe`, the layout as a Markdown table (``docs/layout.md``).

Nothing here imports the rest of the package. numba's on-disk cache does not notice a change
to this file alone: after editing it, delete the ``__pycache__`` folders of ``_kernels``.
"""

from __future__ import annotations

import math

# ---- the state vector: (slot, length, meaning)
STATE = (
    # the filter's states x = (c, b, k): c, b and k are adjacent so that x is one block
    ("C", 3, "c, the DCM vector: gravity direction in the sensor frame (unit)"),
    ("B", 3, "b, gyroscope bias, rad/s"),
    ("K", 3, "k, gyroscope scale errors (9-state filter): the rate is w = (1 - k)(g - b)"),
    ("P", 45, "covariance of x, upper triangle row by row: 21 values (6 states) or 45 (9 states, "
              "once NINE is 1)"),
    ("NINE", 1, "1 once P holds the 9-state covariance (built from the 6-state one at the first step)"),
    # relative yaw
    ("CY", 1, "cos(yaw)"),
    ("SY", 1, "sin(yaw)"),
    ("ROW", 3, "first row of the rotation matrix, sensor frame (yaw method \"row\")"),
    # bookkeeping
    ("ACC", 3, "non-gravitational acceleration a = z - g0 c, m/s^2; NaN without an update"),
    ("PEND", 1, "time carried over from skipped gyroscope samples, s"),
    ("SKIP", 1, "number of skipped gyroscope samples"),
    ("GLAST", 3, "the last gyroscope sample the filter took, rad/s (for gyr_jump)"),
    ("JUMPED", 1, "1 while the sample before was skipped as a jump (gyr_jump): the next is taken"),
    ("NSTEP", 1, "number of steps taken"),
    ("INIT", 1, "1 once c has been taken from the accelerometer"),
    ("P0C", 1, "the initial variance of c (p_dcm2_init), kept for a restart"),
    ("P0B", 1, "the initial variance of the bias (p_bias2_init), kept for a restart"),
    ("LPINIT", 1, "1 once the low-passes have been initialised"),
    ("HLAST", 1, "cache: the sample period the gains below were computed for, s"),
    ("KLP", 1, "cache: gain 1 - exp(-h / tau) of the carried accelerometer low-pass"),
    ("KREST", 1, "cache: gain of the rest-detection low-passes"),
    ("KDEV", 1, "cache: gain of the low-pass of the squared deviations (a fifth of the time constant)"),
    ("KGSLOW", 1, "cache: gain of the slow gyroscope low-pass GSLOW (four times the time constant)"),
    ("KNORM", 1, "cache: gain of the low-pass of the specific-force excess (DNORM)"),
    ("KINS", 1, "cache: gain of each stage of the low-pass of the innovation (INS, INS2)"),
    ("KINV", 1, "cache: gain of its mean and variance (INM, INV)"),
    ("KNOISE", 1, "cache: gain per sample of the low-pass of the direction's noise (UNOISE), over bias_hold.follow_s"),
    # the accelerometer low-pass carried along by the gyroscope
    ("M", 3, "m, the carried accelerometer low-pass, m/s^2"),
    ("W", 1, "weight of data in m: 1 - exp(-t / tau) after t seconds"),
    ("WSTART", 1, "the weight W of start.window_s seconds of data, 1 - exp(-window_s / tau); 0 = no start window"),
    ("WEXT", 1, "the weight W of start.extend_s seconds of data (0 = no extension, or the extension over)"),
    ("SLP", 9, "S = dm/db, how m depends on the bias estimate (3x3 row-major)"),
    ("SK", 9, "S_k = dm/dk, how m depends on the scale errors (3x3 row-major)"),
    # sustained acceleration: how much the specific force exceeds gravity, low-passed
    ("DNORM", 1, "low-passed |z| - g0 of the measurement the update uses, m/s^2"),
    # does the accelerometer follow gravity? (the bias hold)
    ("APREV", 3, "the accelerometer direction (unit) at the start of the current window; zero before the first sample"),
    ("ACAR", 3, "that direction turned by the gyroscope since the window began"),
    ("FOLT", 1, "time since the window began, s"),
    ("ULAST", 3, "with bias_hold.noise_z: the accelerometer direction (unit) of the previous sample"),
    ("ELAST", 3, "with bias_hold.noise_z: the previous step's residual u - A u_prev"),
    ("UNOISE", 1, "with bias_hold.noise_z: the direction's noise variance per axis, from its second differences"),
    ("CMEAN", 3, "with bias_hold.noise_z: c low-passed over bias_hold.follow_s (weight-normalised by CW)"),
    ("CVAR", 1, "with bias_hold.noise_z: |c - CMEAN|^2 low-passed alike, the spread of the tilt (a gap's bound)"),
    ("CW", 1, "weight of the data in CMEAN and CVAR"),
    ("KAPK", 1, "k / (2 - k) of the latest window's gain k: the variance of the low-passed statistics per window's"),
    ("KAPT", 1, "length of the latest window, s"),
    ("TILT2", 1, "D: low-passed squared rate at which the gyroscope turns the accelerometer direction "
                 "(per window), (rad/s)^2"),
    ("FOLW", 1, "weight of the data in TILT2 and KAPN: 1 - exp(-t / follow_s) after t seconds of windows"),
    # the innovation while the accelerometer does not follow gravity (slow_innovation)
    ("INS", 3, "the innovation z/g0 - c, low-passed over slow_innovation.smooth_s"),
    ("INS2", 3, "INS low-passed again over slow_innovation.smooth_s (a second-order low-pass of the innovation)"),
    ("INM", 3, "the mean of INS2 over slow_innovation.tau_s"),
    ("INV", 1, "the variance of INS2 about that mean (low-passed |INS2 - INM|^2)"),
    ("INW", 1, "weight of the data in INM and INV"),
    ("HOLDF", 1, "the hold fraction f applied in the latest step, 0 = none (the smoother holds alike)"),
    ("KAPN", 1, "N: low-passed product of that predicted rate and the measured one, (rad/s)^2"),
    # rest detection
    ("GLP", 3, "low-passed gyroscope, rad/s"),
    ("ALP", 3, "low-passed accelerometer, m/s^2"),
    ("DEV", 2, "low-passed squared deviations of gyroscope and accelerometer from GLP and ALP"),
    ("RW", 1, "weight of the data in GLP and ALP (until it nears 1 they are the mean of the samples so far)"),
    ("GSLOW", 3, "the gyroscope low-passed four times slower than GLP (weight-normalised), rad/s"),
    ("RWSLOW", 1, "weight of the data in GSLOW"),
    ("AREF", 3, "ALP when the current still period began (a still start: once it has settled, 1 lowpass_s after it "
               "began with rest.start_tilt, else 3), m/s^2"),
    ("TILT", 1, "the tilt rate a still start's accelerometer drift shows (rest.start_tilt), rad/s; 0 = none"),
    ("TREF", 1, "the still time at which the drift test's reference AREF was last set, s"),
    ("ASNAP", 3, "ALP at the last of the snapshots taken every rest.lowpass_s of a still start, m/s^2"),
    ("TSNAP", 1, "the still time of that snapshot, s"),
    ("TILTR", 1, "the tilt rate between the last two snapshots, rad/s (a tilt is steady, a translation is not)"),
    ("REST_T", 1, "time still so far, s"),
    ("REST", 1, "1 when the latest step was at rest (zero-rate update applied)"),
    ("MOVED", 1, "1 once the sensor may have begun a turn: a sample not still by the gate or the drift test, "
                 "or by the deviations while GLP moved away from GSLOW (before: a still start, or only vibration)"),
    ("RESTDUR", 1, "time at rest since the rest began, s"),
    ("RESTSEEN", 1, "1 once a zero-rate update has measured the bias (the bias hold fades after it)"),
    # motion-bias memory
    ("BSTART", 3, "the bias when motion last resumed after rest (the rest bias), rad/s"),
    ("BVALID", 1, "1 once BSTART holds a rest bias"),
    ("DOFF", 3, "the offset of the bias learnt in the last long-enough motion from that rest bias"),
    ("DVALID", 1, "1 once DOFF has been learnt"),
    ("MOVE_T", 1, "time in motion since the last rest, s"),
    # the latest prediction, for the smoother (cfg RECORD = 1)
    ("REC", 69, "x- (N), upper triangle of P- (N(N+1)/2), A (9) and s (3), for N = 9 also u = g - b "
                "(3), of F = [[A, -[s]x, -[s]x diag(u)], [0, I, 0], [0, 0, I]]"),
    # scratch: written and read within one step
    ("PC", 3, "scratch: c after the previous step"),
    ("U", 3, "scratch: u = g - b, bias-corrected rate before the scale errors, rad/s"),
    ("WR", 3, "scratch: w = (1 - k) u, the rate the prediction turns with, rad/s"),
    ("A", 9, "scratch: transition matrix of c over the step (row-major)"),
    ("S", 3, "scratch: s of F, dc-/db = -[s]x"),
    ("Z", 3, "scratch: the accelerometer measurement of this step, m/s^2"),
    ("GAIN", 27, "scratch: Kalman gain (N x 3, row-major)"),
    ("PHT", 27, "scratch: P H^T (N x 3, row-major)"),
)

#: How a configuration slot is filled from a Params field: its value, its square, 1/0 for a
#: bool, or 1/0 for "equals this literal".
VALUE, SQUARE, FLAG = "value", "square", "flag"

# ---- the configuration vector: (slot, Params path or None for internal, how, meaning); a path is a
# plain field ("g0") or a field of an option group ("rest.gate"), see Params.flat
CONFIG = (
    ("G0", "g0", VALUE, "gravity, m/s^2"),
    ("Q_DCM2", "q_dcm2", VALUE, "DCM process noise"),
    ("Q_BIAS2", "q_bias2", VALUE, "bias process noise"),
    ("R_ACC2", "r_acc2", VALUE, "accelerometer variance, (m/s^2)^2 (times s with DENSITY)"),
    ("R_A2", "r_a2", VALUE, "gain of the adaptive accelerometer variance"),
    ("S_CLAMP", "s_clamp", VALUE, "lower bound on the diagonal of S, 0 = off"),
    ("P_INCREMENT", "p_increment", VALUE, "added to P's diagonal every step, 0 = off"),
    ("JOSEPH", "joseph", FLAG, "1 = Joseph-form update of the direct accelerometer update"),
    ("YAW_ROW", "yaw_method", "row", "1 = turn the first row of R (\"row\"), 0 = published yaw"),
    ("EXACT", "prediction", "exact", "1 = exact rotation in the prediction, 0 = first order (paper)"),
    ("DENSITY", "rate_independent", FLAG, "1 = Q = h q, R = r / h; 0 = Q = h^2 q, R per sample (paper)"),
    ("ACC_LP_S", "lowpass.tau_s", VALUE, "time constant of the carried accelerometer low-pass, s; 0 = off"),
    ("COUPLING", "lowpass.bias_coupling", FLAG, "1 = the low-pass coupled to the bias (S, H = [I, -S/g0])"),
    ("FILL_FOLLOW", "lowpass.fill_follow", FLAG, "1 = R / (W + (1 - W) o) while the low-pass fills, o the bias hold's "
                                                 "openness (0 = R / W)"),
    ("P_DCM2_ACCEL", "p_dcm2_accel_init", VALUE, "variance of c once taken from the accelerometer; 0 = keep"),
    ("GYR_JUMP", "gyr_jump", VALUE, "a gyroscope sample this far from the last one taken, rad/s, is skipped once "
                                    "(a glitch); 0 = off"),
    ("GAP_S", "gap_s", VALUE, "a step longer than this, s, is a gap: the tilt starts again, b and k kept; 0 = off"),
    ("Q_SCALE2", "q_scale2", VALUE, "rate-proportional DCM noise: Q_cc += q_scale2 |w|^2 (h or h^2)"),
    ("REST_GYR", "rest.gyr_thresh", VALUE, "rest detection: gyroscope deviation threshold, rad/s; 0 = off"),
    ("REST_ACC", "rest.acc_thresh", VALUE, "rest detection: accelerometer deviation threshold, m/s^2"),
    ("REST_MIN_S", "rest.min_s", VALUE, "rest detection: time still before rest, s"),
    ("REST_BIAS_R2", "rest.bias_r2", VALUE, "zero-rate measurement variance, (rad/s)^2 (times s)"),
    ("REST_LP_S", "rest.lowpass_s", VALUE, "rest detection low-pass time constant, s"),
    ("REST_GATE", "rest.gate", VALUE, "gate on |glp - b| in bias standard deviations; 0 = off"),
    ("REST_RATE_TOL", "rest.rate_tol", VALUE, "rate tolerated in the gate on top of the bias std, rad/s"),
    ("REST_GATE_BIAS_MAX", "rest.gate_bias_max", VALUE, "cap on the bias std in the gate, rad/s; 0 = none"),
    ("REST_ACC_DRIFT", "rest.acc_drift", VALUE, "largest drift of ALP over a still period, m/s^2; 0 = off"),
    ("REST_DRIFT_VIB", "rest.drift_per_vibration", VALUE, "added to REST_ACC_DRIFT per m/s^2 of the accelerometer's RMS "
                                                     "deviation from its low-pass (vibration)"),
    ("REST_DRIFT_NOISE", "rest.drift_noise", VALUE, "the low-pass's own noise allowed in the drift test, in standard "
                                                    "deviations of the difference of two low-pass values; 0 = none"),
    ("REST_ACC_R2", "rest.acc_r2", VALUE, "accelerometer variance at rest (raw sample); 0 = as in motion"),
    ("REST_QUIET", "rest.quiet_acc", VALUE, "the raw sample is used at rest only while the accelerometer's deviation "
                                            "stays under this, m/s^2"),
    ("REST_VERTICAL_S", "rest.vertical_s", VALUE, "still time before the zero-rate update measures the bias along c "
                                                  "(about the vertical), s; 0 = from the start of rest"),
    ("REST_QUIET_GYR2", "rest.quiet_gyr", SQUARE, "gyroscope deviation (squared, (rad/s)^2) below which the zero-rate "
                                                 "variance shrinks with it; 0 = off"),
    ("REST_QUIET_MIN", "rest.quiet_min", VALUE, "the least fraction of REST_BIAS_R2 a quiet rest gets"),
    ("REST_START_TILT", "rest.start_tilt", VALUE, "in a still start, a tilt below this rate (rad/s) weakens the "
                                                  "zero-rate update instead of ending the still period; 0 = off"),
    ("MOTION_BIAS_VAR", "motion_bias.std", SQUARE, "bias variance added when motion resumes, (rad/s)^2"),
    ("MEMORY_S", "motion_bias.memory_s", VALUE, "motion-bias memory: least motion before an offset is kept, s"),
    ("MEMORY_FOLLOW", "motion_bias.memory_follow", FLAG, "1 = the offset kept as far as the bias hold is open"),
    ("SCALE_P0", "gyr_scale.std", SQUARE, "prior variance of the scale errors; 0 = the 6-state filter"),
    ("Q_SCALE_K", "gyr_scale.q2", VALUE, "random walk of the scale errors"),
    ("R_STILL", "slow_turn.r_acc2", VALUE, "extra accelerometer variance while turning slowly; 0 = off"),
    ("R_STILL_RATE", "slow_turn.rate", VALUE, "rate at which that extra variance has halved, rad/s"),
    ("R_STILL_BIAS_STD", "slow_turn.bias_std", VALUE, "bias std at which it has halved again, rad/s; 0 = no fade"),
    ("HOLD", "bias_hold.fraction", VALUE, "fraction of the bias/scale correction taken back while the accelerometer "
                                 "does not follow gravity; 0 = off"),
    ("HOLD_TILT_RATE", "bias_hold.tilt_rate", VALUE, "rate of the accelerometer direction at which it counts as "
                                                "following gravity by half, rad/s"),
    ("HOLD_BIAS_STD", "bias_hold.bias_std", VALUE, "bias std at which the hold has faded by half, rad/s; 0 = no fade"),
    ("FOLLOW_S", "bias_hold.follow_s", VALUE, "time constant of the statistics N and D, s"),
    ("HOLD_OPEN", "bias_hold.open_above", VALUE, "follow weight from which the hold is open; full at "
                                                  "open_above - 0.4; 0 = the hold is 1 - w throughout"),
    ("HOLD_HORIZONTAL", "bias_hold.horizontal", VALUE, "the part of the hold applied to the bias components across c "
                                                      "(horizontal); 1 = as along c"),
    ("HOLD_NOISE_Z", "bias_hold.noise_z", VALUE, "kappa is taken this many standard errors below its estimate; "
                                                  "0 = the estimate"),
    ("HOLD_HZ_FADE", "bias_hold.horizontal_fade", FLAG, "1 = once a rest has measured the bias, the share across c "
                                                      "that the hold lets through fades as the hold does"),
    ("SUSTAINED_R_S", "sustained.r_s", VALUE, "accelerometer variance per (m/s^2)^2 of sustained horizontal "
                                                "acceleration, s; 0 = off"),
    ("SUSTAINED_TOL", "sustained.tol", VALUE, "specific-force excess the sensor's own errors explain, m/s^2"),
    ("SUSTAINED_TAU_S", "sustained.tau_s", VALUE, "time constant of the low-pass of the excess, s"),
    ("SLOWINN_R_S", "slow_innovation.r_s", VALUE, "accelerometer variance per unit of slow innovation variance "
                                                "while the accelerometer does not follow gravity, s; 0 = off"),
    ("SLOWINN_SMOOTH_S", "slow_innovation.smooth_s", VALUE, "time constant of each of the two stages of the low-pass of the innovation, s"),
    ("SLOWINN_TAU_S", "slow_innovation.tau_s", VALUE, "time constant of its mean and variance, s"),
    ("SLOWINN_HOLD", "slow_innovation.hold_std", SQUARE, "slow innovation variance at which the hold's fade "
                                                        "is undone by half; 0 = off"),
    ("START_S", "start.window_s", VALUE, "for this long (s of accelerometer data) c is the gyroscope-turned mean of the "
                                          "samples so far; 0 = off"),
    ("START_EXTEND_S", "start.extend_s", VALUE, "the window goes on up to this long while the mean's magnitude is off g0, s; "
                                                "0 = never"),
    ("START_NORM_TOL", "start.norm_tol", VALUE, "by more than this, m/s^2"),
    ("INIT_ACCEL", None, FLAG, "internal: 1 = take c from the first usable accelerometer sample"),
    ("RECORD", None, FLAG, "internal: 1 = record each prediction in REC (the smoother)"),
)


def _offsets(decl) -> tuple[dict[str, int], int]:
    off, n = {}, 0
    for row in decl:
        off[row[0]] = n
        n += row[1]
    return off, n


STATE_OFFSETS, ST_LEN = _offsets(STATE)
CONFIG_INDEX = {row[0]: k for k, row in enumerate(CONFIG)}
CFG_LEN = len(CONFIG)
#: Length of REC for the 9-state filter: x-, P- triangle, A, s and u (the 6-state record is shorter).
REC_LEN9 = 9 + 45 + 9 + 3 + 3

for _name, _off in STATE_OFFSETS.items():
    globals()["I_" + _name] = _off
for _name, _k in CONFIG_INDEX.items():
    globals()["C_" + _name] = _k

__all__ = (["ST_LEN", "CFG_LEN", "REC_LEN9", "tri"] + ["I_" + s for s in STATE_OFFSETS]
           + ["C_" + s for s in CONFIG_INDEX])


def tri(i: int, j: int, n: int) -> int:
    """Position of entry (i, j), i <= j, in the upper triangle of an n x n matrix, row by row."""
    return i * n - i * (i - 1) // 2 + (j - i)


def pack(values: dict) -> list[float]:
    """The configuration vector (internal slots 0), as a list of CFG_LEN floats, from the
    settings by path (``Params.flat()``)."""
    cfg = [0.0] * CFG_LEN
    for k, (slot, field, how, _doc) in enumerate(CONFIG):
        if field is None:
            continue
        v = values[field]
        if how == VALUE:
            cfg[k] = float(v)
        elif how == SQUARE:
            cfg[k] = float(v) ** 2
        elif how == FLAG:
            cfg[k] = 1.0 if v else 0.0
        else:
            cfg[k] = 1.0 if v == how else 0.0
        if not math.isfinite(cfg[k]):
            raise ValueError(f"configuration slot {slot} from Params {field} is not finite")
    return cfg


def describe() -> str:
    """The two layouts as Markdown (the text of docs/layout.md)."""
    lines = ["# Kernel layout", "",
             "Generated from `src/dcmimu/_kernels/layout.py` by `python -m dcmimu._kernels.layout`; "
             "a test checks that this file is current.", "",
             f"## State vector `st` ({ST_LEN} float64)", "", "| slot | index | length | meaning |",
             "|---|---|---|---|"]
    for name, size, doc in STATE:
        lines.append(f"| `I_{name}` | {STATE_OFFSETS[name]} | {size} | {doc} |")
    lines += ["", f"## Configuration vector `cfg` ({CFG_LEN} float64)", "",
              "| slot | index | from `Params` | meaning |", "|---|---|---|---|"]
    for k, (name, field, how, doc) in enumerate(CONFIG):
        src = "(internal)" if field is None else {VALUE: f"`{field}`", SQUARE: f"`{field}`²",
                                                 FLAG: f"`{field}` (1/0)"}.get(how, f"`{field} == \"{how}\"`")
        lines.append(f"| `C_{name}` | {k} | {src} | {doc} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(describe(), end="")
