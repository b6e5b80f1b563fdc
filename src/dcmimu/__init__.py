"""dcmimu: attitude and gyroscope-bias estimation from 6-axis IMUs (DCM-IMU, Hyyti & Visala 2015).

>>> import dcmimu
>>> res = dcmimu.estimate(gyr, acc, rate=200.0)          # doctest: +SKIP
>>> res.roll, res.pitch, res.yaw, res.quat, res.bias      # doctest: +SKIP
"""

from dcmimu.errors import DcmimuWarning, InputError, UnitsWarning
from dcmimu.filter import DCMIMU, FilterState, Result, estimate
from dcmimu.params import Params

__version__ = "0.1.0"

__all__ = ["DCMIMU", "DcmimuWarning", "FilterState", "InputError", "Params", "Result",
           "UnitsWarning", "estimate", "__version__"]
