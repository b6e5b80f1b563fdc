"""dcmimu: attitude and gyroscope-bias estimation from 6-axis IMUs (DCM-IMU, Hyyti & Visala 2015).

>>> import dcmimu
>>> res = dcmimu.estimate(gyr, acc, rate=200.0)          # doctest: +SKIP
>>> res.roll, res.pitch, res.yaw, res.quat, res.bias      # doctest: +SKIP
>>> res = dcmimu.estimate(gyr, acc, rate=200.0, mag=mag)  # absolute heading   # doctest: +SKIP
"""

from dcmimu.errors import DcmimuWarning, InputError, TimingWarning, UnitsWarning
from dcmimu.filter import DCMIMU, FilterState, Result, estimate
from dcmimu.heading import HeadingParams
from dcmimu.params import BiasHold, GyrScale, LowPass, MotionBias, Params, Rest, SlowInnovation, SlowTurn, Start, Sustained

__version__ = "0.1.0"

#: Subpackages loaded on first use (``dcmimu.baselines.madgwick(...)`` works after a plain
#: ``import dcmimu``, without paying for matplotlib or h5py up front).
_LAZY = ("baselines", "batch", "calibration", "experiments", "io", "orientation", "simulate")


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f"dcmimu.{name}")
    raise AttributeError(f"module 'dcmimu' has no attribute {name!r}")

__all__ = ["BiasHold", "DCMIMU", "DcmimuWarning", "FilterState", "GyrScale", "HeadingParams", "InputError",
           "LowPass", "MotionBias", "Params", "Rest", "Result", "SlowInnovation", "SlowTurn", "Start", "Sustained", "TimingWarning", "UnitsWarning",
           "estimate", "__version__"]
