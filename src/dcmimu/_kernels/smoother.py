"""Fixed-interval Rauch–Tung–Striebel smoother over the DCM-IMU EKF (numba).

The forward pass is :func:`dcm.step` itself, asked to record each prediction (x⁻, P⁻ and the
Jacobian F = [[A, −[s]×], [0, I]], or with the scale-error states
F = [[A, −[s]×, −[s]× diag(u)], [0, I, 0], [0, 0, I]]). The backward pass is the standard RTS recursion

    C_k   = P⁺_k F_{k+1}ᵀ (P⁻_{k+1})⁻¹
    xˢ_k  = x⁺_k + C_k (xˢ_{k+1} − x⁻_{k+1})
    Pˢ_k  = P⁺_k + C_k (Pˢ_{k+1} − P⁻_{k+1}) C_kᵀ

after which c is normalised again. Yaw is then integrated forward once more from the
smoothed bias, with the first row of R turned exactly and re-orthogonalised against the
smoothed c (the "row" method), because the published yaw has no state to smooth.
Where the forward filter held the bias (its bias hold), the smoothed correction of the bias is
held alike (:func:`_hold`), so that the backward pass does not learn from the future what the
forward pass refused to learn from the past.
The recursion solves with P⁻_{k+1} through its Cholesky factor (the pseudo-inverse where it is
singular). :func:`fuse` is the two-filter stage's last step (``estimate(..., smooth=True)``;
the passes themselves are the filter's own batch loop): two unit vectors combined per sample
by their covariances.
Memory: 67 float64 per sample for the forward records (148 with the scale-error states).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dcmimu._kernels import dcm as _k

_NB = dict(cache=True, nogil=True, error_model="numpy")

STATUS_SKIPPED = _k.STATUS_SKIPPED


@njit(**_NB)
def _full(tri, M):
    """Expand an upper triangle (row by row) into the symmetric M."""
    n = 0
    N = M.shape[0]
    for i in range(N):
        for j in range(i, N):
            M[i, j] = tri[n]
            M[j, i] = tri[n]
            n += 1


def record_shapes(cfg) -> tuple[int, int, int]:
    """(states N, covariance triangle N(N+1)/2, F record length) of the filter that cfg runs."""
    N = 9 if cfg[_k.C_SCALE_P0] > 0.0 else 6
    return N, N * (N + 1) // 2, 9 + 3 + (3 if N == 9 else 0)  # F record: A, s (and u)


@njit(**_NB)
def forward(st, cfg, gyr, acc, dt, xm, Pm, Fr, xp, Pp, hf, status):
    """Run the filter and keep x⁻ (n,N), P⁻ (n,T), F records (n,12 or 15), x⁺ (n,N), P⁺ (n,T)
    and the bias hold's fraction of each step (n,).

    N = 6 states (T = 21), or 9 with the scale-error states (T = 45); see record_shapes.
    """
    n = gyr.shape[0]
    N = xm.shape[1]
    T = Pm.shape[1]
    R = _k.I_REC
    for k in range(n):
        status[k] = _k.step(st, cfg, gyr[k, 0], gyr[k, 1], gyr[k, 2], acc[k, 0], acc[k, 1], acc[k, 2], dt[k])
        for i in range(N):
            xm[k, i] = st[R + i]
        for i in range(N):
            xp[k, i] = st[_k.I_C + i]
        for i in range(T):
            Pm[k, i] = st[R + N + i]
        for i in range(Fr.shape[1]):
            Fr[k, i] = st[R + N + T + i]
        for i in range(T):
            Pp[k, i] = st[_k.I_P + i]
        hf[k] = st[_k.I_HOLDF]


@njit(**_NB)
def backward(xm, Pm, Fr, xp, Pp, hf, hz, status, xs, Ps_diag, Ps_out):
    """RTS recursion; writes xˢ (n,N), the diagonal of Pˢ (n,N) and, if Ps_out has n rows, Pˢ.
    Where the forward filter held the bias (fraction hf[k], the components across c at hz of
    it), the smoothed correction of the bias and scale states is held alike (:func:`_hold`)."""
    n = xm.shape[0]
    N = xm.shape[1]
    want = Ps_out.shape[0] > 0
    Ps = np.empty((N, N))
    Pk = np.empty((N, N))
    Pn = np.empty((N, N))
    F = np.eye(N)
    FP = np.empty((N, N))
    CT = np.empty((N, N))
    C = np.empty((N, N))
    Lc = np.empty((N, N))
    D = np.empty((N, N))
    T1 = np.empty((N, N))
    T2 = np.empty((N, N))
    d = np.empty(N)
    x = np.empty(N)
    _full(Pp[n - 1], Ps)
    for i in range(N):
        xs[n - 1, i] = xp[n - 1, i]
        Ps_diag[n - 1, i] = Ps[i, i]
    if want:
        Ps_out[n - 1] = Ps
    for k in range(n - 2, -1, -1):
        if status[k + 1] == STATUS_SKIPPED:
            # step k+1 changed nothing: its smoothed state is that of k
            for i in range(N):
                xs[k, i] = xs[k + 1, i]
                Ps_diag[k, i] = Ps[i, i]
            if want:
                Ps_out[k] = Ps
            continue
        _full(Pp[k], Pk)
        _full(Pm[k + 1], Pn)
        f = Fr[k + 1]
        for i in range(3):
            for j in range(3):
                F[i, j] = f[3 * i + j]
        s0 = f[9]
        s1 = f[10]
        s2 = f[11]
        # F[0:3, 3:6] = B = -[s]x
        F[0, 3] = 0.0
        F[0, 4] = s2
        F[0, 5] = -s1
        F[1, 3] = -s2
        F[1, 4] = 0.0
        F[1, 5] = s0
        F[2, 3] = s1
        F[2, 4] = -s0
        F[2, 5] = 0.0
        if N == 9:  # F[0:3, 6:9] = B diag(u)
            for i in range(3):
                for j in range(3):
                    F[i, 6 + j] = F[i, 3 + j] * f[12 + j]
        # C = Pk F^T Pn^-1  <=>  C^T = Pn^-1 (F Pk)
        # F P⁺: F is the identity below its first three rows
        for i in range(3):
            for j in range(N):
                acc = 0.0
                for m in range(N):
                    acc += F[i, m] * Pk[m, j]
                FP[i, j] = acc
        for i in range(3, N):
            for j in range(N):
                FP[i, j] = Pk[i, j]
        if _chol_solve(Pn, FP, CT, Lc):
            for i in range(N):
                for j in range(N):
                    C[i, j] = CT[j, i]
        else:
            C[:, :] = np.ascontiguousarray(_solve(Pn, FP).T)
        for i in range(N):
            d[i] = xs[k + 1, i] - xm[k + 1, i]
        for i in range(N):
            acc = xp[k, i]
            for j in range(N):
                acc += C[i, j] * d[j]
            x[i] = acc
        L = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        for i in range(3):
            x[i] /= L
        if hf[k] > 0.0:
            _hold(x, xp[k], hf[k], hz)
        # Ps = Pk + C (Ps - Pn) C^T, symmetrised
        for i in range(N):
            for j in range(N):
                D[i, j] = Ps[i, j] - Pn[i, j]
        _matmul(C, D, T1)
        _matmul(T1, C.T, T2)
        for i in range(N):
            for j in range(i, N):
                v = Pk[i, j] + 0.5 * (T2[i, j] + T2[j, i])
                Ps[i, j] = v
                Ps[j, i] = v
        for i in range(N):
            xs[k, i] = x[i]
            Ps_diag[k, i] = Ps[i, i]
        if want:
            Ps_out[k] = Ps


@njit(**_NB)
def _hold(x, xf, f, hz):
    """Take back the fraction f of the smoothed correction x - xf of the bias (rows 3-5: along
    c in full, across it hz of that) and of the scale states (rows 6-8), as the forward step
    did: what the accelerometer says about the bias where it did not follow gravity is no more
    trusted from the future than from the past."""
    b0, b1, b2 = _k.held_bias(x[0], x[1], x[2], x[3] - xf[3], x[4] - xf[4], x[5] - xf[5], hz)
    x[3] -= f * b0
    x[4] -= f * b1
    x[5] -= f * b2
    for i in range(6, x.shape[0]):
        x[i] -= f * (x[i] - xf[i])


@njit(**_NB)
def _matmul(A, B, out):
    """out = A B (square, same size; B may be a transposed view)."""
    N = A.shape[0]
    for i in range(N):
        for j in range(N):
            acc = 0.0
            for m in range(N):
                acc += A[i, m] * B[m, j]
            out[i, j] = acc


@njit(**_NB)
def _chol_solve(A, B, X, L):
    """X = A^-1 B through the Cholesky factor L of the symmetric A; False (X untouched) when A
    is not positive definite."""
    N = A.shape[0]
    for j in range(N):
        s = A[j, j]
        for m in range(j):
            s -= L[j, m] * L[j, m]
        if not s > 0.0:
            return False
        ljj = math.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, N):
            t = A[i, j]
            for m in range(j):
                t -= L[i, m] * L[j, m]
            L[i, j] = t / ljj
    for col in range(B.shape[1]):
        for i in range(N):  # L y = b
            t = B[i, col]
            for m in range(i):
                t -= L[i, m] * X[m, col]
            X[i, col] = t / L[i, i]
        for i in range(N - 1, -1, -1):  # L^T x = y
            t = X[i, col]
            for m in range(i + 1, N):
                t -= L[m, i] * X[m, col]
            X[i, col] = t / L[i, i]
    return True


@njit(**_NB)
def _solve(A, B):
    """A^-1 B; for a singular A (a state with no uncertainty left) the least-squares
    solution through the pseudo-inverse, so the pass never stops."""
    try:
        return np.linalg.solve(A, B)
    except Exception:
        return np.linalg.pinv(A) @ B


@njit(**_NB)
def yaw_pass(xs, gyr, dt, status, out_cs):
    """Integrate yaw from the smoothed states (row method, exact rotation): its cosine and sine
    into ``out_cs`` (as :func:`dcmimu._kernels.dcm.run_batch` records them)."""
    n = xs.shape[0]
    st = np.zeros(_k.ST_LEN)
    st[_k.I_CY] = 1.0
    _k.set_dcm(st, xs[0, 0], xs[0, 1], xs[0, 2])
    pend = 0.0
    for k in range(n):
        c0 = xs[k, 0]
        c1 = xs[k, 1]
        c2 = xs[k, 2]
        if status[k] == STATUS_SKIPPED:
            pend += dt[k]
        elif k > 0:
            h = dt[k] + pend
            pend = 0.0
            st[_k.I_C] = c0
            st[_k.I_C + 1] = c1
            st[_k.I_C + 2] = c2
            v0 = gyr[k, 0] - xs[k, 3]
            v1 = gyr[k, 1] - xs[k, 4]
            v2 = gyr[k, 2] - xs[k, 5]
            if xs.shape[1] == 9:
                v0 *= 1.0 - xs[k, 6]
                v1 *= 1.0 - xs[k, 7]
                v2 *= 1.0 - xs[k, 8]
            R11, R21 = _k.advance_row(st, _k.rotation(v0, v1, v2, h), v0, v1, v2, h, True)
            nr = math.sqrt(R11 * R11 + R21 * R21)
            if nr > 0.0:
                st[_k.I_CY] = R11 / nr
                st[_k.I_SY] = R21 / nr
        out_cs[k, 0] = st[_k.I_CY]
        out_cs[k, 1] = st[_k.I_SY]


@njit(**_NB)
def fuse(c1, P1, c2, P2, out):
    """Combine two estimates of a unit vector per row by their covariances (see
    :func:`dcmimu.filter.fuse_two`): c1, c2 (n,3), P1, P2 (n,3,3), the result into out (n,3)."""
    n = c1.shape[0]
    for k in range(n):
        u0 = c1[k, 0] + c2[k, 0]
        u1 = c1[k, 1] + c2[k, 1]
        u2 = c1[k, 2] + c2[k, 2]
        nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        if not nu > 1e-9:  # the two point apart: no mean to fuse about
            out[k, 0] = c1[k, 0]
            out[k, 1] = c1[k, 1]
            out[k, 2] = c1[k, 2]
            continue
        u0 /= nu
        u1 /= nu
        u2 /= nu
        # a basis (e, f) of the plane tangent to u
        r0, r1 = (1.0, 0.0) if abs(u0) < 0.9 else (0.0, 1.0)
        d = r0 * u0 + r1 * u1
        e0 = r0 - d * u0
        e1 = r1 - d * u1
        e2 = -d * u2
        ne = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        e0 /= ne
        e1 /= ne
        e2 /= ne
        f0 = u1 * e2 - u2 * e1
        f1 = u2 * e0 - u0 * e2
        f2 = u0 * e1 - u1 * e0
        a00, a01, a11, p0, p1 = _information(c1, P1, k, e0, e1, e2, f0, f1, f2)
        b00, b01, b11, q0, q1 = _information(c2, P2, k, e0, e1, e2, f0, f1, f2)
        J0 = a00 + b00  # the information (j00, j01, j11), summed
        J1 = a01 + b01
        J2 = a11 + b11
        R0 = p0 + q0  # the information times the tangent coordinates, summed
        R1 = p1 + q1
        det = J0 * J2 - J1 * J1
        if not det > 0.0:
            out[k, 0] = c1[k, 0]
            out[k, 1] = c1[k, 1]
            out[k, 2] = c1[k, 2]
            continue
        z0 = (J2 * R0 - J1 * R1) / det
        z1 = (J0 * R1 - J1 * R0) / det
        w0 = u0 + z0 * e0 + z1 * f0
        w1 = u1 + z0 * e1 + z1 * f1
        w2 = u2 + z0 * e2 + z1 * f2
        nw = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        out[k, 0] = w0 / nw
        out[k, 1] = w1 / nw
        out[k, 2] = w2 / nw


@njit(**_NB)
def _information(c, P, k, e0, e1, e2, f0, f1, f2):
    """(j00, j01, j11, r0, r1): J = (Eᵀ P_k E)⁻¹ in the tangent basis E = (e, f) and J Eᵀ c_k;
    all zero for a covariance that is not positive definite across the vector (no weight)."""
    pe0 = P[k, 0, 0] * e0 + P[k, 0, 1] * e1 + P[k, 0, 2] * e2
    pe1 = P[k, 1, 0] * e0 + P[k, 1, 1] * e1 + P[k, 1, 2] * e2
    pe2 = P[k, 2, 0] * e0 + P[k, 2, 1] * e1 + P[k, 2, 2] * e2
    pf0 = P[k, 0, 0] * f0 + P[k, 0, 1] * f1 + P[k, 0, 2] * f2
    pf1 = P[k, 1, 0] * f0 + P[k, 1, 1] * f1 + P[k, 1, 2] * f2
    pf2 = P[k, 2, 0] * f0 + P[k, 2, 1] * f1 + P[k, 2, 2] * f2
    s00 = e0 * pe0 + e1 * pe1 + e2 * pe2
    s01 = 0.5 * (e0 * pf0 + e1 * pf1 + e2 * pf2 + f0 * pe0 + f1 * pe1 + f2 * pe2)
    s11 = f0 * pf0 + f1 * pf1 + f2 * pf2
    det = s00 * s11 - s01 * s01
    if not det > 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    j00 = s11 / det
    j01 = -s01 / det
    j11 = s00 / det
    x0 = e0 * c[k, 0] + e1 * c[k, 1] + e2 * c[k, 2]
    x1 = f0 * c[k, 0] + f1 * c[k, 1] + f2 * c[k, 2]
    return j00, j01, j11, j00 * x0 + j01 * x1, j01 * x0 + j11 * x1
