"""Variable tables: one ``fmu_src/<Model>/variables.toml`` per model.

A table is the single source of a model's variables: names, causality, type, unit, start value,
limits, description and the source of each default. Its ``[model]`` section also declares what
the build needs besides the C files: ``resources`` (files of ``fmu_src/<Model>/resources/`` packed
into the FMU) and ``design_file`` (a controller design file, in ``fmu_src/<Model>/``, that sets
array sizes and start values; :mod:`sprayboom.fmubuild.design_file`). A variable may name its
``display_unit`` (one of :data:`sprayboom.fmubuild.units.DISPLAY_UNITS` for its unit). An ``Enumeration``
variable lists its ``items`` (``{name, value, description}``, values consecutive integers) and the
name of its type (``declared_type``); it is stored as an Int32 in C.

For Model Exchange a table declares its continuous states in ``[states.<name>]``, in the order of
the model's state vector (unit, ``nominal`` with its ``source``, description, and optionally
``depends_on``: the states and inputs the state's derivative depends on; without it the
derivative is declared to depend on all of them), and the places where its right-hand side
switches in ``[event_indicators.<name>]`` (a description saying what changes sign, and its unit). Both become
local variables of modelDescription.xml (the states, ``der(<name>)`` and the indicators), with
value references after the other variables. :func:`discover_models` lists the
models, :func:`load_model_table` reads and checks a table; the XML generator, the C generator and
the Python parameter sets all work from the result.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from sprayboom.common.errors import BuildError
from sprayboom.fmubuild.units import DISPLAY_UNITS, UNITS

_SECTIONS = {"parameters": "parameter", "inputs": "input", "outputs": "output"}
_TYPES = ("Float64", "Int32", "Boolean", "String", "Enumeration")
_VARIABILITIES = ("fixed", "tunable", "discrete", "continuous")
_KEYS = {
    "type", "start", "unit", "min", "max", "positive", "description", "source", "variability",
    "depends_on", "dimensions", "capacity", "display_unit", "items", "declared_type",
}
_MODEL_KEYS = {"name", "description", "default_step", "default_stop_time", "sample_period", "resources",
               "design_file"}
_STATE_KEYS = {"unit", "nominal", "description", "source", "depends_on"}
_INDICATOR_KEYS = {"description", "unit"}
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class VariableTableError(BuildError, ValueError):
    """A variable table is malformed; the message names the file and the offending entry."""


@dataclass(frozen=True)
class EnumerationItem:
    """One item of an Enumeration variable's type."""

    name: str
    value: int
    description: str


@dataclass(frozen=True)
class Variable:
    """One FMU variable as declared in a table."""

    name: str
    causality: str  # "parameter", "input" or "output"
    type: str  # "Float64", "Int32", "Boolean" or "String"
    variability: str
    description: str
    start: Any = None  # scalar, or a flat row-major list for arrays; None for outputs
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    positive: bool = False
    source: str | None = None
    depends_on: tuple[str, ...] = ()
    dimensions: tuple[int, ...] = ()
    capacity: int = 0  # String buffer size in bytes, including the terminator
    display_unit: str | None = None  # a name of sprayboom.fmubuild.units.DISPLAY_UNITS[unit]
    items: tuple[EnumerationItem, ...] = ()  # Enumeration: the items of its type
    declared_type: str | None = None  # Enumeration: the name of its type

    @property
    def count(self) -> int:
        """Number of scalar elements (1 for scalars)."""
        n = 1
        for d in self.dimensions:
            n *= d
        return n

    def element_names(self) -> list[str]:
        """FMI 2 structured names of the elements, e.g. ``A[1,1]``, ``A[1,2]`` (one-based)."""
        if not self.dimensions:
            return [self.name]
        if len(self.dimensions) == 1:
            return [f"{self.name}[{i + 1}]" for i in range(self.dimensions[0])]
        rows, cols = self.dimensions
        return [f"{self.name}[{i + 1},{j + 1}]" for i in range(rows) for j in range(cols)]


@dataclass(frozen=True)
class ContinuousState:
    """One continuous state of a model (Model Exchange), as declared in ``[states.<name>]``."""

    name: str
    unit: str
    nominal: float
    description: str
    source: str
    depends_on: tuple[str, ...] | None = None  # None: the derivative depends on every state and input

    @property
    def derivative_name(self) -> str:
        return f"der({self.name})"

    @property
    def derivative_unit(self) -> str:
        return derivative_unit(self.unit)


