"""The BoomPlant parameter set: names, defaults, units and sources from the FMU's variable table.

A parameter set is a plain ``dict`` of name to value. :func:`default_parameters` gives the
defaults; :func:`check_parameters` validates names, types and ranges exactly as the FMU will;
:func:`load_parameters` / :func:`save_parameters` read and write JSON or TOML files in which a
value is either bare (``F_coulomb = 200.0``) or carries its unit
(``F_coulomb = {value = 200.0, unit = "N"}``), the unit then being checked.
"""

from __future__ import annotations

import json
import math
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import tomli_w

from sprayboom.common.errors import ModelError
from sprayboom.fmubuild.variables import ModelTable, Variable, load_model_table

MODEL = "BoomPlant"


class ParameterError(ModelError):
    """A parameter name, value, unit or file is wrong; the message names it."""


@lru_cache(maxsize=1)
def plant_table() -> ModelTable:
    """The BoomPlant variable table (fmu_src/BoomPlant/variables.toml)."""
    return load_model_table(MODEL)


def parameter_variables() -> dict[str, Variable]:
    return {v.name: v for v in plant_table().by_causality("parameter")}


def default_parameters() -> dict[str, Any]:
    """All BoomPlant parameters at their defaults."""
    return {name: v.start for name, v in parameter_variables().items()}


def _check_value(v: Variable, value: Any, origin: str) -> Any:
    where = f"{origin}{v.name}"
    if v.type == "Boolean":
        if not isinstance(value, bool):
            raise ParameterError(f"{where} = {value!r} must be true or false")
        return value
    if v.type == "Int32":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{where} = {value!r} must be an integer")
    elif v.type == "Float64":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{where} = {value!r} must be a number [{v.unit or '1'}]")
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"{where} = {value!r} is not a finite number")
    if v.positive and not value > 0:
        raise ParameterError(f"{where} = {value!r} must be > 0 [{v.unit or '1'}]")
    if v.min is not None and value < v.min:
        raise ParameterError(f"{where} = {value!r} is below its minimum {v.min} [{v.unit or '1'}]")
    if v.max is not None and value > v.max:
        raise ParameterError(f"{where} = {value!r} is above its maximum {v.max} [{v.unit or '1'}]")
    return value


def check_parameters(values: Mapping[str, Any], origin: str = "") -> dict[str, Any]:
    """Validate a (partial) parameter set; returns it with numbers as floats.

    Raises
    ------
    ParameterError
        naming the unknown parameter or the value that breaks its rule
    """
    known = parameter_variables()
    checked = {}
    for name, value in values.items():
        if name not in known:
            raise ParameterError(f"{origin}{name!r} is not a BoomPlant parameter")
        checked[name] = _check_value(known[name], value, origin)
    return checked


def load_parameters(path: str | Path) -> dict[str, Any]:
    """Read a parameter file (``.json`` or ``.toml``) and return the validated overrides.

    The file holds a ``parameters`` table (or is one); each entry is a bare value or
    ``{value, unit}``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}") from exc
    try:
        if path.suffix == ".json":
            data = json.loads(text)
        elif path.suffix == ".toml":
            data = tomllib.loads(text)
        else:
            raise ParameterError(f"{path}: parameter files are .json or .toml")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{path}: not valid {path.suffix[1:].upper()}: {exc}") from exc
    table = data.get("parameters", data) if isinstance(data, dict) else None
    if not isinstance(table, dict):
        raise ParameterError(f"{path}: expected a table of parameters")
    known = parameter_variables()
    values = {}
    for name, entry in table.items():
        if name == "model":
            continue
        if isinstance(entry, dict):
            if "value" not in entry:
                raise ParameterError(f"{path}: {name}: an entry with a unit needs a 'value'")
            unit = entry.get("unit")
            expected = known[name].unit if name in known else None
            if name in known and unit is not None and unit != (expected or "1"):
                raise ParameterError(f"{path}: {name} is given in {unit!r}, but its unit is {expected or '1'!r}")
            entry = entry["value"]
        values[name] = entry
    return check_parameters(values, origin=f"{path}: ")


def save_parameters(path: str | Path, values: Mapping[str, Any]) -> Path:
    """Write a parameter set with units (``.json`` or ``.toml``); returns the path."""
    path = Path(path)
    checked = check_parameters(values)
    known = parameter_variables()
    table = {name: {"value": value, "unit": known[name].unit or "1"} for name, value in checked.items()}
    document = {"model": MODEL, "parameters": table}
    if path.suffix == ".json":
        path.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    elif path.suffix == ".toml":
        path.write_text(tomli_w.dumps(document), encoding="utf-8")
    else:
        raise ParameterError(f"{path}: parameter files are .json or .toml")
    return path


def linear_configuration() -> dict[str, Any]:
    """Overrides that make the plant linear about rest.

    Friction off (seal, its pressure dependence, sledge, joint), no dither effect, limits off (pressure, flow, pump,
    relief, cavitation, sensor ranges), no sensor noise, and a symmetric cylinder
    (``d_rod = 0``): the signed valve command pressurises the bore side for one sign and the
    rod side for the other, so unequal areas make a kink at zero command that no small signal
    avoids.
    """
    return {
        "F_coulomb": 0.0, "mu_seal": 0.0, "F_sledge": 0.0, "M_joint": 0.0,
        "dither_factor": 1.0, "limits_enabled": False, "noise_rms": 0.0, "d_rod": 0.0,
    }
