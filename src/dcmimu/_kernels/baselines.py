"""Compiled Madgwick and Mahony IMU filters (gyroscope + accelerometer), as in docs/equations.md §1–5.

Quaternion q = (q0, q1, q2, q3), sensor → earth (z up), Hamilton product.
Non-finite gyroscope samples are skipped (time carried over), non-finite or zero
accelerometer samples mean gyroscope integration only.
"""

from __future__ import annotations

import math

from numba import njit

_NB = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_NB)
def _normalise(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@njit(**_NB)
def _gyro_sample(gyr, dt, k, pend):
    """Row k of the gyroscope and its period (with time carried from skipped rows), and the
    new carry; a non-finite row gives period 0 and adds its own period to the carry."""
    gx, gy, gz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
    if not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)):
        return gx, gy, gz, 0.0, pend + dt[k]
    return gx, gy, gz, dt[k] + pend, 0.0


@njit(**_NB)
def _unit_acc(acc, k):
    """Row k of the accelerometer scaled to unit length, and whether it was usable (finite, non-zero)."""
    ax, ay, az = acc[k, 0], acc[k, 1], acc[k, 2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if math.isfinite(na) and na > 0.0:
        return ax / na, ay / na, az / na, True
    return ax, ay, az, False


@njit(**_NB)
def madgwick_run(q, gyr, acc, dt, beta, out_q, status):
    """Madgwick's IMU filter over all rows; q (4,) is the running state."""
    pend = 0.0
    for k in range(gyr.shape[0]):
        gx, gy, gz, h, pend = _gyro_sample(gyr, dt, k, pend)
        if h == 0.0:  # not finite: skipped, its period carried to the next sample
            status[k] = 2
            out_q[k, :] = q
            continue
        q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
        # q_dot = 1/2 q (x) (0, w)
        d0 = 0.5 * (-q1 * gx - q2 * gy - q3 * gz)
        d1 = 0.5 * (q0 * gx + q2 * gz - q3 * gy)
        d2 = 0.5 * (q0 * gy - q1 * gz + q3 * gx)
        d3 = 0.5 * (q0 * gz + q1 * gy - q2 * gx)
        ax, ay, az, acc_ok = _unit_acc(acc, k)
        if acc_ok:
            f0 = 2.0 * (q1 * q3 - q0 * q2) - ax
            f1 = 2.0 * (q0 * q1 + q2 * q3) - ay
            f2 = 2.0 * (0.5 - q1 * q1 - q2 * q2) - az
            # s = J^T f
            s0 = -2.0 * q2 * f0 + 2.0 * q1 * f1
            s1 = 2.0 * q3 * f0 + 2.0 * q0 * f1 - 4.0 * q1 * f2
            s2 = -2.0 * q0 * f0 + 2.0 * q3 * f1 - 4.0 * q2 * f2
            s3 = 2.0 * q1 * f0 + 2.0 * q2 * f1
            ns = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
            if ns > 0.0:
                d0 -= beta * s0 / ns
                d1 -= beta * s1 / ns
                d2 -= beta * s2 / ns
                d3 -= beta * s3 / ns
            status[k] = 0
        else:
            status[k] = 1
        q[0] = q0 + h * d0
        q[1] = q1 + h * d1
        q[2] = q2 + h * d2
        q[3] = q3 + h * d3
        _normalise(q)
        out_q[k, :] = q


@njit(**_NB)
def mahony_run(q, b, gyr, acc, dt, kp, ki, out_q, out_b, status):
    """Mahony's explicit complementary filter (IMU) over all rows; q (4,), b (3,) running."""
    pend = 0.0
    for k in range(gyr.shape[0]):
        gx, gy, gz, h, pend = _gyro_sample(gyr, dt, k, pend)
        if h == 0.0:
            status[k] = 2
            out_q[k, :] = q
            out_b[k, :] = b
            continue
        q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
        ax, ay, az, acc_ok = _unit_acc(acc, k)
        if acc_ok:
            v0 = 2.0 * (q1 * q3 - q0 * q2)
            v1 = 2.0 * (q0 * q1 + q2 * q3)
            v2 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
            e0 = ay * v2 - az * v1
            e1 = az * v0 - ax * v2
            e2 = ax * v1 - ay * v0
            if ki > 0.0:
                b[0] += ki * e0 * h
                b[1] += ki * e1 * h
                b[2] += ki * e2 * h
            gx += kp * e0
            gy += kp * e1
            gz += kp * e2
            status[k] = 0
        else:
            status[k] = 1
        gx += b[0]
        gy += b[1]
        gz += b[2]
        q[0] = q0 + 0.5 * h * (-q1 * gx - q2 * gy - q3 * gz)
        q[1] = q1 + 0.5 * h * (q0 * gx + q2 * gz - q3 * gy)
        q[2] = q2 + 0.5 * h * (q0 * gy - q1 * gz + q3 * gx)
        q[3] = q3 + 0.5 * h * (q0 * gz + q1 * gy - q2 * gx)
        _normalise(q)
        out_q[k, :] = q
        out_b[k, :] = b