@dataclass(frozen=True)
class EventIndicator:
    """One event indicator (Model Exchange): where the model's right-hand side switches."""

    name: str
    description: str
    unit: str


def derivative_unit(unit: str) -> str:
    """The unit of a time derivative: ``m`` -> ``m/s``, ``m/s`` -> ``m/s2``."""
    return unit[:-2] + "/s2" if unit.endswith("/s") else unit + "/s"


@dataclass(frozen=True)
class ModelTable:
    """All variables of one model, with value references assigned in table order."""

    name: str
    description: str
    variables: tuple[Variable, ...]
    path: Path
    default_step: float = 1e-3
    default_stop_time: float = 10.0
    sample_period: float | None = None
    value_references: Mapping[str, int] = field(default_factory=dict)
    sizes: Mapping[str, int] = field(default_factory=dict)  # symbolic array dimensions
    resources: tuple[str, ...] = ()  # files of fmu_src/<Model>/resources/ packed into the FMU
    design_file: str | None = None  # default design file (in fmu_src/<Model>/) setting sizes and starts
    states: tuple[ContinuousState, ...] = ()  # Model Exchange: the state vector, in order
    event_indicators: tuple[EventIndicator, ...] = ()
    first_state_vr: int = 0  # states, then their derivatives, then the indicators

    def state_value_reference(self, k: int) -> int:
        return self.first_state_vr + k

    def derivative_value_reference(self, k: int) -> int:
        return self.first_state_vr + len(self.states) + k

    def indicator_value_reference(self, k: int) -> int:
        return self.first_state_vr + 2 * len(self.states) + k

    def variable(self, name: str) -> Variable:
        """The variable called ``name``; KeyError naming the model otherwise."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variable {name!r}")

    def by_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables if v.causality == causality]


def fmu_src_dir() -> Path:
    """The ``fmu_src`` folder: ``$SPRAYBOOM_FMU_SRC`` if set, else the one beside this package
    (the source tree's, or the installed package's: the wheel carries it as package data)."""
    override = os.environ.get("SPRAYBOOM_FMU_SRC")
    path = Path(override) if override else Path(__file__).resolve().parents[1] / "fmu_src"
    if not path.is_dir():
        where = "$SPRAYBOOM_FMU_SRC" if override else "the installed sprayboom package"
        raise BuildError(f"{path} not found: {where} has no fmu_src folder (reinstall sprayboom)")
    return path


def table_path(model: str) -> Path:
    return fmu_src_dir() / model / "variables.toml"


def discover_models() -> tuple[str, ...]:
    """The models of ``fmu_src/``: every folder holding a ``variables.toml``, sorted by name."""
    return tuple(sorted(p.parent.name for p in fmu_src_dir().glob("*/variables.toml")))


def model_header(text: str, path: Path) -> dict[str, Any]:
    """The checked ``[model]`` section of a table's TOML text (what the build reads first)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VariableTableError(f"{path}: not valid TOML: {exc}") from exc
    model = data.get("model")
    if not isinstance(model, dict) or "name" not in model:
        raise _fail(path, "[model]", "the table needs a [model] section with a name")
    unknown = set(model) - _MODEL_KEYS
    if unknown:
        raise _fail(path, "[model]", f"unknown key(s) {sorted(unknown)}")
    resources = model.get("resources", [])
    if not isinstance(resources, list) or not all(isinstance(r, str) and r and "/" not in r for r in resources):
        raise _fail(path, "[model]", "'resources' must be a list of file names in the model's resources/ folder")
    if "design_file" in model and not (isinstance(model["design_file"], str) and model["design_file"]):
        raise _fail(path, "[model]", "'design_file' must be a file name in the model's folder")
    return model


def _fail(path: Path, where: str, message: str) -> VariableTableError:
    return VariableTableError(f"{path}: {where}: {message}")


def _infer_type(path: Path, where: str, start: Any) -> str:
    if isinstance(start, list) and start:
        start = start[0]
    if isinstance(start, bool):
        return "Boolean"
    if isinstance(start, int):
        return "Int32"
    if isinstance(start, float):
        return "Float64"
    if isinstance(start, str):
        return "String"
    raise _fail(path, where, "give 'type' (start value of an unknown kind)")


