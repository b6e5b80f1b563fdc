"""Build step: compile the filter kernels ahead of time (see src/dcmimu/_kernels/aot.py).

Everything else about the package is in pyproject.toml. The extension ``dcmimu._kernels._aot``
is compiled by numba.pycc for this machine's CPU (about a minute). If that fails (no C compiler,
say) the package installs without it and numba compiles the kernels on first use instead;
``DCMIMU_NO_AOT=1`` skips the step on purpose.
"""

import importlib
import os
import pathlib
import sys
import tempfile
import types

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

AOT = "dcmimu._kernels._aot"
BUILD_ERROR = "_aot_build_error.txt"
SRC = pathlib.Path(__file__).resolve().parent / "src"


def _kernel_modules():
    """Import dcmimu._kernels from the source tree without dcmimu/__init__.py (whose
    dependencies the build environment does not have)."""
    pkg = types.ModuleType("dcmimu")
    pkg.__path__ = [str(SRC / "dcmimu")]
    sys.modules.setdefault("dcmimu", pkg)
    return importlib.import_module("dcmimu._kernels.aot")


class BuildKernels(build_ext):
    def build_extension(self, ext):
        if ext.name != AOT:
            return super().build_extension(ext)
        if os.environ.get("DCMIMU_NO_AOT", "") not in ("", "0"):
            print("dcmimu: DCMIMU_NO_AOT is set: the kernels will compile on first use", file=sys.stderr)
            return
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        print("dcmimu: compiling the filter kernels ahead of time (about a minute)", file=sys.stderr)
        # numba's own cache of this build stays out of the source tree
        os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="dcmimu-build-"))
        # why the last build failed, kept beside the kernel sources (tests/test_aot.py reports it)
        failed = SRC / "dcmimu" / "_kernels" / BUILD_ERROR
        try:
            _kernel_modules().build(target)
            failed.unlink(missing_ok=True)
        except Exception as exc:  # the package works without it: numba compiles on first use
            print(f"dcmimu: the ahead-of-time build failed ({type(exc).__name__}: {exc}); the kernels "
                  "will compile on first use instead", file=sys.stderr)
            failed.write_text(f"{type(exc).__name__}: {exc}\n", encoding="utf-8")


setup(ext_modules=[Extension(AOT, sources=[], optional=True)], cmdclass={"build_ext": BuildKernels})
