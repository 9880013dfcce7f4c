"""The variables of any FMU (ours or another tool's), read once from its modelDescription.xml.

This is the engine's one view of an FMU variable: the system checks, the SSP writer and the
component all use :class:`FmuVariable`. (The build has its own source form, the variable
tables of ``fmu_src``; an FMU from another tool has none, so the engine reads the XML.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import fmpy

from sprayboom.common.errors import SystemDescriptionError


@dataclass(frozen=True)
class FmuVariable:
    """One variable of an FMU.

    Attributes
    ----------
    name, value_reference, causality, variability : as in modelDescription.xml
    type : fmpy's type name (FMI 2: Real, Integer, Boolean, String, Enumeration; FMI 3:
        Float64, Int32, ...)
    unit : declared unit (or that of its declared type), None if none
    start : start value as fmpy read it (None if none)
    count : number of elements (FMI 3 arrays; 1 for scalars)
    output_dependencies : for an output, the inputs it depends on directly (None: all, as FMI
        assumes when ModelStructure gives no list); None for other variables
    items : an Enumeration's items, (name, value) pairs (empty for other types); by name: ``item_values``
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    unit: str | None
    start: Any
    count: int = 1
    output_dependencies: tuple[str, ...] | None = None
    items: tuple[tuple[str, int], ...] = ()

    @property
    def item_values(self) -> dict[str, int]:
        """An Enumeration's items by name (empty for other types)."""
        return dict(self.items)

    @property
    def is_real(self) -> bool:
        return self.type in ("Real", "Float64")


@dataclass(frozen=True, eq=False)
class FmuDescription:
    """What the engine needs of one FMU file: fmpy's model description and the variables by name."""

    path: Path
    model_description: Any  # fmpy.model_description.ModelDescription
    variables: dict[str, FmuVariable]

    @property
    def fmi_version(self) -> int:
        return int(self.model_description.fmiVersion.split(".")[0])


def is_extracted_fmu(path: str | Path) -> bool:
    """A folder holding an extracted FMU (modelDescription.xml at its top)."""
    return (Path(path) / "modelDescription.xml").is_file()


def describe_fmu(fmu: str | Path) -> FmuDescription:
    """Read an FMU's model description (cached while the file is unchanged).

    Parameters
    ----------
    fmu : the .fmu file, or a folder holding an extracted FMU

    Raises
    ------
    SystemDescriptionError
        for a missing file or an archive or XML that cannot be read.
    """
    path = Path(fmu).resolve()
    if is_extracted_fmu(path):
        stat = (path / "modelDescription.xml").stat()
    elif path.is_file():
        stat = path.stat()
    else:
        raise SystemDescriptionError(f"FMU file {fmu} does not exist")
    return _describe(str(path), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=64)
def _describe(path: str, mtime_ns: int, size: int) -> FmuDescription:
    try:
        md = fmpy.read_model_description(path, validate=False)
    except Exception as exc:  # fmpy raises plain exceptions for broken archives or XML
        raise SystemDescriptionError(f"cannot read the model description of {path}: {exc}") from exc
    deps: dict[str, tuple[str, ...] | None] = {}
    for unknown in md.outputs:
        d = unknown.dependencies
        deps[unknown.variable.name] = None if d is None else tuple(v.name for v in d)
    variables = {}
    for v in md.modelVariables:
        count = 1
        for d in getattr(v, "dimensions", None) or ():
            count *= int(d.start) if d.start is not None else 1
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        items = (tuple((i.name, int(i.value)) for i in v.declaredType.items)
                 if v.type == "Enumeration" and v.declaredType is not None else ())
        variables[v.name] = FmuVariable(v.name, v.valueReference, v.type, v.causality, v.variability, unit, v.start,
                                        count, deps.get(v.name) if v.causality == "output" else None, items)
    return FmuDescription(Path(path), md, variables)
