"""A co-simulation system: components (FMUs with parameter values) and connections.

One :class:`System` is what the master runs and what the SSP writer writes; it is built in
Python (:func:`boom_suspension`) or read from an SSP file (:func:`sprayboom.cosim.ssp.read_ssp`).
:func:`check_system` validates it against the FMUs' model descriptions before anything runs,
with messages naming the culprit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from sprayboom.common.errors import SystemDescriptionError
from sprayboom.common.values import parse_value
from sprayboom.cosim.units import connection_transform, fmu_units
from sprayboom.cosim.variables import FmuVariable, describe_fmu


@dataclass(frozen=True)
class ComponentSpec:
    """One FMU in a system: its instance name, file and parameter values."""

    name: str
    fmu: Path
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """A connection with SSP 1.0's semantics; names are ``Component.variable``.

    The source's value is converted from its unit into the target's (the FMUs' unit definitions;
    units of different base units are refused), then ``target = factor * value + offset`` (the
    linear transformation) applies on top. With ``suppress_unit_conversion`` the transformation
    applies instead of the conversion (``target = factor * source + offset``), as
    ``suppressUnitConversion="true"`` does in an SSP file. :func:`connection_map` gives the
    resulting factor and offset.
    """

    source: str
    target: str
    factor: float = 1.0
    offset: float = 0.0
    suppress_unit_conversion: bool = False

    def __post_init__(self) -> None:
        for name in (self.source, self.target):
            if "." not in name:
                raise SystemDescriptionError(f"connection end {name!r} must be 'Component.variable'")

    @property
    def source_component(self) -> str:
        return self.source.split(".", 1)[0]

    @property
    def source_variable(self) -> str:
        return self.source.split(".", 1)[1]

    @property
    def target_component(self) -> str:
        return self.target.split(".", 1)[0]

    @property
    def target_variable(self) -> str:
        return self.target.split(".", 1)[1]


@dataclass(frozen=True)
class System:
    name: str
    components: tuple[ComponentSpec, ...]
    connections: tuple[Connection, ...]
    step_size: float | None = None  # default communication step [s]
    stop_time: float | None = None  # default stop time [s]

    def component(self, name: str) -> ComponentSpec:
        for c in self.components:
            if c.name == name:
                return c
        raise SystemDescriptionError(f"system {self.name!r} has no component {name!r} "
                                     f"(components: {', '.join(c.name for c in self.components)})")

    def with_parameters(self, values: Mapping[str, Any]) -> "System":
        """A copy with ``Component.parameter`` values set (unknown components raise)."""
        updated = {c.name: dict(c.parameters) for c in self.components}
        for key, value in values.items():
            if "." not in key:
                raise SystemDescriptionError(f"parameter {key!r} must be given as 'Component.variable'")
            comp, var = key.split(".", 1)
            self.component(comp)
            updated[comp][var] = value
        return System(self.name, tuple(ComponentSpec(c.name, c.fmu, updated[c.name]) for c in self.components),
                      self.connections, self.step_size, self.stop_time)

    def with_component(self, spec: ComponentSpec, rename: Mapping[str, str] | None = None) -> "System":
        """Replace the component of the same name by ``spec``; ``rename`` maps this system's
        variable names of that component to the new FMU's names (e.g. a foreign tractor)."""
        rename = rename or {}
        self.component(spec.name)
        comps = tuple(spec if c.name == spec.name else c for c in self.components)

        def end(name: str) -> str:
            comp, var = name.split(".", 1)
            return f"{comp}.{rename.get(var, var)}" if comp == spec.name else name

        conns = tuple(Connection(end(c.source), end(c.target), c.factor, c.offset, c.suppress_unit_conversion)
                      for c in self.connections)
        return System(self.name, comps, conns, self.step_size, self.stop_time)


def model_variables(fmu: Path) -> dict[str, FmuVariable]:
    """The variables of an FMU by name, read from its modelDescription.xml."""
    return describe_fmu(fmu).variables


def connection_map(system: System, conn: Connection,
                   variables: Mapping[str, Mapping[str, FmuVariable]]) -> tuple[float, float]:
    """(factor, offset) with ``target = factor * source + offset`` for ``conn``: the conversion
    between the two ends' declared units (each FMU's unit definitions), then the connection's
    linear transformation (see :class:`Connection`). SystemDescriptionError naming the connection
    where the units cannot convert."""
    source = variables[conn.source_component][conn.source_variable]
    target = variables[conn.target_component][conn.target_variable]
    own = {end: fmu_units(system.component(end).fmu) for end in (conn.source_component, conn.target_component)}
    definitions = {}
    for unit, first, second in ((source.unit, conn.source_component, conn.target_component),
                                (target.unit, conn.target_component, conn.source_component)):
        if unit and (unit in own[first] or unit in own[second]):
            definitions[unit] = own[first].get(unit) or own[second][unit]
    return connection_transform(conn.factor, conn.offset, conn.suppress_unit_conversion, source.unit, target.unit,
                                definitions, f"connection {conn.source} -> {conn.target}")


def check_system(system: System) -> dict[str, dict[str, FmuVariable]]:
    """Validate components, parameters and connections; returns each component's variables.

    Raises
    ------
    SystemDescriptionError
        for a missing FMU file, duplicate component, unknown component or variable, a
        connection into a non-input or from a non-output, an input driven twice, or declared units
        that do not convert into each other (:func:`connection_map`).
    """
    names = [c.name for c in system.components]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise SystemDescriptionError(f"system {system.name!r}: duplicate component names {sorted(duplicates)}")
    variables = {c.name: model_variables(c.fmu) for c in system.components}
    for c in system.components:
        for p, value in c.parameters.items():
            if p not in variables[c.name]:
                raise SystemDescriptionError(f"component {c.name} ({Path(c.fmu).name}) has no variable {p!r} to set")
            v = variables[c.name][p]
            sequence = hasattr(value, "__len__") and not isinstance(value, (str, bytes))
            for item in (value if sequence else [value]):
                parse_value(item, v.type, f"{c.name}.{p}", items=v.item_values)
    driven: dict[str, str] = {}
    for conn in system.connections:
        ends = []
        for role, comp, var in (("source", conn.source_component, conn.source_variable),
                                ("target", conn.target_component, conn.target_variable)):
            if comp not in variables:
                raise SystemDescriptionError(f"connection {conn.source} -> {conn.target}: unknown component {comp!r}")
            if var not in variables[comp]:
                raise SystemDescriptionError(f"connection {conn.source} -> {conn.target}: component {comp} "
                                             f"({Path(system.component(comp).fmu).name}) has no variable {var!r}")
            ends.append(variables[comp][var])
        source, target = ends
        if source.causality != "output":
            raise SystemDescriptionError(f"connection {conn.source} -> {conn.target}: {conn.source} is not an output")
        if target.causality != "input":
            raise SystemDescriptionError(f"connection {conn.source} -> {conn.target}: {conn.target} is not an input")
        if conn.target in driven:
            raise SystemDescriptionError(f"input {conn.target} is driven twice: by {driven[conn.target]} and {conn.source}")
        driven[conn.target] = conn.source
        if source.type not in ("Real", "Float64") or target.type not in ("Real", "Float64"):
            raise SystemDescriptionError(f"connection {conn.source} -> {conn.target}: only real variables can be "
                                         f"connected ({source.type} -> {target.type})")
        connection_map(system, conn, variables)  # units that convert (an end without a unit is not checked)
    return variables
