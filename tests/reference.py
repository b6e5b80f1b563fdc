"""A plain, matrix-form implementation of docs/equations.md §1–5, written independently of the kernel.

Slow on purpose: numpy matrices exactly as the equations read (unnormalised measurement
z = g0 c + v, H = [g0 I 0], Joseph form, projection J, yaw from sin/cos of the previous
yaw). The tests compare the compiled filter with it.
"""

import numpy as np


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def reference_filter(gyr, acc, dt, g0=9.8189, q_dcm2=0.1**2, q_bias2=0.0001**2, r_acc2=0.5**2,
                     r_a2=10.0**2, p_dcm2=1.0, p_bias2=0.1**2, x0=(0, 0, 1, 0, 0, 0), init_accel=True):
    n = len(gyr)
    x = np.array(x0, dtype=float)
    if init_accel:
        x[:3] = acc[0] / np.linalg.norm(acc[0])
    P = np.diag([p_dcm2] * 3 + [p_bias2] * 3)
    H = np.hstack([g0 * np.eye(3), np.zeros((3, 3))])
    yaw = 0.0
    out = dict(x=np.zeros((n, 6)), roll=np.zeros(n), pitch=np.zeros(n), yaw=np.zeros(n), P=np.zeros((n, 6, 6)))
    for k in range(n):
        h = dt[k]
        c_prev = x[:3].copy()
        w = gyr[k] - x[3:]
        # prediction
        c = x[:3]
        F = np.eye(6)
        F[:3, :3] += -h * skew(w)
        F[:3, 3:] += -h * skew(c)
        x = np.concatenate([c + h * np.cross(c, w), x[3:]])
        Q = h**2 * np.diag([q_dcm2] * 3 + [q_bias2] * 3)
        P = F @ P @ F.T + Q
        # update
        z = acc[k]
        a = z - g0 * x[:3]
        R = (r_acc2 + r_a2 * np.linalg.norm(a)) * np.eye(3)
        y = z - H @ x
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ y
        IKH = np.eye(6) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        # projection
        c = x[:3]
        L = np.linalg.norm(c)
        J = np.eye(6)
        J[:3, :3] = (L**2 * np.eye(3) - np.outer(c, c)) / L**3
        P = J @ P @ J.T
        P = 0.5 * (P + P.T)
        x[:3] = c / L
        # published yaw: previous yaw and previous c, this step's a-posteriori bias
        c1, c2, c3 = c_prev
        d = np.sqrt(c2**2 + c3**2)
        s, co = np.sin(yaw), np.cos(yaw)
        R11 = co * d
        R12 = -(c3 * s + c1 * c2 * co) / d
        R13 = (c2 * s - c1 * c3 * co) / d
        R21 = s * d
        R22 = (c3 * co - c1 * c2 * s) / d
        R23 = -(c2 * co + c1 * c3 * s) / d
        wp = gyr[k] - x[3:]
        R11 += h * (wp[2] * R12 - wp[1] * R13)
        R21 += h * (wp[2] * R22 - wp[1] * R23)
        yaw = np.arctan2(R21, R11)
        out["x"][k] = x
        out["roll"][k] = np.arctan2(x[1], x[2])
        out["pitch"][k] = np.arcsin(-x[0])
        out["yaw"][k] = yaw
        out["P"][k] = P
    return out
