"""The generated covariance algebra (src/dcmimu/_kernels/_ekf.py) is what tools/gen_kernel.py
makes from the matrix equations: regenerated here and compared as text."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_generated_kernel_is_up_to_date():
    pytest.importorskip("sympy", reason="sympy (in the test and dev extras) regenerates the kernel algebra")
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_kernel.py"), "--check"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def _triangle(P):
    import numpy as np

    return np.array([P[i, j] for i in range(P.shape[0]) for j in range(i, P.shape[0])])


def test_joseph_update_is_the_joseph_form_for_any_gain():
    """update_cov_joseph (written as P - K M^T + D K^T) equals (I - K H) P (I - K H)^T + r K K^T
    with H = [I 0] for a gain that is not the optimal one, where the two forms of the update
    differ (so the test would see a standard-form update passed off as Joseph)."""
    import numpy as np

    from dcmimu._kernels import _ekf

    rng = np.random.default_rng(5)
    for _ in range(20):
        L = rng.normal(size=(6, 6))
        P = L @ L.T + 0.1 * np.eye(6)
        K = rng.normal(size=(6, 3))
        r = float(rng.uniform(0.01, 2.0))
        H = np.hstack([np.eye(3), np.zeros((3, 3))])
        IKH = np.eye(6) - K @ H
        want = IKH @ P @ IKH.T + r * K @ K.T
        tri = _triangle(P)
        _ekf.update_cov_joseph.py_func(tri, K.ravel(), r)
        np.testing.assert_allclose(tri, _triangle(want), rtol=1e-10, atol=1e-10)
        std = _triangle(P)
        _ekf.update_cov.py_func(std, K.ravel())
        assert np.abs(std - _triangle(want)).max() > 1e-3
