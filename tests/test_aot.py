"""The ahead-of-time build (dcmimu._kernels.aot) against numba's JIT.

An ahead-of-time function misreads arguments of any other type than its declared signature,
so the first test runs every kernel that Python calls through numba's JIT (DCMIMU_JIT=1, a
new process), records the numba types of the arguments of every call from the package's
Python modules, and checks them against the declared signatures. The second checks that
the ahead-of-time build, when it is in use, gives bit for bit the JIT's results.

Run as a script (``python tests/test_aot.py OUT.npz``) it writes the workload's results and
the argument types it recorded.
"""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from dcmimu._kernels import aot

HERE = pathlib.Path(__file__).resolve()


def workload() -> dict:
    """Every kernel Python calls, on the shipped sample: batch (default, paper, covariance,
    smoother, magnetometer), streaming (with and without magnetometer, odd input types) and the
    comparison filters."""
    import dcmimu
    from dcmimu import baselines
    from dcmimu.experiments import demo

    rec = demo.load_sample()
    n = 3000
    g, a, m, rate = rec.gyr[:n], rec.acc[:n], rec.mag[:n], rec.rate
    out = {}
    for name, kw in (("default", {}), ("paper", dict(params=dcmimu.Params.paper())),
                     ("cov", dict(cov=True)), ("smooth", dict(smooth=True, cov=True)),
                     ("mag", dict(mag=m)), ("mag_smooth", dict(mag=m, smooth=True))):
        r = dcmimu.estimate(g, a, rate=rate, **kw)
        out[f"{name}_quat"], out[f"{name}_bias"] = r.quat, r.bias
        if r.cov is not None:
            out[f"{name}_cov"] = r.cov
    f, fm = dcmimu.DCMIMU(), dcmimu.DCMIMU()
    q, qm = np.empty((n, 4)), np.empty((n, 4))
    gs = np.asfortranarray(g)  # rows of a Fortran-ordered array are strided views
    for k in range(n):
        f.update(gs[k] if k % 3 else list(g[k]), a[k].astype(">f8") if k % 5 == 0 else a[k], 1.0 / rate)
        mk = m[k] if k % 2 else None
        if k % 7 == 0:  # the converting path: the DCM step, then the heading step on its own
            fm.update(list(g[k]), a[k], 1.0 / rate, mag=mk)
        else:
            fm.update(g[k], a[k], 1.0 / rate, mag=mk)
        q[k], qm[k] = f.quat, fm.quat
    out["stream_quat"], out["stream_mag_quat"] = q, qm
    out["madgwick"] = baselines.madgwick(g, a, rate=rate).quat
    out["mahony"] = baselines.mahony(g, a, rate=rate, ki=0.1).quat
    return out


def _record_python_calls() -> dict:
    """Wrap every exported kernel where the package's Python modules hold it (with the JIT,
    the numba dispatcher itself) so that the numba types of each call's arguments are kept:
    {"module.name": set of signature strings}."""
    import importlib

    import numba

    import dcmimu.baselines
    import dcmimu.filter
    import dcmimu.heading

    seen = {}
    by_id = {}
    for module, name, _ in aot.EXPORTS:
        fn = getattr(importlib.import_module(f"dcmimu._kernels.{module}"), name)
        by_id[id(fn)] = (f"{module}.{name}", fn)
        seen[f"{module}.{name}"] = set()

    def recorder(key, fn):
        def call(*args):
            seen[key].add("(" + ", ".join(repr(numba.typeof(a)) for a in args) + ")")
            return fn(*args)
        return call

    for mod in (dcmimu.filter, dcmimu.heading, dcmimu.baselines):
        for attr, value in list(vars(mod).items()):
            if id(value) in by_id:
                setattr(mod, attr, recorder(*by_id[id(value)]))
    return seen


@pytest.fixture(scope="module")
def jit_run(tmp_path_factory):
    """The workload in a new process with the JIT forced (compiles what is not cached)."""
    out = tmp_path_factory.mktemp("jit") / "jit.npz"
    env = dict(os.environ, DCMIMU_JIT="1")
    r = subprocess.run([sys.executable, str(HERE), str(out)], capture_output=True, text=True, env=env,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    data = dict(np.load(out))
    sigs = json.loads(str(data.pop("signatures")))
    return data, sigs


def _arg_types(sig: str):
    from numba.core import sigutils

    args, _ = sigutils.normalize_signature(sig)
    return args


def test_callers_pass_exactly_the_declared_types(jit_run):
    _, sigs = jit_run
    from numba import types

    for module, name, declared in aot.EXPORTS:
        seen = sigs[f"{module}.{name}"]
        assert seen, f"{module}.{name} is declared but the workload never called it"
        want = _arg_types(declared)
        for s in seen:  # the argument types of each call from Python
            got = _arg_types(s)
            assert len(got) == len(want), (module, name, s)
            for i, (gt, wt) in enumerate(zip(got, want)):
                if isinstance(wt, types.Array):
                    assert isinstance(gt, types.Array) and gt.dtype == wt.dtype and gt.ndim == wt.ndim, \
                        (module, name, i, s)
                    assert wt.layout == "A" or gt.layout == wt.layout, (module, name, i, s)
                else:
                    assert gt == wt, (module, name, i, s)


@pytest.mark.skipif(aot.compiled is None, reason="the ahead-of-time build is not in use here "
                    "(not built at install, stale, or DCMIMU_JIT set)")
def test_ahead_of_time_build_equals_the_jit_bit_for_bit(jit_run):
    jit, _ = jit_run
    here = workload()
    assert set(here) == set(jit)
    for key in here:
        np.testing.assert_array_equal(here[key], jit[key], err_msg=key)


def test_the_install_built_the_kernels_ahead_of_time():
    """When setup.py tried the build and it failed, say why (a C compiler missing is a skip:
    the package then works through the JIT by design)."""
    import shutil
    import sysconfig

    failed = aot.HERE / "_aot_build_error.txt"
    if failed.exists():
        cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
        if shutil.which(cc) is None:
            pytest.skip(f"no C compiler ({cc}) for the ahead-of-time build; the JIT serves")
        pytest.fail("the ahead-of-time build failed at install: " + failed.read_text(encoding="utf-8"))
    if not list(aot.HERE.glob(aot.MODULE + ".*")):
        pytest.skip("no ahead-of-time build here (DCMIMU_NO_AOT at install, or not installed by setup.py)")


def test_an_edited_kernel_falls_back_to_the_jit(monkeypatch):
    """A build from other kernel sources is not used (its functions would be another filter)."""
    current = aot._load() is not None
    monkeypatch.setattr(aot, "source_id", lambda: -1)
    assert aot._load() is None
    monkeypatch.undo()
    assert (aot._load() is not None) == current
    monkeypatch.setenv("DCMIMU_JIT", "1")  # and on request
    assert aot._load() is None


def test_every_export_is_a_kernel_with_its_own_name():
    import importlib

    names = set()
    for module, name, sig in aot.EXPORTS:
        fn = getattr(importlib.import_module(f"dcmimu._kernels.{module}"), name)
        assert fn.py_func.__name__ == name and fn.py_func.__module__.endswith(module)
        _arg_types(sig)  # parses
        names.add(aot._export_name(module, name))
    assert len(names) == len(aot.EXPORTS)


if __name__ == "__main__":
    calls = _record_python_calls()
    res = workload()
    res["signatures"] = np.array(json.dumps({k: sorted(v) for k, v in calls.items()}))
    np.savez(sys.argv[1], **res)
