"""Many parameter sets over one recording in one compiled, parallel call (numba prange).

For each configuration the filter runs over the whole recording (the same :func:`dcm.step`)
and the squared errors against a reference are summed on the fly with BROAD's definitions:
q_err = q_est ⊗ q_ref⁻¹, the heading offset at the first evaluated sample removed,
inclination 2·acos(√(w² + z²)), heading 2·atan(|z/w|).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from dcmimu._kernels import dcm as _k


def _sweep(cfgs, st0s, gyr, acc, dt, ref, mask, out):
    """out[p] = (sum of squared inclination errors, sum of squared heading errors, count), rad²."""
    n_p = cfgs.shape[0]
    n = gyr.shape[0]
    for p in prange(n_p):
        st = st0s[p].copy()
        cfg = cfgs[p]
        q = np.empty(4)
        first = True
        oc = 1.0
        os_ = 0.0
        s_inc = 0.0
        s_head = 0.0
        cnt = 0.0
        for k in range(n):
            _k.step(st, cfg, gyr[k, 0], gyr[k, 1], gyr[k, 2], acc[k, 0], acc[k, 1], acc[k, 2], dt[k])
            if not mask[k]:
                continue
            rw = ref[k, 0]
            rx = ref[k, 1]
            ry = ref[k, 2]
            rz = ref[k, 3]
            if not (math.isfinite(rw) and math.isfinite(rx) and math.isfinite(ry) and math.isfinite(rz)):
                continue
            _k.quat_from_state(st[_k.I_C], st[_k.I_C + 1], st[_k.I_C + 2], st[_k.I_CY], st[_k.I_SY], q)
            # q_err = q ⊗ conj(ref)
            aw, ax, ay, az = q[0], q[1], q[2], q[3]
            bw, bx, by, bz = rw, -rx, -ry, -rz
            # (only w and z of the error quaternion enter the BROAD metrics)
            ew = aw * bw - ax * bx - ay * by - az * bz
            ez = aw * bz + ax * by - ay * bx + az * bw
            if first:
                off = 2.0 * math.atan2(ez, ew)
                oc = math.cos(-off / 2.0)
                os_ = math.sin(-off / 2.0)
                first = False
            # about-z rotation by -off, then the error: (oc, 0, 0, os_) ⊗ q_err
            fw = oc * ew - os_ * ez
            fz = oc * ez + os_ * ew
            w = abs(fw)
            r = math.sqrt(w * w + fz * fz)
            if r > 1.0:
                r = 1.0
            inc = 2.0 * math.acos(r)
            head = 2.0 * math.atan(abs(fz / w)) if w > 0.0 else math.pi
            s_inc += inc * inc
            s_head += head * head
            cnt += 1.0
        out[p, 0] = s_inc
        out[p, 1] = s_head
        out[p, 2] = cnt


#: Parallel over the parameter sets (numba threads), for a local call.
sweep = njit(cache=True, nogil=True, error_model="numpy", parallel=True)(_sweep)
#: The same loop on one thread, for workers that are themselves run in parallel (Dask).
sweep_serial = njit(cache=True, nogil=True, error_model="numpy")(_sweep)
