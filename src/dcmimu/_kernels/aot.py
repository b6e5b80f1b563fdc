"""Ahead-of-time build of the kernels that Python calls, and the choice between it and numba's JIT.

numba compiles a kernel the first time it runs: about 25 s for the filter on a new machine
(then it is in numba's on-disk cache). The package build (``setup.py``) therefore compiles
the kernels listed in :data:`EXPORTS` once, at install, into the extension module
``dcmimu._kernels._aot`` (``numba.pycc``, for the installing machine's CPU). :func:`native`
hands out its functions in place of numba's dispatchers when that module is *current*: built
from exactly these kernel sources (:func:`source_id`) and for this CPU. Otherwise (no C
compiler at install, an edited kernel in a development checkout, ``DCMIMU_JIT=1`` in the
environment) the dispatchers are used and compile on first use, as before. Both run the same
compiled code of the same source, so their results are identical.

An ahead-of-time function converts and checks nothing: its callers pass exactly the types of
its signature below (C-contiguous float64 arrays, int8 status arrays, Python floats). A
wrong type is not refused, it is misread.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import pathlib
from typing import Callable, Optional

HERE = pathlib.Path(__file__).resolve().parent
MODULE = "_aot"

_V = "f8[::1]"  # a C-contiguous float64 vector
_M = "f8[:,::1]"  # a C-contiguous float64 matrix
_T = "f8[:,:,::1]"
_S = "i1[::1]"  # status codes
_U = "f8[:]"  # a float64 vector of any stride (streamed samples from the caller)

#: (kernel module, function, numba signature) of every kernel that Python calls.
EXPORTS: tuple[tuple[str, str, str], ...] = (
    ("dcm", "run_batch", f"void({_V},{_V},{_M},{_M},{_V},{_M},{_M},{_M},{_M},{_T},{_S})"),
    ("dcm", "quats", f"void({_M},{_M},{_M})"),
    ("dcm", "stream_update", f"i8({_V},{_U},{_U},f8)"),
    ("dcm", "init_state", f"void({_V},{_V},{_V},f8,f8)"),
    ("dcm", "init_cov9", f"void({_V},f8)"),
    ("dcm", "quat_from_state", f"void(f8,f8,f8,f8,f8,{_V})"),
    ("heading", "run_batch", f"void({_V},{_V},{_M},{_M},{_V},f8,{_M},{_V},{_V},{_S})"),
    ("heading", "stream_update", f"UniTuple(i8,2)({_V},{_V},{_V},{_V},{_U},{_U},{_U},f8)"),
    ("heading", "step", f"i8({_V},{_V},{_V},{_V},f8)"),
    ("heading", "absolute", f"void({_V},{_V},f8,{_V})"),
    ("heading", "period_taken", "f8(f8,f8,i8)"),
    ("heading", "periods_taken", f"void({_V},{_S},f8,{_V})"),
    ("smoother", "forward", f"void({_V},{_V},{_M},{_M},{_V},{_M},{_M},{_M},{_M},{_M},{_V},{_S})"),
    ("smoother", "backward", f"void({_M},{_M},{_M},{_M},{_M},{_V},f8,{_S},{_M},{_M},{_T})"),
    ("smoother", "yaw_pass", f"void({_M},{_M},{_V},{_S},{_M})"),
    ("smoother", "fuse", f"void({_M},{_T},{_M},{_T},{_M})"),
    ("baselines", "madgwick_run", f"void({_V},{_M},{_M},{_V},f8,{_M},{_S})"),
    ("baselines", "mahony_run", f"void({_V},{_V},{_M},{_M},{_V},f8,f8,{_M},{_M},{_S})"),
)


def _export_name(module: str, name: str) -> str:
    return f"{module}__{name}"


def source_id() -> int:
    """A 62-bit digest of every kernel source file (this one included)."""
    h = hashlib.sha256()
    for path in sorted(HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return int.from_bytes(h.digest()[:8], "little") >> 2


def cpu_id() -> int:
    """A 62-bit digest of this machine's CPU model and features, as LLVM sees them."""
    import llvmlite.binding as ll

    text = ll.get_host_cpu_name() + "|" + ll.get_host_cpu_features().flatten()
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 2


def build(output_file: os.PathLike) -> pathlib.Path:
    """Compile :data:`EXPORTS` into the extension module ``output_file`` (its name must be
    ``_aot`` plus the interpreter's extension suffix), for this machine's CPU."""
    from numba.pycc import CC

    output_file = pathlib.Path(output_file)
    cc = CC(MODULE)
    cc.output_dir = str(output_file.parent)
    cc.output_file = output_file.name
    cc.target_cpu = "host"
    cc.verbose = False
    for module, name, sig in EXPORTS:
        fn = getattr(importlib.import_module(f"{__package__}.{module}"), name)
        cc.export(_export_name(module, name), sig)(fn.py_func)
    src, cpu = source_id(), cpu_id()
    cc.export("source_id", "i8()")(lambda: src)
    cc.export("cpu_id", "i8()")(lambda: cpu)
    output_file.parent.mkdir(parents=True, exist_ok=True)
    cc.compile()
    return output_file


def _load():
    if os.environ.get("DCMIMU_JIT", "") not in ("", "0"):
        return None
    try:
        mod = importlib.import_module(f"{__package__}.{MODULE}")
        if mod.source_id() == source_id() and mod.cpu_id() == cpu_id():
            return mod
    except Exception:  # not built, built elsewhere, or not loadable: the JIT it is
        pass
    return None


#: The ahead-of-time module when it is current, else None.
compiled = _load()


def native(dispatcher) -> Callable:
    """The ahead-of-time build of the kernel ``dispatcher`` (one of :data:`EXPORTS`) when it is
    current, else the numba dispatcher itself."""
    if compiled is None:
        return dispatcher
    module = dispatcher.py_func.__module__.rsplit(".", 1)[-1]
    return getattr(compiled, _export_name(module, dispatcher.py_func.__name__))


def active() -> Optional[str]:
    """Path of the ahead-of-time module in use, or None (numba's JIT)."""
    return None if compiled is None else compiled.__file__
