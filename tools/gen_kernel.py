"""Generate src/dcmimu/_kernels/_ekf.py: straight-line covariance algebra of DCM-IMU.

The equations live here in matrix form (docs/equations.md §1–5); sympy expands them for the symmetric
6x6 covariance (and the 9x9 one of the filter with gyroscope scale-error states) and
removes common subexpressions, so that the compiled step keeps every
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
# the 9-state filter with gyroscope scale errors: x = (c, b, k)
IDX9 = [(i, j) for i in range(9) for j in range(i, 9)]
PNAMES9 = [f"p{i}{j}" for i, j in IDX9]
KNAMES9 = [f"k{i}{j}" for i in range(9) for j in range(3)]
MNAMES9 = [f"m{i}{j}" for i in range(9) for j in range(3)]


def sym_P(n: int = 6) -> sp.Matrix:
    names = PNAMES if n == 6 else PNAMES9
    s = {m: sp.Symbol(m) for m in names}
    return sp.Matrix(n, n, lambda i, j: s[f"p{min(i, j)}{max(i, j)}"])


def skew(v):
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def code(e: sp.Expr) -> str:
    """Python source of e, squares written as products."""
    src = re.sub(r"\b(\w+)\*\*\(-2\)", r"(1/(\1*\1))", sp.pycode(e))
    return re.sub(r"\b(\w+)\*\*2\b", r"(\1*\1)", src)


def wrap(head: str, items: list[str], tail: str, indent: str = "    ", width: int = 96) -> list[str]:
    """``head item, item, ... tail`` broken into lines of at most ``width`` characters."""
    lines, cur = [], indent + head
    for k, it in enumerate(items):
        piece = it + (", " if k < len(items) - 1 else "")
        if len(cur) + len(piece) > width and cur.strip() != head.strip():
            lines.append(cur.rstrip())
            cur = indent + "    "
        cur += piece
    lines.append(cur.rstrip() + tail)
    return lines


def labels(n_out: int, n: int) -> list[str]:
    """What each returned value is, for the comments of the generated code."""
    idx = IDX if n == 6 else IDX9
    if n_out == len(idx):
        return [f"P[{i}, {j}]" for i, j in idx]
    if n_out == 3 * n:
        return [f"[{i}, {j}]" for i in range(n) for j in range(3)]
    if n_out == 6:
        return [f"[{i}, {j}]" for i in range(3) for j in range(i, 3)]
    return [""] * n_out


def ret(outs: list[str], n: int) -> list[str]:
    """The return statement, one value a line with what it is."""
    lab = labels(len(outs), n)
    body = [f"        {o},  # {lb}" if lb else f"        {o}," for o, lb in zip(outs, lab)]
    return ["    return ("] + body + ["    )"]


def store(arr: str, outs: list[str], n: int) -> list[str]:
    """The results written into the array ``arr``, one a line with what it is."""
    lab = labels(len(outs), n)
    return [f"    {arr}[{k}] = {o}" + (f"  # {lb}" if lb else "") for k, (o, lb) in enumerate(zip(outs, lab))]


def emit(name: str, args: list[str], outs: list[sp.Expr], doc: str, n: int = 6, out: str = "",
         pre: list[tuple[sp.Symbol, sp.Expr]] = ()) -> str:
    """One numba function. The arrays "P" (the upper triangle of the covariance, 21 entries or
    45 with n = 9), "K" and "M" (6x3 or 9x3, row-major) are read into locals first; the results
    are returned as a tuple (``out`` = ""), or written into P in place (``out`` = "P": every
    input has been read before the first write), or into the output array K or M appended to
    the arguments. ``pre``: named intermediates (symbol, expression), computed first, in order,
    that the results are written in (a structure the common-subexpression search would not find
    in the expanded form)."""
    reps, red = sp.cse(outs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    sig = args + ([out] if out and out not in args else [])
    lines = ["", "", "@njit(**_NB)"] + wrap(f"def {name}(", sig, "):", indent="") + [f'    """{doc}"""']
    lines += unpack(args, n)
    for s, e in pre:
        lines.append(f"    {s} = {code(e)}")
    for s, e in reps:
        lines.append(f"    {s} = {code(e)}")
    exprs = [code(e) for e in red]
    lines += store(out, exprs, n) if out else ret(exprs, n)
    return "\n".join(lines)


def unpack(args: list[str], n: int) -> list[str]:
    """Locals p00.., k00.., m00.. read from the array arguments P, K, M."""
    pn, kn, mn = (PNAMES, KNAMES, MNAMES) if n == 6 else (PNAMES9, KNAMES9, MNAMES9)
    lines = []
    for arg, names in (("P", pn), ("K", kn), ("M", mn)):
        if arg in args:
            lines += [f"    {nm} = {arg}[{k}]" for k, nm in enumerate(names)]
    return lines


def sym_inv3() -> tuple:
    """The 6 upper entries i00..i22 of a symmetric 3x3 S^-1, and the matrix they form."""
    si = sp.symbols("i00 i01 i02 i11 i12 i22")
    return si, sp.Matrix([[si[0], si[1], si[2]], [si[1], si[3], si[4]], [si[2], si[4], si[5]]])


def emit_projection(P: sp.Matrix, name: str, doc: str, n: int) -> str:
    """P <- J P J^T for J = blockdiag((I - u u^T) / L, I), u = c / L, written with the rank-one
    structure: v = Pcc u, a = u^T v, Pcc' = (Pcc - u v^T - v u^T + a u u^T) / L^2,
    Pcx' = (I - u u^T) Pcx / L, the rest unchanged (identical to J P J^T)."""
    u = sp.Matrix(sp.symbols("u0 u1 u2"))
    vs = sp.Matrix(sp.symbols("v0 v1 v2"))
    al, L = sp.symbols("al L")
    Pcc = P[0:3, 0:3]
    Pcx = P[0:3, 3:n]
    Pj = P.copy()
    Pj[0:3, 0:3] = (Pcc - u * vs.T - vs * u.T + al * u * u.T) / L**2
    Pj[0:3, 3:n] = (Pcx - u * (u.T * Pcx)) / L
    v_expr = Pcc * u
    idx = IDX if n == 6 else IDX9
    body = emit(name, ["P", "u0", "u1", "u2", "L"], [Pj[i, j] for i, j in idx], doc, n, out="P")
    pre = [f"    v{k} = {code(v_expr[k])}" for k in range(3)] + ["    al = u0 * v0 + u1 * v1 + u2 * v2"]
    lines = body.split("\n")
    at = max(i for i, ln in enumerate(lines) if ln.startswith("    p") and "= P[" in ln)
    return "\n".join(lines[:at + 1] + pre + lines[at + 1:])


