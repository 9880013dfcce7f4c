"""Foreign tractors for the tests: our Tractor wrapped by pythonfmu3 (FMI 3) or pythonfmu (FMI 2) with
other names and units (tests/foreign/), and SSP files that connect them as SSP 1.0 allows: by the
units alone, by transformations with unit conversion suppressed, or by transformations on top of
the conversion."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from sprayboom.cosim.ssp import NS, system_structure
from sprayboom.cosim.system import ComponentSpec, System
from tests.foreign.wrapped_tractor import INPUTS, OUTPUTS

FOREIGN = Path(__file__).resolve().parent / "foreign"
#: our Tractor's names -> the foreign tractor's (the wrapper's own tables)
RENAMES = {ours: foreign for foreign, (ours, _) in {**INPUTS, **OUTPUTS}.items()}
#: quantity -> [unit, factor into SI, base exponents] (wrapped_tractor.py); km/h: 1/3.6
MILLI = {"length": ["mm", 0.001, {"m": 1}], "speed": ["km/h", 1 / 3.6, {"m": 1, "s": -1}],
         "angle": ["mrad", 0.001, {"rad": 1}], "angular_rate": ["mrad/s", 0.001, {"rad": 1, "s": -1}]}
SI = {"length": ["m", 1.0, {"m": 1}], "speed": ["m/s", 1.0, {"m": 1, "s": -1}], "angle": ["rad", 1.0, {"rad": 1}],
      "angular_rate": ["rad/s", 1.0, {"rad": 1, "s": -1}]}
#: foreign connector -> quantity
QUANTITY = {foreign: quantity for foreign, (_, quantity) in {**INPUTS, **OUTPUTS}.items()}


def build_foreign_tractor(version: int, units: dict, tractor_fmu: Path, folder: Path) -> Path:
    """Build ForeignTractor<version>.fmu around ``tractor_fmu`` (our Tractor of that FMI version)."""
    folder.mkdir(parents=True, exist_ok=True)
    script = f"ForeignTractor{version}.py"
    for name in (script, "wrapped_tractor.py"):
        shutil.copy(FOREIGN / name, folder / name)
    shutil.copy(tractor_fmu, folder / "Tractor.fmu")
    (folder / "units.json").write_text(json.dumps(units))
    builder = Path(sys.executable).with_name("pythonfmu3" if version == 3 else "pythonfmu")
    subprocess.run([str(builder), "build", "-f", script, "-d", "out", "wrapped_tractor.py", "units.json",
                    "Tractor.fmu"], cwd=folder, check=True, capture_output=True)
    return folder / "out" / f"ForeignTractor{version}.fmu"


def with_foreign_tractor(ours: System, fmu: Path) -> System:
    return ours.with_component(ComponentSpec("Tractor", fmu), RENAMES)


def write_folder(system: System, folder: Path) -> Path:
    """``system`` as an SSP folder (SystemStructure.ssd and resources/) as our writer writes it."""
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for c in system.components:
        shutil.copy(c.fmu, folder / "resources" / Path(c.fmu).name)
    sources = {c.name: f"resources/{Path(c.fmu).name}" for c in system.components}
    (folder / "SystemStructure.ssd").write_text(system_structure(system, sources))
    return folder


def edit_ssd(folder: Path, edit) -> Path:
    """Apply ``edit(root)`` to the folder's SystemStructure.ssd."""
    path = folder / "SystemStructure.ssd"
    tree = ET.parse(path)
    edit(tree.getroot())
    ET.indent(tree, space="  ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return folder


def tractor_connections(root: ET.Element) -> list[ET.Element]:
    return [c for c in root.iter(f"{{{NS['ssd']}}}Connection") if "Tractor" in (c.get("startElement"), c.get("endElement"))]


def units_alone(root: ET.Element) -> None:
    """(a): the converting connections without transformation, the units convert."""
    for c in tractor_connections(root):
        c.attrib.pop("suppressUnitConversion", None)
        for t in c.findall("ssc:LinearTransformation", NS):
            c.remove(t)


def transformations_on_top(root: ET.Element) -> None:
    """(c): the mount connections keep the transformation our writer wrote, without
    suppressUnitConversion, so it applies on top of the units' conversion; the wheels by the
    units alone."""
    for c in tractor_connections(root):
        c.attrib.pop("suppressUnitConversion", None)
        if c.get("endElement") == "Tractor":
            for t in c.findall("ssc:LinearTransformation", NS):
                c.remove(t)


def declare_connector_units(root: ET.Element, units: dict) -> None:
    """Give the Tractor's connectors the units (its FMU declares none: pythonfmu), defined in the
    SSD's Units."""
    for comp in root.iter(f"{{{NS['ssd']}}}Component"):
        if comp.get("name") != "Tractor":
            continue
        for connector in comp.iter(f"{{{NS['ssd']}}}Connector"):
            real = connector.find("ssc:Real", NS)
            if real is not None and connector.get("name") in QUANTITY:
                real.set("unit", units[QUANTITY[connector.get("name")]][0])
    ssd_units = root.find("ssd:Units", NS)
    have = {u.get("name") for u in ssd_units.findall("ssc:Unit", NS)}
    for name, factor, exponents in units.values():
        if name in have:
            continue
        unit = ET.SubElement(ssd_units, f"{{{NS['ssc']}}}Unit", name=name)
        attrs = {k: str(e) for k, e in exponents.items()}
        if factor != 1.0:
            attrs["factor"] = repr(factor)
        ET.SubElement(unit, f"{{{NS['ssc']}}}BaseUnit", attrs)
    # SSP's schema wants ssd:Units after ssd:System and before ssd:DefaultExperiment: keep its place
