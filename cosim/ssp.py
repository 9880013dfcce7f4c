"""SSP 1.0 system files: write a :class:`~sprayboom.cosim.system.System` as an ``.ssp`` archive and read one.

An archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``. The SSD lists each
component with its connectors (inputs and outputs, with types and units), its parameter values
as an inline ``ssv:ParameterSet``, the connections (with ``ssc:LinearTransformation`` where a
connection converts), the units, and a DefaultExperiment whose Open Simulation Platform
annotation gives the fixed step, so that libcosim loads the file without further arguments.
Every component's parameter set has the same name, :data:`PARAMETER_SET`: an engine that applies
parameter sets by name (ecos: ``EcosSimulation.init(parameter_set="initialValues")``) then
applies them all with one name; libcosim and fmpy apply them whatever their name.

The reader accepts what other tools write as long as it is valid SSP 1.0: components whose
``source`` is a relative path in the archive (or folder), parameter bindings inline or in
``.ssv`` files, linear transformations on connections. It refuses, with a message naming the
element, what it cannot honour: nested systems, parameter mappings, signal dictionaries.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from sprayboom.common.errors import InputError, SystemDescriptionError
from sprayboom.common.values import parse_value, value_kind
from sprayboom.cosim.system import ComponentSpec, Connection, System, connection_map
from sprayboom.cosim.units import BASE_UNITS, Unit, connection_transform, convert, converts, fmu_units
from sprayboom.cosim.variables import FmuVariable, describe_fmu

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: The name of the parameter set of every component the writer writes (module docstring).
PARAMETER_SET = "initialValues"
_SSC_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
              "Boolean": "Boolean", "String": "String", "Enumeration": "Integer"}


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _parameter_element(parent: ET.Element, name: str, value: Any, unit: str | None) -> None:
    p = ET.SubElement(parent, _q("ssv", "Parameter"), name=name)
    if isinstance(value, bool):
        ET.SubElement(p, _q("ssv", "Boolean"), value="true" if value else "false")
    elif isinstance(value, int):
        ET.SubElement(p, _q("ssv", "Integer"), value=str(value))
    elif isinstance(value, float):
        attrs = {"value": repr(value)}
        if unit:
            attrs["unit"] = unit
        ET.SubElement(p, _q("ssv", "Real"), attrs)
    elif isinstance(value, str):
        ET.SubElement(p, _q("ssv", "String"), value=value)
    else:
        raise SystemDescriptionError(f"parameter {name} = {value!r}: only numbers, booleans and strings "
                                     "can be written to an SSP file")


def system_structure(system: System, sources: dict[str, str]) -> str:
    """The SystemStructure.ssd text; ``sources`` maps component names to paths in the archive."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=system.name,
                      generationTool="sprayboom")
    ssd_system = ET.SubElement(root, _q("ssd", "System"), name=system.name)
    elements = ET.SubElement(ssd_system, _q("ssd", "Elements"))
    units: dict[str, dict[str, int]] = {}
    for comp in system.components:
        description = describe_fmu(comp.fmu)
        variables = description.variables
        for u in description.model_description.unitDefinitions:
            if u.baseUnit is not None:
                units[u.name] = {k: getattr(u.baseUnit, k) for k in BASE_UNITS if getattr(u.baseUnit, k)}
                units[u.name].update({k: getattr(u.baseUnit, k) for k, default in (("factor", 1.0), ("offset", 0.0))
                                      if getattr(u.baseUnit, k) not in (None, default)})
        element = ET.SubElement(elements, _q("ssd", "Component"), name=comp.name, type=FMU_TYPE,
                                source=sources[comp.name])
        connectors = ET.SubElement(element, _q("ssd", "Connectors"))
        for v in variables.values():
            if v.causality not in ("input", "output") or v.type not in _SSC_TYPES:
                continue
            c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
            ET.SubElement(c, _q("ssc", _SSC_TYPES[v.type]), {"unit": v.unit} if v.unit and v.type in ("Real", "Float64") else {})
        if comp.parameters:
            bindings = ET.SubElement(element, _q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = ET.SubElement(binding, _q("ssd", "ParameterValues"))
            parameter_set = ET.SubElement(values, _q("ssv", "ParameterSet"), version="1.0",
                                          name=PARAMETER_SET)
            parameters = ET.SubElement(parameter_set, _q("ssv", "Parameters"))
            for name, value in comp.parameters.items():
                if name not in variables:
                    raise SystemDescriptionError(f"component {comp.name} has no parameter {name!r}")
                _parameter_element(parameters, name, value, variables[name].unit)
    connections = ET.SubElement(ssd_system, _q("ssd", "Connections")) if system.connections else None
    variables = {comp.name: describe_fmu(comp.fmu).variables for comp in system.components}
    for conn in system.connections:
        c = ET.SubElement(connections, _q("ssd", "Connection"), startElement=conn.source_component,
                          startConnector=conn.source_variable, endElement=conn.target_component,
                          endConnector=conn.target_variable)
        # What the master applies, written so that every reader applies the same: where the
        # connectors' units differ, the whole of it as the transformation with unit conversion
        # suppressed (a reader that converts units converts nothing more, one that does not
        # applies the same factor); otherwise the transformation alone.
        factor, offset = connection_map(system, conn, variables)
        ends = (variables[conn.source_component][conn.source_variable].unit,
                variables[conn.target_component][conn.target_variable].unit)
        converting = converts(*ends)
        if converting:
            c.set("suppressUnitConversion", "true")
        if factor != 1.0 or offset != 0.0 or converting:
            ET.SubElement(c, _q("ssc", "LinearTransformation"), factor=repr(factor), offset=repr(offset))
    if units:
        ssd_units = ET.SubElement(root, _q("ssd", "Units"))
        for name, exponents in sorted(units.items()):
            unit = ET.SubElement(ssd_units, _q("ssc", "Unit"), name=name)
            ET.SubElement(unit, _q("ssc", "BaseUnit"), {k: repr(e) if isinstance(e, float) else str(e)
                                                         for k, e in exponents.items()})
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0")
    if system.stop_time is not None:
        experiment.set("stopTime", repr(float(system.stop_time)))
    if system.step_size is not None:
        annotations = ET.SubElement(experiment, _q("ssd", "Annotations"))
        annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
        algorithm = ET.SubElement(annotation, _q("osp", "Algorithm"))
        ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(float(system.step_size)))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_ssp(system: System, path: str | Path) -> Path:
    """Write ``system`` as an SSP archive with its FMUs embedded under ``resources/``."""
    path = Path(path)
    sources = {c.name: f"resources/{Path(c.fmu).name}" for c in system.components}
    if len(set(sources.values())) < len(sources):  # two instances of one FMU file share it
        sources = {c.name: f"resources/{c.name}_{Path(c.fmu).name}" for c in system.components}
    text = system_structure(system, sources)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".part")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", text)
        for comp in system.components:
            z.write(comp.fmu, sources[comp.name])
    partial.replace(path)
    return path


