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
