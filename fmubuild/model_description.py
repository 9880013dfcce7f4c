"""modelDescription.xml (FMI 2.0 and 3.0), buildDescription.xml and the HTML documentation,
all generated from one variable table.

Both versions get the same content: units with the display units the variables use
(:mod:`sprayboom.fmubuild.units`), the Enumeration types of the table (TypeDefinitions), the copyright and
licence of the project (:mod:`sprayboom.fmubuild.legal`), and per variable its unit and display unit. Every
FMU offers Model Exchange beside co-simulation: the table's continuous states, their derivatives
``der(<name>)`` and its event indicators are local variables after the others, and the
ModelStructure lists the derivatives (with the dependencies the table declares) and the initial
unknowns; outputs are declared to depend on their inputs and on the states.
"""

from __future__ import annotations

import html
import xml.etree.ElementTree as ET
from datetime import datetime, timezone

from sprayboom.common.values import format_value
from sprayboom.fmubuild.legal import project_license
from sprayboom.fmubuild.log_categories import LOG_CATEGORIES
from sprayboom.fmubuild.units import DISPLAY_UNITS, UNITS
from sprayboom.fmubuild.variables import ContinuousState, ModelTable, Variable

_FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
               "Enumeration": "Enumeration"}


def _number(x: float) -> str:
    return repr(float(x))


def _start_text(v: Variable, value) -> str:
    return format_value(value, v.type)


def _description(v: Variable) -> str:
    text = v.description
    if v.positive:
        text += " (must be > 0)"
    if v.source:
        text += f". Source: {v.source}"
    return text


def _units(parent: ET.Element, table: ModelTable) -> None:
    used = sorted({v.unit for v in table.variables if v.unit} | {"s"} | {st.unit for st in table.states}
                  | {st.derivative_unit for st in table.states} | {e.unit for e in table.event_indicators})
    shown = {(v.unit, v.display_unit) for v in table.variables if v.display_unit}
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for display, (factor, offset) in sorted(DISPLAY_UNITS.get(name, {}).items()):
            if (name, display) in shown:
                attrs = {"name": display, "factor": _number(factor)}
                if offset:
                    attrs["offset"] = _number(offset)
                ET.SubElement(unit, "DisplayUnit", attrs)


def _enumerations(table: ModelTable) -> list[Variable]:
    """One Enumeration variable per declared type (the table checks that a type means one item list)."""
    types: dict[str, Variable] = {}
    for v in table.variables:
        if v.type == "Enumeration":
            types.setdefault(v.declared_type, v)
    return list(types.values())


def _type_definitions(parent: ET.Element, table: ModelTable, version: str) -> None:
    """FMI 2: a SimpleType holding an Enumeration; FMI 3: an EnumerationType; both with the items."""
    enumerations = _enumerations(table)
    if not enumerations:
        return
    defs = ET.SubElement(parent, "TypeDefinitions")
    for v in enumerations:
        description = f"Values of {table.name}.{v.name}"
        if version == "2.0":
            holder = ET.SubElement(ET.SubElement(defs, "SimpleType", name=v.declared_type, description=description),
                                   "Enumeration")
        else:
            holder = ET.SubElement(defs, "EnumerationType", name=v.declared_type, description=description)
        for item in v.items:
            ET.SubElement(holder, "Item", name=item.name, value=str(item.value), description=item.description)


def _unit_attributes(v: Variable) -> dict[str, str]:
    """unit and displayUnit (of a Float64 variable); an Enumeration names its declaredType instead."""
    if v.type == "Enumeration":
        return {"declaredType": v.declared_type}
    attrs = {"unit": v.unit} if v.unit else {}
    if v.display_unit:
        attrs["displayUnit"] = v.display_unit
    return attrs


def _range_attributes(v: Variable) -> dict[str, str]:
    """min and max as declared (an Enumeration's range is that of its type's items)."""
    if v.type == "Enumeration":
        return {}
    attrs = {}
    if v.min is not None:
        attrs["min"] = _start_text(v, v.min)
    if v.max is not None:
        attrs["max"] = _start_text(v, v.max)
    return attrs