def _enumeration(path: Path, where: str, entry: Mapping[str, Any]) -> tuple[tuple[EnumerationItem, ...], str]:
    """The checked items and type name of an Enumeration variable. The values must be consecutive
    integers, so that the FMU's range check (min = first, max = last) admits exactly the items."""
    items, declared = entry.get("items"), entry.get("declared_type")
    if not isinstance(declared, str) or not _IDENTIFIER.match(declared):
        raise _fail(path, where, "an Enumeration needs 'declared_type', the name of its type (an identifier)")
    if not isinstance(items, list) or not items:
        raise _fail(path, where, "an Enumeration needs 'items': a list of {name, value, description}")
    out = []
    for item in items:
        if (not isinstance(item, dict) or set(item) != {"name", "value", "description"}
                or not isinstance(item["name"], str) or not _IDENTIFIER.match(item["name"])
                or not isinstance(item["value"], int) or isinstance(item["value"], bool)
                or not isinstance(item["description"], str) or not item["description"]):
            raise _fail(path, where, f"item {item!r}: give name (an identifier), value (an integer) and description")
        out.append(EnumerationItem(item["name"], item["value"], item["description"]))
    values = sorted(i.value for i in out)
    if values != list(range(values[0], values[0] + len(values))):
        raise _fail(path, where, f"the item values {values} must be consecutive integers")
    if len({i.name for i in out}) != len(out):
        raise _fail(path, where, "two items have the same name")
    if "min" in entry or "max" in entry:
        raise _fail(path, where, "an Enumeration takes its range from its items: give no min or max")
    return tuple(sorted(out, key=lambda i: i.value)), declared


def _resolve_dimensions(path: Path, where: str, dims: Any, sizes: Mapping[str, int]) -> tuple[int, ...]:
    if not isinstance(dims, list) or not 1 <= len(dims) <= 2:
        raise _fail(path, where, "'dimensions' must be a list of one or two sizes")
    out = []
    for d in dims:
        if isinstance(d, str):
            if d not in sizes:
                raise _fail(path, where, f"dimension {d!r} is not known at build time")
            d = sizes[d]
        if not isinstance(d, int) or isinstance(d, bool) or d < 1:
            raise _fail(path, where, f"dimension {d!r} must be a positive integer")
        out.append(d)
    return tuple(out)


def _variable(path: Path, section: str, name: str, entry: Mapping[str, Any],
              sizes: Mapping[str, int], starts: Mapping[str, Any]) -> Variable:
    where = f"[{section}.{name}]"
    if not _IDENTIFIER.match(name):
        raise _fail(path, where, "a variable name must be a C identifier")
    unknown = set(entry) - _KEYS
    if unknown:
        raise _fail(path, where, f"unknown key(s) {sorted(unknown)}")
    causality = _SECTIONS[section]
    start = starts.get(name, entry.get("start"))
    vtype = entry.get("type") or (_infer_type(path, where, start) if start is not None else "Float64")
    if vtype not in _TYPES:
        raise _fail(path, where, f"type {vtype!r} is not one of {_TYPES}")
    if vtype == "Float64" and isinstance(start, int) and not isinstance(start, bool):
        start = float(start)
    if (vtype == "Enumeration") != ("items" in entry or "declared_type" in entry):
        raise _fail(path, where, "'items' and 'declared_type' belong to an Enumeration, and an Enumeration needs them")
    items, declared = _enumeration(path, where, entry) if vtype == "Enumeration" else ((), None)
    minimum = items[0].value if items else entry.get("min")
    maximum = items[-1].value if items else entry.get("max")
    if items and start is not None and start not in [i.value for i in items]:
        raise _fail(path, where, f"start {start!r} is not the value of one of the items")
    dims = _resolve_dimensions(path, where, entry["dimensions"], sizes) if "dimensions" in entry else ()
    if causality == "output":
        if start is not None:
            raise _fail(path, where, "an output has no start value (initial = calculated)")
    elif start is None:
        start = {"Float64": 0.0, "Int32": 0, "Boolean": False, "String": "",
                 "Enumeration": items[0].value if items else 0}[vtype]
    if dims and causality != "output":
        n = 1
        for d in dims:
            n *= d
        if isinstance(start, (int, float)) and not isinstance(start, bool):
            start = [float(start)] * n
        if not isinstance(start, list) or len(start) != n:
            raise _fail(path, where, f"start must have {n} elements for dimensions {dims}")
    default_variability = {"parameter": "fixed", "input": "continuous" if vtype == "Float64" else "discrete",
                           "output": "continuous" if vtype == "Float64" else "discrete"}[causality]
    variability = entry.get("variability", default_variability)
    if variability not in _VARIABILITIES:
        raise _fail(path, where, f"variability {variability!r} is not one of {_VARIABILITIES}")
    unit = entry.get("unit")
    if unit is not None and unit not in UNITS:
        raise _fail(path, where, f"unit {unit!r} is not defined in fmubuild/units.py")
    if unit is not None and vtype != "Float64":
        raise _fail(path, where, f"only a Float64 variable has a unit (this one is {vtype})")
    display_unit = entry.get("display_unit")
    if display_unit is not None and display_unit not in DISPLAY_UNITS.get(unit, {}):
        raise _fail(path, where, f"display unit {display_unit!r} is not defined for unit {unit!r} in "
                                 f"fmubuild/units.py (defined: {sorted(DISPLAY_UNITS.get(unit, {}))})")
    description = entry.get("description")
    if not description:
        raise _fail(path, where, "a description is required")
    if causality == "parameter" and not entry.get("source"):
        raise _fail(path, where, "a parameter must state the source of its default ('source')")
    depends_on = tuple(entry.get("depends_on", ()))
    capacity = int(entry.get("capacity", 4096 if vtype == "String" else 0))
    _check_limits(path, where, vtype, entry, start, " (from the design file)" if name in starts else "")
    return Variable(
        name=name, causality=causality, type=vtype, variability=variability, description=description,
        start=start, unit=unit, min=minimum, max=maximum,
        positive=bool(entry.get("positive", False)), source=entry.get("source"),
        depends_on=depends_on, dimensions=dims, capacity=capacity, display_unit=display_unit,
        items=items, declared_type=declared,
    )


