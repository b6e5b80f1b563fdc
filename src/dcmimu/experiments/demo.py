"""The shipped sample recording and the demo run on it."""

from __future__ import annotations

import pathlib
import re
from dataclasses import dataclass
from importlib import resources

from dcmimu.experiments.metrics import Errors, rmse
from dcmimu.filter import Result, estimate
from dcmimu.io import Recording, read
from dcmimu.params import Params

SAMPLE_NAME = "broad_02_excerpt.h5"
CREDIT = ("Data: BROAD trial 02 (excerpt), Laidig et al., Data 6(7), 2021, "
          "doi:10.3390/data6070072, CC BY 4.0")
#: Attribution for figures made from BROAD trials (names like ``02_undisturbed_slow_rotation_B``).
BROAD_CREDIT = CREDIT.replace("trial 02 (excerpt)", "trials")
BROAD_NAME = re.compile(r"^\d\d_(undisturbed|disturbed)_")


def credit_for(trial_names) -> str:
    """The BROAD attribution when every name is a BROAD trial name, else an empty string."""
    names = list(trial_names)
    return BROAD_CREDIT if names and all(BROAD_NAME.match(n) for n in names) else ""


def sample_path() -> pathlib.Path:
    """Path of the sample recording shipped inside the package (BROAD excerpt, CC BY 4.0)."""
    return pathlib.Path(str(resources.files("dcmimu") / "data" / SAMPLE_NAME))


def load_sample() -> Recording:
    """The shipped sample: 55 s of BROAD trial 02 with its optical reference."""
    return read(sample_path())


@dataclass(frozen=True)
class DemoRun:
    recording: Recording
    results: dict[str, Result]
    errors: dict[str, Errors]


def run_demo(progress=None) -> DemoRun:
    """Run ``Params()``, ``Params.paper()`` and ``Params()`` with the magnetometer on the sample;
    errors over its movement phase (the heading of the first two after removing its offset at
    the start, the third's absolute)."""
    rec = load_sample()
    results, errors = {}, {}
    for name, params in (("default", Params()), ("paper", Params.paper())):
        res = estimate(rec.gyr, rec.acc, params=params, progress=progress, **rec.timing())
        results[name] = res
        errors[name] = rmse(res.quat, rec.ref_quat, rec.movement)
    if rec.mag is not None:  # with the magnetometer: the heading is absolute, compared without an offset
        res = estimate(rec.gyr, rec.acc, mag=rec.mag, **rec.timing())
        results["default+mag"] = res
        errors["default+mag"] = rmse(res.quat, rec.ref_quat, rec.movement, remove_heading="none")
    return DemoRun(rec, results, errors)