def nine_states() -> list[str]:
    """The same algebra with three gyroscope scale-error states k: the corrected rate is
    w = (1 - k) (g - b), so d c-/d k = d c-/d b diag(u) with u = g - b."""
    P = sym_P(9)
    parts = []
    si, Si = sym_inv3()
    qd, qb, qk = sp.symbols("qd qb qk")
    A = sp.Matrix(3, 3, sp.symbols("a00 a01 a02 a10 a11 a12 a20 a21 a22"))
    svec = sp.Matrix(sp.symbols("s0 s1 s2"))
    uvec = sp.Matrix(sp.symbols("u0 u1 u2"))
    # F = [[A, B, B diag(u)], [0, I, 0], [0, 0, I]] with B = -[s]x. Only the c rows change:
    # with X = [A, B, B diag(u)] (3x9), P-[c, :] = X P and P-[c, c] = X P X^T. Written in
    # stages, Y = P[b, :] + diag(u) P[k, :], Z = A P[c, :] + B Y, P-[c, c] = Z X^T,
    # which the expanded product would recompute many times over.
    F = sp.eye(9)
    F[0:3, 0:3] = A
    F[0:3, 3:6] = -skew(svec)
    F[0:3, 6:9] = -skew(svec) * sp.diag(*uvec)
    Pp = F * P * F.T + sp.diag(qd, qd, qd, qb, qb, qb, qk, qk, qk)  # the definition (tests)
    Y = sp.Matrix(3, 9, lambda i, j: P[3 + i, j] + uvec[i] * P[6 + i, j])
    ysym = sp.Matrix(3, 9, lambda i, j: sp.Symbol(f"y{i}{j}"))
    Z = A * P[0:3, :] - skew(svec) * ysym
    zsym = sp.Matrix(3, 9, lambda i, j: sp.Symbol(f"z{i}{j}"))
    X = F[0:3, :]
    out = []
    for i, j in IDX9:
        if i < 3 and j < 3:
            e = (zsym[i, :] * X[j, :].T)[0, 0] + (qd if i == j else 0)
        elif i < 3:
            e = zsym[i, j]
        else:
            e = Pp[i, j]
        out.append(e)
    name = "predict_cov9"
    args = ["P"] + [str(x) for x in A] + ["s0", "s1", "s2", "u0", "u1", "u2", "qd", "qb", "qk"]
    lines = (["", "", "@njit(**_NB)"] + wrap(f"def {name}(", args, "):", indent="")
             + ['    """Predicted 9-state covariance (in place), F = [[A, -[s]x, -[s]x diag(u)], [0, I, 0], [0, 0, I]]."""']
             + unpack(["P"], 9))
    lines += [f"    y{i}{j} = {code(Y[i, j])}" for i in range(3) for j in range(9)]
    lines += [f"    z{i}{j} = {code(sp.expand(Z[i, j]))}" for i in range(3) for j in range(9)]
    lines += store("P", [code(e) for e in out], 9)
    parts.append("\n".join(lines))
    check = [sp.expand(e.subs({zsym[a, b]: Z[a, b] for a in range(3) for b in range(9)})
                       .subs({ysym[a, b]: Y[a, b] for a in range(3) for b in range(9)}) - Pp[i, j])
             for e, (i, j) in zip(out, IDX9)]
    assert all(c == 0 for c in check), "staged prediction differs from F P F^T + Q"
    # zero-rate update of the bias, H = [0 I 0]
    Kb = P[:, 3:6] * Si
    parts.append(emit("gain_bias9", ["P"] + list(map(str, si)), [Kb[i, j] for i in range(9) for j in range(3)],
                      "Gain for a direct bias measurement (H = [0 I 0]): K = P[:, 3:6] S^-1, row-major.", 9, out="K"))
    K = sp.Matrix(9, 3, sp.symbols(" ".join(KNAMES9)))
    upd_b = P - K * P[3:6, :]
    parts.append(emit("update_cov_bias9", ["P", "K"], [upd_b[i, j] for i, j in IDX9],
                      "Standard-form update P = (I - K H) P for H = [0 I 0] (upper triangle).", 9, out="P"))
    # accelerometer update, H = [I G Gk] (G = Gk = 0: the raw sample, H = [I 0 0])
    G = sp.Matrix(3, 3, sp.symbols("g00 g01 g02 g10 g11 g12 g20 g21 g22"))
    Gk = sp.Matrix(3, 3, sp.symbols("h00 h01 h02 h10 h11 h12 h20 h21 h22"))
    H = sp.zeros(3, 9)
    H[:, 0:3] = sp.eye(3)
    H[:, 3:6] = G
    H[:, 6:9] = Gk
    gn = [str(x) for x in G] + [str(x) for x in Gk]
    PHt = P * H.T
    parts.append(emit("cross9", ["P"] + gn, [PHt[i, j] for i in range(9) for j in range(3)],
                      "M = P H^T for H = [I G Gk], row-major (27 values).", 9, out="M"))
    M = sp.Matrix(9, 3, sp.symbols(" ".join(MNAMES9)))
    HM = M[0:3, :] + G * M[3:6, :] + Gk * M[6:9, :]
    parts.append(emit("innov9", ["M"] + gn, [HM[i, j] for i in range(3) for j in range(i, 3)],
                      "H P H^T = M[0:3] + G M[3:6] + Gk M[6:9] (upper triangle); add r I for S.", 9))
    Kl = M * Si
    parts.append(emit("gain9", ["M"] + list(map(str, si)), [Kl[i, j] for i in range(9) for j in range(3)],
                      "Kalman gain K = M S^-1, row-major (27 values).", 9, out="K"))
    upd_l = P - K * M.T
    parts.append(emit("update_cov9", ["P", "K", "M"], [upd_l[i, j] for i, j in IDX9],
                      "Standard-form update P = P - K M^T (upper triangle).", 9, out="P"))
    # projection onto |c| = 1, J = blockdiag((I - u u^T) / L, I, I)
    parts.append(emit_projection(P, "project_cov9",
                                 "Covariance after normalising c: J P J^T, J = blockdiag((I - u u^T)/L, I, I).", 9))
    return parts