def _check_limits(path: Path, where: str, vtype: str, entry: Mapping[str, Any], start: Any, origin: str) -> None:
    """min, max and positive are declarations the FMU enforces (and states in modelDescription.xml):
    numbers of a numeric variable, min <= max, and the start value obeys them."""
    lo, hi, positive = entry.get("min"), entry.get("max"), bool(entry.get("positive", False))
    for key, bound in (("min", lo), ("max", hi)):
        if bound is None:
            continue
        if vtype not in ("Float64", "Int32"):
            raise _fail(path, where, f"'{key}' is only for Float64 and Int32 variables, not {vtype}")
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound):
            raise _fail(path, where, f"'{key}' = {bound!r} must be a finite number")
    if lo is not None and hi is not None and not lo <= hi:
        raise _fail(path, where, f"min = {lo!r} is above max = {hi!r}")
    if positive and hi is not None and hi <= 0:
        raise _fail(path, where, f"positive = true, but max = {hi!r}")
    if start is None or vtype not in ("Float64", "Int32"):
        return
    for value in start if isinstance(start, list) else [start]:
        if lo is not None and value < lo:
            raise _fail(path, where, f"start {value!r}{origin} is below min = {lo!r}")
        if hi is not None and value > hi:
            raise _fail(path, where, f"start {value!r}{origin} is above max = {hi!r}")
        if positive and not value > 0:
            raise _fail(path, where, f"start {value!r}{origin} must be > 0 (positive = true)")


