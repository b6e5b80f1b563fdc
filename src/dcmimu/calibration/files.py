"""Calibration files: JSON, versioned, units recorded.

::

    {"format": "dcmimu-calibration", "version": 1,
     "units": {"gyr": "rad/s", "acc": "m/s^2", "temperature": "degC"},
     "model": "calibrated = (measured - bias(T)) / gain(T); bias(T) = bias_slope*T + bias_offset; ...",
     "gyr": {"bias_slope": [3], "bias_offset": [3], "gain_slope": [3], "gain_offset": [3]},
     "acc": {...},
     "mag": {"hard_iron": [3], "soft_iron": [[3], [3], [3]], "field_uT": 48.0},   (optional)
     "fitted_from": {...}}

Version 2 added the optional magnetometer part (units µT; calibrated = soft_iron ·
(measured − hard_iron)); version 1 files still load.

A file whose units are not the SI units dcmimu works in is refused rather than guessed at.
"""

from __future__ import annotations

import json
import pathlib
from typing import Union

import numpy as np

from dcmimu.calibration.model import Calibration, MagCalibration, SensorCalibration
from dcmimu.errors import InputError

FORMAT = "dcmimu-calibration"
VERSION = 2
READS = (1, 2)
UNITS = {"gyr": "rad/s", "acc": "m/s^2", "temperature": "degC", "mag": "uT"}
MODEL = ("calibrated = (measured - bias(T)) / gain(T); bias(T) = bias_slope*T + bias_offset; "
         "gain(T) = gain_slope*T + gain_offset; T in degC (smoothed)")
KEYS = ("bias_slope", "bias_offset", "gain_slope", "gain_offset")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def to_dict(cal: Calibration) -> dict:
    d = {"format": FORMAT, "version": VERSION, "units": dict(UNITS), "model": MODEL}
    for s in ("gyr", "acc"):
        sc = getattr(cal, s)
        d[s] = {k: list(getattr(sc, k)) for k in KEYS}
    if cal.mag is not None:
        d["mag"] = {"hard_iron": list(cal.mag.hard_iron), "soft_iron": [list(r) for r in cal.mag.soft_iron],
                    "field_uT": cal.mag.field_uT}
    d["fitted_from"] = _jsonable(cal.fitted_from)
    return d


def from_dict(d: dict, source: str = "calibration") -> Calibration:
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError(f"{source}: not a dcmimu calibration file (format {FORMAT!r} expected)")
    if d.get("version") not in READS:
        raise InputError(f"{source}: calibration file version {d.get('version')!r}; this dcmimu reads versions "
                         f"{', '.join(map(str, READS))}")
    units = d.get("units", {})
    for k, u in UNITS.items():
        if k == "mag" and "mag" not in d:
            continue
        if units.get(k) != u:
            raise InputError(f"{source}: the {k} part is in {units.get(k)!r}, but dcmimu works in {u}; "
                             "refit the calibration on data converted to SI units")
    out = {}
    for s in ("gyr", "acc"):
        part = d.get(s)
        if not isinstance(part, dict) or any(k not in part for k in KEYS):
            raise InputError(f"{source}: the {s} section needs {', '.join(KEYS)} (3 numbers each)")
        out[s] = SensorCalibration(**{k: part[k] for k in KEYS})
    mag = None
    if "mag" in d:
        part = d["mag"]
        if not isinstance(part, dict) or any(k not in part for k in ("hard_iron", "soft_iron")):
            raise InputError(f"{source}: the mag section needs hard_iron (3 numbers) and soft_iron (3×3)")
        try:
            mag = MagCalibration(part["hard_iron"], part["soft_iron"], part.get("field_uT", 50.0))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{source}: mag section: {exc}") from None
    return Calibration(out["gyr"], out["acc"], d.get("fitted_from", {}), mag)


def save(cal: Calibration, path: Union[str, pathlib.Path]) -> None:
    pathlib.Path(path).write_text(json.dumps(to_dict(cal), indent=1), encoding="utf-8")


def load(path: Union[str, pathlib.Path]) -> Calibration:
    p = pathlib.Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON ({exc})") from None
    return from_dict(d, str(p))
