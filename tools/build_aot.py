"""Rebuild the ahead-of-time kernels in place (src/dcmimu/_kernels/_aot*.so) after editing
a kernel in a development checkout; ``pip install -e .`` does the same as part of the install.

    python tools/build_aot.py
"""

import os
import sys
import sysconfig
import tempfile
import time

os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="dcmimu-build-"))

from dcmimu._kernels import aot  # noqa: E402

t = time.perf_counter()
out = aot.build(aot.HERE / (aot.MODULE + sysconfig.get_config_var("EXT_SUFFIX")))
print(f"built {out} in {time.perf_counter() - t:.0f} s", file=sys.stderr)