def _log_categories(parent: ET.Element) -> None:
    cats = ET.SubElement(parent, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", name=name, description=text)


def _default_experiment(parent: ET.Element, table: ModelTable) -> None:
    ET.SubElement(parent, "DefaultExperiment", startTime="0.0", stopTime=_number(table.default_stop_time),
                  stepSize=_number(table.default_step))


def _root(version: str, table: ModelTable, token: str, package_version: str, generated: datetime) -> ET.Element:
    legal = project_license()
    attrs = {
        "fmiVersion": version,
        "modelName": table.name,
        ("guid" if version == "2.0" else "instantiationToken"): token,
        "description": table.description,
        "version": package_version,
        "author": "sprayboom developers",
        "copyright": legal.copyright,
        "license": legal.attribute,
        "generationTool": f"sprayboom {package_version}",
        "generationDateAndTime": generated.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured",
    }
    if version == "2.0":
        attrs["numberOfEventIndicators"] = str(len(table.event_indicators))
    return ET.Element("fmiModelDescription", attrs)


def _state_description(st: ContinuousState) -> str:
    return f"{st.description} (continuous state; nominal {st.nominal:g} {st.unit}: {st.source})"


def _me_variables(table: ModelTable) -> list[tuple[str, int, str, dict[str, str]]]:
    """The variables Model Exchange adds, in value-reference order: (name, value reference,
    description, attributes of the type element, ``derivative`` naming its state's position)."""
    out = []
    for k, st in enumerate(table.states):
        out.append((st.name, table.state_value_reference(k), _state_description(st),
                    {"unit": st.unit, "nominal": _number(st.nominal)}))
    for k, st in enumerate(table.states):
        out.append((st.derivative_name, table.derivative_value_reference(k), f"Time derivative of {st.name}",
                    {"unit": st.derivative_unit, "derivative": str(k)}))
    for k, e in enumerate(table.event_indicators):
        out.append((e.name, table.indicator_value_reference(k), f"Event indicator: {e.description}", {"unit": e.unit}))
    return out


def _me_capabilities(version: str, table: ModelTable) -> dict[str, str]:
    common = {"modelIdentifier": table.name, "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false"}
    if version == "2.0":
        return {**common, "completedIntegratorStepNotNeeded": "false", "canNotUseMemoryManagementFunctions": "true",
                "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
                "providesDirectionalDerivative": "false"}
    return {**common, "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
            "providesDirectionalDerivatives": "false", "providesAdjointDerivatives": "false",
            "needsCompletedIntegratorStep": "true", "providesEvaluateDiscreteStates": "false"}


def _output_dependencies(table: ModelTable, v: Variable, ref) -> str:
    """An output's knowns: the inputs its table names and, in Model Exchange, every state."""
    return " ".join([str(ref(d)) for d in v.depends_on] + [str(ref(st.name)) for st in table.states])


def _derivative_dependencies(table: ModelTable, st: ContinuousState, ref) -> dict[str, str]:
    """``dependencies`` as the table declares them; without a declaration none (all knowns)."""
    return {} if st.depends_on is None else {"dependencies": " ".join(str(ref(d)) for d in st.depends_on)}


def _serialize(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def fmi2_model_description(table: ModelTable, token: str, source_files: list[str], package_version: str,
                           generated: datetime | None = None) -> str:
    """modelDescription.xml for FMI 2.0 co-simulation; arrays become scalar elements ``A[i,j]``."""
    generated = generated or datetime.now(timezone.utc)
    root = _root("2.0", table, token, package_version, generated)
    me = ET.SubElement(root, "ModelExchange", _me_capabilities("2.0", table))
    me_files = ET.SubElement(me, "SourceFiles")
    for name in source_files:
        ET.SubElement(me_files, "File", name=name)
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": table.name,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    _units(root, table)
    _type_definitions(root, table, "2.0")
    _log_categories(root)
    _default_experiment(root, table)
    variables = ET.SubElement(root, "ModelVariables")
    index: dict[str, int] = {}  # one-based ScalarVariable index of each (element) name
    for v in table.variables:
        vr0 = table.value_references[v.name]
        for k, element in enumerate(v.element_names()):
            attrs = {"name": element, "valueReference": str(vr0 + k), "description": _description(v),
                     "causality": v.causality, "variability": v.variability}
            sv = ET.SubElement(variables, "ScalarVariable", attrs)
            type_attrs = _unit_attributes(v)
            if v.start is not None:
                value = v.start[k] if isinstance(v.start, list) else v.start
                type_attrs["start"] = _start_text(v, value)
            type_attrs.update(_range_attributes(v))
            ET.SubElement(sv, _FMI2_TYPES[v.type], type_attrs)
            index[element] = len(index) + 1
    for name, vr, description, type_attrs in _me_variables(table):
        sv = ET.SubElement(variables, "ScalarVariable", name=name, valueReference=str(vr), description=description,
                           causality="local", variability="continuous")
        if "derivative" in type_attrs:  # FMI 2 names the state by its one-based ScalarVariable index
            type_attrs = {**type_attrs, "derivative": str(index[table.states[int(type_attrs["derivative"])].name])}
        ET.SubElement(sv, "Real", type_attrs)
        index[name] = len(index) + 1
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in table.variables if v.causality == "output"]
    ref = index.__getitem__
    if outputs:
        out = ET.SubElement(structure, "Outputs")
        for v in outputs:
            deps = _output_dependencies(table, v, ref)
            for element in v.element_names():
                ET.SubElement(out, "Unknown", index=str(index[element]), dependencies=deps)
    if table.states:
        ders = ET.SubElement(structure, "Derivatives")
        for st in table.states:
            ET.SubElement(ders, "Unknown", index=str(index[st.derivative_name]),
                          **_derivative_dependencies(table, st, ref))
    unknowns = [e for v in outputs for e in v.element_names()] + [st.name for st in table.states] + \
        [st.derivative_name for st in table.states]
    if unknowns:
        init = ET.SubElement(structure, "InitialUnknowns")
        for name in sorted(unknowns, key=index.__getitem__):  # ascending index, as FMI 2 requires
            ET.SubElement(init, "Unknown", index=str(index[name]))
    return _serialize(root)


def fmi3_model_description(table: ModelTable, token: str, package_version: str,
                           generated: datetime | None = None) -> str:
    """modelDescription.xml for FMI 3.0 co-simulation; arrays stay arrays with Dimension elements."""
    generated = generated or datetime.now(timezone.utc)
    root = _root("3.0", table, token, package_version, generated)
    ET.SubElement(root, "ModelExchange", _me_capabilities("3.0", table))
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": table.name,
        "canHandleVariableCommunicationStepSize": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "maxOutputDerivativeOrder": "0",
        "hasEventMode": "false",
        "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
    })
    _units(root, table)
    _type_definitions(root, table, "3.0")
    _log_categories(root)
    _default_experiment(root, table)
    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(variables, "Float64", name="time", valueReference="0", causality="independent",
                  variability="continuous", description="Simulation time", unit="s")
    for v in table.variables:
        attrs = {"name": v.name, "valueReference": str(table.value_references[v.name]),
                 "description": _description(v), "causality": v.causality, "variability": v.variability,
                 **_unit_attributes(v), **_range_attributes(v)}
        if v.start is not None and v.type != "String":
            values = v.start if isinstance(v.start, list) else [v.start]
            attrs["start"] = " ".join(_start_text(v, x) for x in values)
        element = ET.SubElement(variables, v.type, attrs)
        if v.type == "String" and v.start is not None:
            ET.SubElement(element, "Start", value=v.start)
        for d in v.dimensions:
            ET.SubElement(element, "Dimension", start=str(d))
    for name, vr, description, type_attrs in _me_variables(table):
        if "derivative" in type_attrs:  # FMI 3 names the state by its value reference
            type_attrs = {**type_attrs, "derivative": str(table.state_value_reference(int(type_attrs["derivative"])))}
        ET.SubElement(variables, "Float64", name=name, valueReference=str(vr), description=description,
                      causality="local", variability="continuous", **type_attrs)
    structure = ET.SubElement(root, "ModelStructure")
    vrs = {**table.value_references, **{st.name: table.state_value_reference(k) for k, st in enumerate(table.states)}}
    ref = vrs.__getitem__
    outputs = [v for v in table.variables if v.causality == "output"]
    for v in outputs:
        ET.SubElement(structure, "Output", valueReference=str(table.value_references[v.name]),
                      dependencies=_output_dependencies(table, v, ref))
    for k, st in enumerate(table.states):
        ET.SubElement(structure, "ContinuousStateDerivative", valueReference=str(table.derivative_value_reference(k)),
                      **_derivative_dependencies(table, st, ref))
    for v in outputs:
        ET.SubElement(structure, "InitialUnknown", valueReference=str(table.value_references[v.name]))
    for k in range(len(table.states)):
        ET.SubElement(structure, "InitialUnknown", valueReference=str(table.state_value_reference(k)))
    for k in range(len(table.states)):
        ET.SubElement(structure, "InitialUnknown", valueReference=str(table.derivative_value_reference(k)))
    for k in range(len(table.event_indicators)):
        ET.SubElement(structure, "EventIndicator", valueReference=str(table.indicator_value_reference(k)))
    return _serialize(root)


