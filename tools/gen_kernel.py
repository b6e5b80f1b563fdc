"""Generate src/dcmimu/_kernels/_ekf.py: straight-line covariance algebra of DCM-IMU.

The equations live here in matrix form (SPEC §1); sympy expands them for the symmetric
6x6 covariance and removes common subexpressions, so that the compiled step keeps every
number in registers. Run ``python tools/gen_kernel.py`` after changing an equation; the
test suite checks the generated code against a plain matrix implementation.
"""

from __future__ import annotations

import pathlib
import re

import sympy as sp

OUT = pathlib.Path(__file__).resolve().parents[1] / "src" / "dcmimu" / "_kernels" / "_ekf.py"
IDX = [(i, j) for i in range(6) for j in range(i, 6)]  # upper triangle, row by row
PNAMES = [f"p{i}{j}" for i, j in IDX]
KNAMES = [f"k{i}{j}" for i in range(6) for j in range(3)]
MNAMES = [f"m{i}{j}" for i in range(6) for j in range(3)]


def sym_P() -> sp.Matrix:
    s = {n: sp.Symbol(n) for n in PNAMES}
    return sp.Matrix(6, 6, lambda i, j: s[f"p{min(i, j)}{max(i, j)}"])


def skew(v):
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def code(e: sp.Expr) -> str:
    """Python source of e, squares written as products."""
    src = re.sub(r"\b(\w+)\*\*\(-2\)", r"(1/(\1*\1))", sp.pycode(e))
    return re.sub(r"\b(\w+)\*\*2\b", r"(\1*\1)", src)


