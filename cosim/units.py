"""Units as SSP 1.0 and FMI define them, and the conversions between them.

A unit is its exponents of the SI base units (kg, m, s, A, K, mol, cd, rad) with a factor and an
offset: ``value_SI = factor * value + offset``. Two units convert into each other when their
exponents are equal; their definitions come from an SSP file (``ssc:Unit``) or an FMU's
UnitDefinitions. A connection converts its source's unit into its target's automatically and
then applies its linear transformation, or applies only the transformation where it suppresses
unit conversion (SSP 1.0, SystemStructureCommon.xsd, ``LinearTransformation`` and
``suppressUnitConversion``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from sprayboom.common.errors import SystemDescriptionError
from sprayboom.cosim.variables import describe_fmu

#: SI base units in the order of :attr:`Unit.exponents` (FMI's BaseUnit attributes)
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit: SI base exponents (in :data:`BASE_UNITS` order), value_SI = factor * value + offset."""

    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0

    def describe(self) -> str:
        """The base units with their exponents, e.g. ``m s-1`` (``1`` for none)."""
        return " ".join(f"{b}{e if e != 1 else ''}" for b, e in zip(BASE_UNITS, self.exponents) if e) or "1"


def fmu_units(fmu: str | Path) -> dict[str, Unit]:
    """The units an FMU defines (UnitDefinitions with a BaseUnit), by name."""
    units = {}
    for u in describe_fmu(fmu).model_description.unitDefinitions:
        b = u.baseUnit
        if b is not None:
            units[u.name] = Unit(tuple(int(getattr(b, k) or 0) for k in BASE_UNITS), float(b.factor or 1.0),
                                 float(b.offset or 0.0))
    return units


def conversion(unit: str, target: str, definitions: Mapping[str, Unit], where: str) -> tuple[float, float]:
    """(factor, offset) with ``value in target = factor * value in unit + offset``.

    Raises
    ------
    SystemDescriptionError
        naming ``where`` when a unit has no definition or the two measure different things
        (different base-unit exponents)
    """
    if unit == target:
        return 1.0, 0.0
    source, goal = definitions.get(unit), definitions.get(target)
    for name, definition in ((unit, source), (target, goal)):
        if definition is None:
            raise SystemDescriptionError(f"{where}: unit {name!r} has no definition (ssc:Unit or an FMU's "
                                         f"UnitDefinitions, with a BaseUnit), so {unit!r} cannot be converted to "
                                         f"{target!r}")
    if source.exponents != goal.exponents:
        raise SystemDescriptionError(f"{where}: unit {unit!r} ({source.describe()}) cannot be converted to "
                                     f"{target!r} ({goal.describe()}): different base units")
    return source.factor / goal.factor, (source.offset - goal.offset) / goal.factor


def convert(value: float, unit: str, target: str, definitions: Mapping[str, Unit], where: str) -> float:
    """``value`` in ``unit`` expressed in ``target`` (see :func:`conversion`)."""
    if unit == target:
        return value
    source, goal = definitions.get(unit), definitions.get(target)
    conversion(unit, target, definitions, where)  # refuses what cannot convert
    return ((source.factor * value + source.offset) - goal.offset) / goal.factor


def converts(source_unit: str | None, target_unit: str | None) -> bool:
    """Whether a connection between these units converts: both ends declare one and they differ."""
    return bool(source_unit and target_unit and source_unit != target_unit)


def connection_transform(factor: float, offset: float, suppress_unit_conversion: bool, source_unit: str | None,
                         target_unit: str | None, definitions: Mapping[str, Unit],
                         where: str) -> tuple[float, float]:
    """The (factor, offset) a connection applies to its source's value: the conversion from the
    source's unit into the target's, then the connection's linear transformation; the
    transformation alone where unit conversion is suppressed or an end declares no unit."""
    if suppress_unit_conversion or not converts(source_unit, target_unit):
        return factor, offset
    a, b = conversion(source_unit, target_unit, definitions, where)
    return factor * a, factor * b + offset