def build_description(table: ModelTable, source_files: list[str]) -> str:
    """sources/buildDescription.xml of an FMI 3 source-code FMU."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=table.name)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    return _serialize(root)


def _unit_text(v: Variable) -> str:
    """The unit as the docs show it: ``Pa (bar)`` when a display unit is declared."""
    if not v.unit:
        return ""
    return f"{v.unit} ({v.display_unit})" if v.display_unit else v.unit


def _doc_description(v: Variable) -> str:
    desc = v.description + (" (must be > 0)" if v.positive else "")
    if v.items:
        desc += ". " + v.declared_type + ": " + "; ".join(f"{i.value} = {i.name}: {i.description}" for i in v.items)
    return desc


def _doc_start(v: Variable) -> str:
    if isinstance(v.start, list):
        return f"{len(v.start)} values"
    name = next((i.name for i in v.items if i.value == v.start), None)
    return f"{v.start} ({name})" if name else str(v.start)


def variables_markdown(table: ModelTable) -> str:
    """The table as Markdown: the generated reference in docs/ and the FMU documentation."""
    lines = [f"# {table.name}", "", table.description, "",
             f"Generated from `fmu_src/{table.name}/variables.toml` by `python build_fmu.py --docs docs/`.", ""]
    for causality, title in (("input", "Inputs"), ("output", "Outputs"), ("parameter", "Parameters")):
        rows = table.by_causality(causality)
        if not rows:
            continue
        lines += [f"## {title}", ""]
        if causality == "parameter":
            lines += ["| name | default | unit | description | source of the default |", "|---|---|---|---|---|"]
        else:
            lines += ["| name | unit | description |", "|---|---|---|"]
        for v in rows:
            desc = _doc_description(v)
            if causality == "parameter":
                lines.append(f"| `{v.name}` | {_doc_start(v)} | {_unit_text(v)} | {desc} | {v.source or ''} |")
            else:
                lines.append(f"| `{v.name}` | {_unit_text(v)} | {desc} |")
        lines.append("")
    if table.states:
        lines += ["## Continuous states (Model Exchange)", "",
                  "Local variables `<name>` and `der(<name>)`, in the order of the state vector; the nominal scales "
                  "a host solver's absolute tolerance.", "",
                  "| name | unit | nominal | description | derivative depends on | source of the nominal |",
                  "|---|---|---|---|---|---|"]
        for st in table.states:
            deps = ", ".join(f"`{d}`" for d in st.depends_on) if st.depends_on is not None else "all states and inputs"
            lines.append(f"| `{st.name}` | {st.unit} | {st.nominal:g} | {st.description} | {deps} | {st.source} |")
        lines.append("")
    if table.event_indicators:
        lines += ["## Event indicators (Model Exchange)", "", "| name | unit | changes sign |", "|---|---|---|"]
        for e in table.event_indicators:
            lines.append(f"| `{e.name}` | {e.unit} | {e.description} |")
        lines.append("")
    return "\n".join(lines)


def variables_html(table: ModelTable) -> str:
    """Minimal HTML documentation page shipped inside the FMU."""
    rows = []
    for v in table.variables:
        start = "" if v.start is None else _doc_start(v)
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in (
            v.name, v.causality, _unit_text(v), start, _doc_description(v), v.source or "")) + "</tr>")
    return (
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + html.escape(table.name) + "</title></head>"
        "<body><h1>" + html.escape(table.name) + "</h1><p>" + html.escape(table.description) + "</p>"
        "<table border=\"1\"><tr><th>name</th><th>causality</th><th>unit</th><th>start</th>"
        "<th>description</th><th>source</th></tr>" + "".join(rows) + "</table></body></html>\n"
    )