def parse_model_table(text: str, path: Path, sizes: Mapping[str, int] | None = None,
                      starts: Mapping[str, Any] | None = None) -> ModelTable:
    """Parse and check the TOML text of a table.

    Parameters
    ----------
    text, path : the TOML text and the file it came from (for messages)
    sizes : values of symbolic array dimensions (e.g. the controller's state count)
    starts : start values that replace the table's (e.g. the controller's matrices)
    """
    sizes = sizes or {}
    starts = starts or {}
    model = model_header(text, path)
    data = tomllib.loads(text)
    extra = set(data) - set(_SECTIONS) - {"model", "states", "event_indicators"}
    if extra:
        raise _fail(path, "top level", f"unknown section(s) {sorted(extra)}")
    variables: list[Variable] = []
    for section in data:
        if section in ("model", "states", "event_indicators"):
            continue
        for name, entry in data[section].items():
            variables.append(_variable(path, section, name, entry, sizes, starts))
    names = [v.name for v in variables]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise _fail(path, "variables", f"duplicate names {sorted(duplicates)}")
    declared: dict[str, Variable] = {}
    for v in variables:
        if v.declared_type and declared.setdefault(v.declared_type, v).items != v.items:
            raise _fail(path, f"[{v.causality}s.{v.name}]",
                        f"type {v.declared_type} is declared with other items by {declared[v.declared_type].name}")
    inputs = {v.name for v in variables if v.causality == "input"}
    for v in variables:
        bad = [d for d in v.depends_on if d not in inputs]
        if bad:
            raise _fail(path, f"[outputs.{v.name}]", f"depends_on names {bad}, which are not inputs")
    vrs: dict[str, int] = {}
    next_vr = 1  # FMI 3 keeps 0 for the independent variable time
    for v in variables:
        vrs[v.name] = next_vr
        next_vr += v.count  # FMI 2 gives each element its own value reference
    states = _states(path, data.get("states", {}), variables)
    indicators = _indicators(path, data.get("event_indicators", {}), variables, states)
    return ModelTable(
        name=model["name"], description=" ".join(model.get("description", "").split()),
        variables=tuple(variables), path=path,
        default_step=float(model.get("default_step", 1e-3)),
        default_stop_time=float(model.get("default_stop_time", 10.0)),
        sample_period=model.get("sample_period"), value_references=vrs, sizes=dict(sizes),
        resources=tuple(model.get("resources", ())), design_file=model.get("design_file"),
        states=states, event_indicators=indicators, first_state_vr=next_vr,
    )


def _states(path: Path, section: Mapping[str, Any], variables: list[Variable]) -> tuple[ContinuousState, ...]:
    """The checked ``[states]``: units, a positive nominal with its source, dependencies that name
    states or inputs, names that are no other variable's."""
    taken = {v.name for v in variables}
    inputs = {v.name for v in variables if v.causality == "input"}
    out = []
    for name, entry in section.items():
        where = f"[states.{name}]"
        if not _IDENTIFIER.match(name) or name in taken:
            raise _fail(path, where, "a state's name must be an identifier that no variable has")
        unknown = set(entry) - _STATE_KEYS
        if unknown:
            raise _fail(path, where, f"unknown key(s) {sorted(unknown)}")
        unit = entry.get("unit")
        if unit not in UNITS or derivative_unit(unit) not in UNITS:
            raise _fail(path, where, f"unit {unit!r} (and its derivative's {derivative_unit(str(unit))!r}) must be "
                                     "defined in fmubuild/units.py")
        nominal = entry.get("nominal")
        if isinstance(nominal, bool) or not isinstance(nominal, (int, float)) or not (math.isfinite(nominal)
                                                                                      and nominal > 0):
            raise _fail(path, where, f"nominal = {nominal!r} must be a finite number > 0")
        if not entry.get("description") or not entry.get("source"):
            raise _fail(path, where, "a state needs a description and the source of its nominal ('source')")
        taken.add(name)
        deps = entry.get("depends_on")
        out.append(ContinuousState(name, unit, float(nominal), entry["description"], entry["source"],
                                   None if deps is None else tuple(deps)))
    names = {s.name for s in out}
    for s in out:
        bad = [d for d in s.depends_on or () if d not in names | inputs]
        if bad:
            raise _fail(path, f"[states.{s.name}]", f"depends_on names {bad}, which are neither states nor inputs")
    return tuple(out)


def _indicators(path: Path, section: Mapping[str, Any], variables: list[Variable],
                states: tuple[ContinuousState, ...]) -> tuple[EventIndicator, ...]:
    taken = {v.name for v in variables} | {s.name for s in states}
    out = []
    for name, entry in section.items():
        where = f"[event_indicators.{name}]"
        if not _IDENTIFIER.match(name) or name in taken:
            raise _fail(path, where, "an event indicator's name must be an identifier that no variable or state has")
        if set(entry) - _INDICATOR_KEYS or not entry.get("description") or entry.get("unit") not in UNITS:
            raise _fail(path, where, "an event indicator has a description (what changes sign) and a unit of "
                                     "fmubuild/units.py, and nothing else")
        taken.add(name)
        out.append(EventIndicator(name, entry["description"], entry["unit"]))
    return tuple(out)


def load_model_table(model: str, sizes: Mapping[str, int] | None = None,
                     starts: Mapping[str, Any] | None = None) -> ModelTable:
    """Read ``fmu_src/<model>/variables.toml``; see :func:`parse_model_table`."""
    path = table_path(model)
    return parse_model_table(path.read_text(encoding="utf-8"), path, sizes, starts)