def generate() -> str:
    """The text of _ekf.py."""
    P = sym_P()
    c = sp.Matrix(sp.symbols("c0 c1 c2"))
    w = sp.Matrix(sp.symbols("w0 w1 w2"))
    h, qd, qb, r = sp.symbols("h qd qb r")
    parts = []

    # prediction: F = I + h [[-[w]x, -[c]x], [0, 0]],  P- = F P F^T + diag(qd, qd, qd, qb, qb, qb)
    F = sp.eye(6)
    F[0:3, 0:3] -= h * skew(w)
    F[0:3, 3:6] -= h * skew(c)
    Pp = F * P * F.T
    Pp += sp.diag(qd, qd, qd, qb, qb, qb)
    parts.append(emit("predict_cov", ["P", "c0", "c1", "c2", "w0", "w1", "w2", "h", "qd", "qb"],
                      [Pp[i, j] for i, j in IDX],
                      "Predicted covariance (upper triangle) from P, c, bias-corrected rate w, h, Q diagonal.", out="P"))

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
                      "Predicted covariance for F = [[A, -[s]x], [0, I]] (A row-major, s = h c), Q diagonal.", out="P"))

    # zero-rate update of the bias at rest: measurement of b, H = [0 I]
    si, Si = sym_inv3()
    Kb = P[:, 3:6] * Si
    parts.append(emit("gain_bias", ["P"] + list(map(str, si)), [Kb[i, j] for i in range(6) for j in range(3)],
                      "Gain for a direct bias measurement (H = [0 I]): K = P[:, 3:6] S^-1, row-major.", out="K"))
    ks = sp.symbols(" ".join(KNAMES))
    K = sp.Matrix(6, 3, ks)
    KH = sp.zeros(6, 6)
    KH[:, 3:6] = K
    upd_b = (sp.eye(6) - KH) * P
    parts.append(emit("update_cov_bias", ["P", "K"], [upd_b[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P for H = [0 I] (upper triangle).", out="P"))

    # gain: K = P[:, 0:3] S^-1 with S^-1 given by its 6 upper entries
    Kg = P[:, 0:3] * Si
    parts.append(emit("gain", ["P"] + list(map(str, si)), [Kg[i, j] for i in range(6) for j in range(3)],
                      "Kalman gain K = P[:, 0:3] S^-1, row-major (18 values).", out="K"))

    # covariance update with K given (H = [I 0])
    ks = sp.symbols(" ".join(KNAMES))
    K = sp.Matrix(6, 3, ks)
    KH = sp.zeros(6, 6)
    KH[:, 0:3] = K
    IKH = sp.eye(6) - KH
    std = IKH * P
    parts.append(emit("update_cov", ["P", "K"], [std[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P (upper triangle).", out="P"))
    # Joseph form (I - K H) P (I - K H)^T + r K K^T = P - K M^T - M K^T + K S K^T with M = P H^T =
    # P[:, 0:3] and S = H P H^T + r I, written as P - K M^T + D K^T, D = K S - M (6x3): the same
    # matrix in 180 products instead of the expanded form's 267
    Mj = P[:, 0:3]
    Sj = P[0:3, 0:3] + r * sp.eye(3)
    Dj = sp.Matrix(6, 3, sp.symbols(" ".join(f"d{i}{j}" for i in range(6) for j in range(3))))
    dvals = K * Sj - Mj
    jos = P - K * Mj.T + Dj * K.T
    parts.append(emit("update_cov_joseph", ["P", "K", "r"],
                      [jos[i, j] for i, j in IDX],
                      "Joseph-form update P = (I - K H) P (I - K H)^T + r K K^T (upper triangle), computed\n"
                      "    as P - K M^T + D K^T with M = P[:, 0:3], D = K (M[0:3] + r I) - M.", out="P",
                      pre=[(Dj[i, j], dvals[i, j]) for i in range(6) for j in range(3)]))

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
                      "M = P H^T for H = [I G], row-major (18 values).", out="M"))
    M = sp.Matrix(6, 3, sp.symbols(" ".join(MNAMES)))
    HM = M[0:3, :] + G * M[3:6, :]
    parts.append(emit("innov_lp", ["M"] + gn, [HM[i, j] for i in range(3) for j in range(i, 3)],
                      "H P H^T = M[0:3] + G M[3:6] (upper triangle, 6 values); add r I for S."))
    Kl = M * Si
    parts.append(emit("gain_lp", ["M"] + list(map(str, si)), [Kl[i, j] for i in range(6) for j in range(3)],
                      "Kalman gain K = M S^-1, row-major (18 values).", out="K"))
    upd_l = P - K * M.T
    parts.append(emit("update_cov_lp", ["P", "K", "M"], [upd_l[i, j] for i, j in IDX],
                      "Standard-form update P = (I - K H) P = P - K M^T (upper triangle).", out="P"))

    # projection onto |c| = 1
    parts.append(emit_projection(P, "project_cov",
                                 "Covariance after normalising c: J P J^T, J = blockdiag((I - u u^T)/L, I).", 6))

    parts += nine_states()

    head = ('"""Generated by tools/gen_kernel.py from the matrix equations of docs/equations.md §1–5. Do not edit.\n\n'
            'The symmetric covariance P is passed as its upper triangle, row by row:\n'
            f'{", ".join(PNAMES)}.\n'
            'The functions ending in 9 are those of the nine-state filter (c, b, k): P is its 45-value\n'
            'upper triangle, p00 ... p88 row by row, and K, M are 9x3.\n"""\n\n'
            "from numba import njit\n\n"
            '_NB = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)\n')
    return head + "\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Generate (or --check) src/dcmimu/_kernels/_ekf.py.")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if the file differs from what the equations generate; write nothing")
    args = ap.parse_args(argv)
    text = generate()
    if args.check:
        if OUT.read_text() != text:
            print(f"{OUT} is out of date: run python tools/gen_kernel.py")
            return 1
        print(f"{OUT} matches the equations")
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