def emit(name: str, args: list[str], outs: list[sp.Expr], doc: str) -> str:
    """One numba function; argument "P" stands for the 21 entries, "K" and "M" for 18 (6x3, row-major)."""
    reps, red = sp.cse(outs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = ["", "", "@njit(**_NB)", f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    if "P" in args:
        lines.append(f"    ({', '.join(PNAMES)}) = P")
    if "K" in args:
        lines.append(f"    ({', '.join(KNAMES)}) = K")
    if "M" in args:
        lines.append(f"    ({', '.join(MNAMES)}) = M")
    for s, e in reps:
        lines.append(f"    {s} = {code(e)}")
    res = ", ".join(code(e) for e in red)
    lines.append(f"    return ({res},)")
    return "\n".join(lines)


def main() -> None:
    P = sym_P()
    c = sp.Matrix(sp.symbols("c0 c1 c2"))
    w = sp.Matrix(sp.symbols("w0 w1 w2"))
    h, qd, qb, r, L = sp.symbols("h qd qb r L")
    parts = []

    # prediction: F = I + h [[-[w]x, -[c]x], [0, 0]],  P- = F P F^T + diag(qd, qd, qd, qb, qb, qb)
    F = sp.eye(6)
    F[0:3, 0:3] -= h * skew(w)
    F[0:3, 3:6] -= h * skew(c)
    Pp = F * P * F.T
    Pp += sp.diag(qd, qd, qd, qb, qb, qb)
    parts.append(emit("predict_cov", ["P", "c0", "c1", "c2", "w0", "w1", "w2", "h", "qd", "qb"],
                      [Pp[i, j] for i, j in IDX],
                      "Predicted covariance (upper triangle) from P, c, bias-corrected rate w, h, Q diagonal."))

    # general prediction (exact rotation): F = [[A, -[s]x], [0, I]] with A the 3x3 transition of c
    # (row-major a00..a22) and s = h * c_bar;  P- = F P F^T + diag(qd, qd, qd, qb, qb, qb)
    A = sp.Matrix(3, 3, sp.symbols("a00 a01 a02 a10 a11 a12 a20 a21 a22"))
    svec = sp.Matrix(sp.symbols("s0 s1 s2"))
    F = sp.eye(6)
    F[0:3, 0:3] = A
    F[0:3, 3:6] = -skew(svec)
    Pp = F * P * F.T
    Pp += sp.diag(qd, qd, qd, qb, qb, qb)
    parts.append(emit("predict_cov_rot", ["P"] + [str(x) for x in A] + ["s0", "s1", "s2", "qd", "qb"],
                      [Pp[i, j] for i, j in IDX],
                      "Predicted covariance for F = [[A, -[s]x], [0, I]] (A row-major, s = h c), Q diagonal."))

    # zero-rate update of the bias at rest: measurement of b, H = [0 I]
    si = sp.symbols("i00 i01 i02 i11 i12 i22")
    Si = sp.Matrix([[si[0], si[1], si[2]], [si[1], si[3], si[4]], [si[2], si[4], si[5]]])
    Kb = P[:, 3:6] * Si
    parts.append(emit("gain_bias", ["P"] + list(map(str, si)), [Kb[i, j] for i in range(6) for j in range(3)],
                      "Gain for a direct bias measurement (H = [0 I]): K = P[:, 3:6] S^-1, row-major."))
    ks = sp.symbols(" ".join(KNAMES))
    K = sp.Matrix(6, 3, ks)
    KH = sp.zeros(6, 6)
    KH[:, 3:6] = K
    upd_b = (sp.eye(6) - KH) * P
    parts.append(emit("update_cov_bias", ["P", "K"], [upd_b[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P for H = [0 I] (upper triangle)."))

    # gain: K = P[:, 0:3] S^-1 with S^-1 given by its 6 upper entries
    si = sp.symbols("i00 i01 i02 i11 i12 i22")
    Si = sp.Matrix([[si[0], si[1], si[2]], [si[1], si[3], si[4]], [si[2], si[4], si[5]]])
    Kg = P[:, 0:3] * Si
    parts.append(emit("gain", ["P"] + list(map(str, si)), [Kg[i, j] for i in range(6) for j in range(3)],
                      "Kalman gain K = P[:, 0:3] S^-1, row-major (18 values)."))

    # covariance update with K given (H = [I 0])
    ks = sp.symbols(" ".join(KNAMES))
    K = sp.Matrix(6, 3, ks)
    KH = sp.zeros(6, 6)
    KH[:, 0:3] = K
    IKH = sp.eye(6) - KH
    std = IKH * P
    parts.append(emit("update_cov", ["P", "K"], [std[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P (upper triangle)."))
    jos = IKH * P * IKH.T + r * K * K.T
    parts.append(emit("update_cov_joseph", ["P", "K", "r"],
                      [jos[i, j] for i, j in IDX],
                      "Joseph-form update P = (I - K H) P (I - K H)^T + r K K^T (upper triangle)."))

    # update through the carried low-pass, whose turning depends on the bias estimate:
    # z/g0 = c + G b + v with G = -S/g0 (S = d m / d b, 3x3 row-major g00..g22), H = [I G]
    G = sp.Matrix(3, 3, sp.symbols("g00 g01 g02 g10 g11 g12 g20 g21 g22"))
    H = sp.zeros(3, 6)
    H[:, 0:3] = sp.eye(3)
    H[:, 3:6] = G
    gn = [str(x) for x in G]
    # with M = P H^T (6x3): S = H M + r I = M[0:3] + G M[3:6] + r I, K = M S^-1, P+ = P - K M^T
    PHt = P * H.T
    parts.append(emit("cross_lp", ["P"] + gn, [PHt[i, j] for i in range(6) for j in range(3)],
                      "M = P H^T for H = [I G], row-major (18 values)."))
    M = sp.Matrix(6, 3, sp.symbols(" ".join(MNAMES)))
    HM = M[0:3, :] + G * M[3:6, :]
    parts.append(emit("innov_lp", ["M"] + gn, [HM[i, j] for i in range(3) for j in range(i, 3)],
                      "H P H^T = M[0:3] + G M[3:6] (upper triangle, 6 values); add r I for S."))
    Kl = M * Si
    parts.append(emit("gain_lp", ["M"] + list(map(str, si)), [Kl[i, j] for i in range(6) for j in range(3)],
                      "Kalman gain K = M S^-1, row-major (18 values)."))
    upd_l = P - K * M.T
    parts.append(emit("update_cov_lp", ["P", "K", "M"], [upd_l[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P = P - K M^T (upper triangle)."))

    # projection: J = blockdiag((I - u u^T) / L, I) with unit u;  P <- J P J^T, written with the
    # rank-one structure: v = Pcc u, a = u^T v, Pcc' = (Pcc - u v^T - v u^T + a u u^T) / L^2,
    # Pcb' = (I - u u^T) Pcb / L, Pbb' = Pbb  (identical to J P J^T)
    u = sp.Matrix(sp.symbols("u0 u1 u2"))
    vs = sp.Matrix(sp.symbols("v0 v1 v2"))
    al = sp.Symbol("al")
    Pcc = P[0:3, 0:3]
    Pcb = P[0:3, 3:6]
    Pj = P.copy()
    Pj[0:3, 0:3] = (Pcc - u * vs.T - vs * u.T + al * u * u.T) / L**2
    Pj[0:3, 3:6] = (Pcb - u * (u.T * Pcb)) / L
    v_expr = Pcc * u
    body = emit("project_cov", ["P", "u0", "u1", "u2", "L"], [Pj[i, j] for i, j in IDX],
                "Covariance after normalising c: J P J^T, J = blockdiag((I - u u^T)/L, I).")
    pre = [f"    v{k} = {code(v_expr[k])}" for k in range(3)] + ["    al = u0 * v0 + u1 * v1 + u2 * v2"]
    lines = body.split("\n")
    at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("(p00"))
    parts.append("\n".join(lines[:at + 1] + pre + lines[at + 1:]))

    head = ('"""Generated by tools/gen_kernel.py from the matrix equations of SPEC §1. Do not edit.\n\n'
            'The symmetric covariance P is passed as its upper triangle, row by row:\n'
            f'{", ".join(PNAMES)}.\n"""\n\n'
            "from numba import njit\n\n"
            '_NB = dict(cache=True, nogil=True, error_model="numpy", inline="always")\n')
    OUT.write_text(head + "\n".join(parts) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