@dataclass(frozen=True)
class _RawParameter:
    """A parameter value as the file gives it, before it is typed by its variable."""

    name: str
    kind: str  # the ssv element: Real, Integer, Boolean, String, Enumeration
    text: str
    unit: str | None
    where: str  # file (and line) for messages
    units: Mapping[str, Unit]  # the unit definitions of the file that gave it


def _units(parent: ET.Element | None, where: str) -> dict[str, Unit]:
    """The ``ssc:Unit`` definitions under ``parent`` (an ssd:Units or ssv:Units element)."""
    units = {}
    for u in [] if parent is None else parent.findall("ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        try:
            exponents = tuple(int(base.get(k, 0)) if base is not None else 0 for k in BASE_UNITS)
            factor = float(base.get("factor", 1.0)) if base is not None else 1.0
            offset = float(base.get("offset", 0.0)) if base is not None else 0.0
        except ValueError as exc:
            raise SystemDescriptionError(f"{where}: unit {u.get('name')!r}: {exc}") from None
        units[u.get("name")] = Unit(exponents, factor, offset)
    return units


def _raw_parameters(root: ET.Element, where: str, units: Mapping[str, Unit]) -> list[_RawParameter]:
    out = []
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = [e for e in p if e.tag.startswith(f"{{{NS['ssv']}}}")]
        if not name or len(typed) != 1:
            raise SystemDescriptionError(f"{where}: parameter {name!r} needs a name and exactly one typed value "
                                         "(ssv:Real, ssv:Integer, ssv:Boolean, ssv:String or ssv:Enumeration)")
        kind = typed[0].tag.split("}")[1]
        if kind not in ("Real", "Integer", "Boolean", "String", "Enumeration"):
            raise SystemDescriptionError(f"{where}: parameter {name}: ssv:{kind} values are not supported")
        text = typed[0].get("value")
        if text is None:
            raise SystemDescriptionError(f"{where}: parameter {name}: ssv:{kind} without a value")
        out.append(_RawParameter(name, kind, text, typed[0].get("unit"), where, units))
    return out


def _typed_parameter(raw: _RawParameter, component: str, variables: Mapping[str, FmuVariable],
                     known_units: Mapping[str, Unit]) -> Any:
    """A file's parameter value read by :func:`sprayboom.common.values.parse_value` against its variable's
    type (``<ssv:String value="false">`` for a Boolean is False; a Real 1.5 for an Integer is
    refused), in the variable's unit."""
    where = f"{raw.where}: parameter {component}.{raw.name}"
    if raw.name not in variables:
        raise SystemDescriptionError(f"{where}: the FMU has no variable {raw.name!r}")
    v = variables[raw.name]
    try:
        value = parse_value(raw.text, v.type, f"{component}.{raw.name}", items=v.item_values)  # ssv:Enumeration: a name
    except InputError as exc:
        raise SystemDescriptionError(f"{raw.where}: {exc}") from None
    if raw.unit:
        if value_kind(v.type) != "Float64":
            raise SystemDescriptionError(f"{where}: a unit ({raw.unit!r}) is given for a {v.type} variable")
        if v.unit is None:
            raise SystemDescriptionError(f"{where}: the value is given in {raw.unit!r} but the variable declares no "
                                         "unit, so it cannot be converted; give it without a unit")
        # the value's unit as the file that gives it defines it, the variable's as the SSD or the FMU does
        definitions = {raw.unit: raw.units.get(raw.unit) or known_units.get(raw.unit),
                       v.unit: known_units.get(v.unit) or raw.units.get(v.unit)}
        value = convert(value, raw.unit, v.unit, {u: d for u, d in definitions.items() if d}, where)
    return value


def _parse_xml(path: Path, what: str) -> ET.ElementTree:
    try:
        return ET.parse(path)
    except ET.ParseError as exc:
        line, column = exc.position
        reason = str(exc).split(": line ")[0]
        raise SystemDescriptionError(f"{what} {path}, line {line}, column {column + 1}: not well-formed XML "
                                     f"({reason})") from None
    except OSError as exc:
        raise SystemDescriptionError(f"{what} {path} cannot be read: {exc}") from None


def _inside(base: Path, reference: str, allow_outside: bool, where: str) -> Path:
    """The file ``reference`` names relative to the system's folder, which it must not leave
    (loading an FMU runs its native code) unless ``allow_outside``."""
    path = (base / reference).resolve()
    if not allow_outside and not path.is_relative_to(base.resolve()):
        raise SystemDescriptionError(
            f"{where} {reference!r} resolves to {path}, outside the system's own folder or archive; loading it would "
            "run code from anywhere on disk. Put it inside, or allow it explicitly (read_ssp(..., allow_outside=True), "
            "sprayboom simulate --allow-outside-sources)")
    return path


def _extracted(path: Path) -> Path:
    folder = Path(tempfile.mkdtemp(prefix="ssp_"))
    atexit.register(shutil.rmtree, folder, True)  # the FMUs must outlive the System read here
    try:
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
    except zipfile.BadZipFile as exc:
        raise SystemDescriptionError(f"{path} is not an SSP archive (zip): {exc}") from exc
    return folder


@dataclass(frozen=True)
class _End:
    """What a connection needs of a component: its variables, its FMU's units and the units its
    SSD connectors declare."""

    variables: Mapping[str, FmuVariable]
    units: Mapping[str, Unit]
    connector_units: Mapping[str, str]


def _connector_units(component: ET.Element) -> dict[str, str]:
    """Connector name -> the unit its ``ssc:Real`` declares (connectors without one left out)."""
    out = {}
    for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
        real = connector.find("ssc:Real", NS)
        if real is not None and real.get("unit"):
            out[connector.get("name")] = real.get("unit")
    return out


def _end_unit(end: _End, variable: str, ssd_units: Mapping[str, Unit], where: str) -> tuple[str | None, Unit | None]:
    """The unit of a connection's end and its definition: the SSD connector's unit (defined in the
    SSD's Units, else the FMU's), or without one the FMU variable's (defined by the FMU, else the
    SSD: SystemStructureCommon.xsd, ssc:Real's ``unit``)."""
    declared = end.variables[variable].unit if variable in end.variables else None
    connector = end.connector_units.get(variable)
    if connector and declared and connector != declared:
        raise SystemDescriptionError(f"{where}: connector {variable} declares unit {connector!r} but its FMU "
                                     f"variable has unit {declared!r}")
    if connector:
        return connector, ssd_units.get(connector) or end.units.get(connector)
    return declared, (end.units.get(declared) or ssd_units.get(declared)) if declared else None


def _connection(c: ET.Element, ssd: str, ssd_units: Mapping[str, Unit], ends: Mapping[str, _End]) -> Connection:
    """A connection as SSP 1.0 means it: the source's unit converted into the target's, then the
    linear transformation; the transformation alone with ``suppressUnitConversion="true"``. The
    result carries the factor and offset that do both, with unit conversion suppressed, so that
    the master applies exactly what the file says (SSD connector units included)."""
    start, end, start_connector, end_connector = (c.get("startElement"), c.get("endElement"),
                                                  c.get("startConnector"), c.get("endConnector"))
    where = f"{ssd}: connection {start}.{start_connector} -> {end}.{end_connector}"
    if not start or not end:
        raise SystemDescriptionError(f"{where}: touches the system boundary; only component-to-component "
                                     "connections are supported")
    for element in (start, end):
        if element not in ends:
            raise SystemDescriptionError(f"{where}: there is no component {element!r}")
    factor, offset = 1.0, 0.0
    linear = c.find("ssc:LinearTransformation", NS)
    if linear is not None:
        try:
            factor, offset = float(linear.get("factor", 1.0)), float(linear.get("offset", 0.0))
        except ValueError as exc:
            raise SystemDescriptionError(f"{where}: linear transformation: {exc}") from None
    for kind in ("Boolean", "Integer", "Enumeration"):
        if c.find(f"ssc:{kind}MappingTransformation", NS) is not None:
            raise SystemDescriptionError(
                f"{where}: ssc:{kind}MappingTransformation maps {kind} values, but this master connects Real "
                "variables only (a mapping table cannot apply to a Real, and a Real connection takes a "
                "LinearTransformation)")
    suppress = c.get("suppressUnitConversion", "false").strip() in ("true", "1")
    (source_unit, source_def), (target_unit, target_def) = (
        _end_unit(ends[start], start_connector, ssd_units, where), _end_unit(ends[end], end_connector, ssd_units, where))
    definitions = {u: d for u, d in ((source_unit, source_def), (target_unit, target_def)) if u and d}
    factor, offset = connection_transform(factor, offset, suppress, source_unit, target_unit, definitions, where)
    return Connection(f"{start}.{start_connector}", f"{end}.{end_connector}", factor, offset,
                      suppress_unit_conversion=suppress or converts(source_unit, target_unit))


def read_ssp(path: str | Path, validate: bool = True, allow_outside: bool = False) -> System:
    """Read an SSP archive, a folder holding SystemStructure.ssd, or an .ssd file.

    Parameters
    ----------
    validate : check the SSD against the SSP 1.0 schema (fmpy's copy) first
    allow_outside : let component and parameter-file ``source`` paths leave the archive or
        folder (``../x.fmu``, absolute paths); refused by default, since loading an FMU runs its
        native code

    Parameter values are typed by their variable (:func:`sprayboom.common.values.parse_value`) and
    converted from their ``unit`` to the variable's through the unit definitions of the file and
    the FMU; a value that does not fit its variable, or a unit that cannot be converted, is
    refused naming the file and the parameter.
    """
    path = Path(path)
    if not path.exists():
        raise SystemDescriptionError(f"system file {path} does not exist")
    if path.is_dir():
        base, ssd = path, path / "SystemStructure.ssd"
    elif path.suffix == ".ssd":
        base, ssd = path.parent, path
    else:
        base = _extracted(path)
        ssd = base / "SystemStructure.ssd"
    if not ssd.is_file():
        raise SystemDescriptionError(f"{path} holds no SystemStructure.ssd")
    tree = _parse_xml(ssd, "system file")
    if validate:
        from lxml import etree
        from fmpy.ssp.ssd import validate_tree

        try:
            validate_tree(etree.parse(str(ssd)).getroot(), "SystemStructureDescription.xsd")
        except Exception as exc:
            raise SystemDescriptionError(f"{ssd}: {exc}") from exc
    root = tree.getroot()
    system_el = root.find("ssd:System", NS)
    if system_el is None:
        raise SystemDescriptionError(f"{ssd}: no ssd:System element")
    name = system_el.get("name") or root.get("name") or path.stem
    for unsupported, what in (("ssd:Elements/ssd:System", "nested systems"),
                              ("ssd:Elements/ssd:SignalDictionaryReference", "signal dictionaries"),
                              (".//ssd:ParameterMapping", "parameter mappings")):
        if system_el.find(unsupported, NS) is not None:
            raise SystemDescriptionError(f"{ssd}: {what} are not supported by this master")
    ssd_units = _units(root.find("ssd:Units", NS), str(ssd))
    components, ends = [], {}
    for c in system_el.findall("ssd:Elements/ssd:Component", NS):
        cname, source = c.get("name"), c.get("source")
        if not source:
            raise SystemDescriptionError(f"{ssd}: component {cname} has no source")
        fmu = _inside(base, source, allow_outside, f"{ssd}: component {cname}: source")
        if not fmu.is_file():
            raise SystemDescriptionError(f"{ssd}: component {cname}: FMU file {source} not found (looked for {fmu})")
        raw: list[_RawParameter] = []
        for binding in c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if binding.get("prefix"):
                raise SystemDescriptionError(f"{ssd}: component {cname}: parameter binding prefixes are not supported")
            if binding.get("source"):
                ssv = _inside(base, binding.get("source"), allow_outside,
                              f"{ssd}: component {cname}: parameter file")
                if not ssv.is_file():
                    raise SystemDescriptionError(f"{ssd}: component {cname}: parameter file {binding.get('source')} "
                                                 "not found")
                ssv_root = _parse_xml(ssv, "parameter file").getroot()
                if ssv_root.tag != _q("ssv", "ParameterSet"):
                    raise SystemDescriptionError(f"parameter file {ssv}: the root element is {ssv_root.tag}, not "
                                                 "ssv:ParameterSet")
                raw += _raw_parameters(ssv_root, f"parameter file {ssv}",
                                       {**ssd_units, **_units(ssv_root.find("ssv:Units", NS), str(ssv))})
            for inline in binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
                raw += _raw_parameters(inline, f"{ssd}: component {cname}",
                                       {**ssd_units, **_units(inline.find("ssv:Units", NS), str(ssd))})
        variables = describe_fmu(fmu).variables
        units = fmu_units(fmu)
        parameters = {p.name: _typed_parameter(p, cname, variables, {**ssd_units, **units}) for p in raw}
        components.append(ComponentSpec(cname, fmu, parameters))
        ends[cname] = _End(variables, units, _connector_units(c))
    connections = [_connection(c, str(ssd), ssd_units, ends)
                   for c in system_el.findall("ssd:Connections/ssd:Connection", NS)]
    stop_time = step_size = None
    experiment = root.find("ssd:DefaultExperiment", NS)
    if experiment is not None:
        if experiment.get("stopTime"):
            stop_time = float(experiment.get("stopTime"))
        fixed = experiment.find(".//osp:FixedStepAlgorithm", NS)
        if fixed is not None and fixed.get("baseStepSize"):
            step_size = float(fixed.get("baseStepSize"))
    return System(name, tuple(components), tuple(connections), step_size, stop_time)
