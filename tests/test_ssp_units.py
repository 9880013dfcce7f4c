"""SSP 1.0's unit semantics on connections, with a foreign FMI 3 tractor (pythonfmu3) that is our
Tractor in other units (mm, km/h, mrad, mrad/s; tests/foreign/): connected (a) by the units
alone, (b) by transformations with suppressUnitConversion="true" (what our writer writes), (c)
by transformations without it, which apply on top of the units' conversion. (a) and (b) give our
Tractor's run to round-off, (c) differs by the transformation's factor; the same tractor in m
gives our run to round-off too. A saved system reads back as the run it came from. The FMI 2 twin
(pythonfmu, no units of its own) gets its units from the SSD's connectors. About 25 s."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sprayboom.common.errors import SystemDescriptionError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import NS, read_ssp, write_ssp
from sprayboom.models.suspension import boom_suspension
from sprayboom import cli
from tests.foreign_tractors import (MILLI, declare_connector_units, edit_ssd, tractor_connections,
                                    transformations_on_top, units_alone, with_foreign_tractor, write_folder)

DURATION, STEP = 5.0, 1e-3
MOUNT = ["BoomPlant.x_mount", "BoomPlant.v_mount", "BoomPlant.psi_mount", "BoomPlant.r_mount"]
BOOM = ["BoomPlant.tip_left", "BoomPlant.tip_right", "BoomPlant.a_left", "BoomPlant.rod_left"]
RECORD = MOUNT + BOOM


def run(system):
    return simulate_system(system, DURATION, STEP, outputs=RECORD, progress=False)


@pytest.fixture(scope="module")
def ours(fmu_dir):
    """Our system (controller on), FMI 3 and 2, and its run."""
    systems = {v: boom_suspension(fmu_dir, v) for v in (2, 3)}
    return systems, {v: run(s) for v, s in systems.items()}


@pytest.fixture(scope="module")
def foreign(foreign_tractor):
    return {kind: foreign_tractor(*kind) for kind in (("mm", 3), ("m", 3), ("mm", 2))}


@pytest.fixture(scope="module")
def variants(ours, foreign, tmp_path_factory):
    """The FMI 3 foreign tractor in mm through SSP folders (a), (b), (c) (module docstring)."""
    folder = tmp_path_factory.mktemp("variants")
    system = with_foreign_tractor(ours[0][3], foreign["mm", 3])
    written = write_folder(system, folder / "b")
    out = {"b": written}
    for name, edit in (("a", units_alone), ("c", transformations_on_top)):
        out[name] = edit_ssd(shutil.copytree(written, folder / name), edit)
    return out


def largest(a, b, names):
    """Per name, the largest difference over the run relative to the largest magnitude."""
    return {n: np.abs(a[n] - b[n]).max() / np.abs(b[n]).max() for n in names}


def test_our_writer_writes_converting_connections_with_unit_conversion_suppressed(variants):
    root = ET.parse(variants["b"] / "SystemStructure.ssd").getroot()
    converting = tractor_connections(root)
    assert len(converting) == 8
    factors = {}
    for c in converting:
        assert c.get("suppressUnitConversion") == "true"
        factors[c.get("endConnector") if c.get("endElement") == "Tractor" else c.get("startConnector")] = \
            float(c.find("ssc:LinearTransformation", NS).get("factor"))
    assert factors["groundFL"] == 1000.0 and factors["surge"] == 0.001 and factors["yaw"] == 0.001
    assert factors["surgeRate"] == pytest.approx(1 / 3.6, rel=1e-15)
    others = [c for c in root.iter(f"{{{NS['ssd']}}}Connection") if c not in converting]
    assert others and all(c.find("ssc:LinearTransformation", NS) is None and "suppressUnitConversion" not in c.attrib
                          for c in others)


@pytest.mark.parametrize("variant", ("a", "b"))
def test_units_alone_or_a_suppressing_transformation_give_our_tractors_run(ours, variants, variant):
    mine = run(read_ssp(variants[variant]))
    difference = largest(mine, ours[1][3], RECORD)
    assert max(difference[n] for n in MOUNT) <= 1e-15, difference  # the conversions' round-off
    assert max(difference.values()) <= 1e-9, difference  # the boom's stick-slip amplifies it, a little


def test_the_same_tractor_in_metres_gives_our_run_to_round_off(ours, foreign):
    """No conversion at all: still not bit for bit (from step 355 the wrapped Tractor's outputs
    differ from ours in the last bits, with the same inputs, times and calls), so the same bounds."""
    mine = run(with_foreign_tractor(ours[0][3], foreign["m", 3]))
    difference = largest(mine, ours[1][3], RECORD)
    assert max(difference[n] for n in MOUNT) <= 1e-15 and max(difference.values()) <= 1e-9, difference


def test_a_transformation_without_suppression_applies_on_top_of_the_units(variants):
    """(c): the mount sees the writer's factors twice, 1e-3 (mm into m) times 1e-3; the tractor,
    upstream on the units alone, is the same as in (a)."""
    a, c = run(read_ssp(variants["a"])), run(read_ssp(variants["c"]))
    np.testing.assert_allclose(c["BoomPlant.x_mount"], 1e-3 * a["BoomPlant.x_mount"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(c["BoomPlant.psi_mount"], 1e-3 * a["BoomPlant.psi_mount"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(c["BoomPlant.v_mount"], a["BoomPlant.v_mount"] / 3.6, rtol=1e-15, atol=0)
    assert np.abs(c["BoomPlant.x_mount"]).max() > 1e-6  # not nothing on both sides


def test_a_saved_system_reads_back_as_the_run_it_came_from(variants, tmp_path):
    system = read_ssp(variants["a"])
    first = run(system)
    again = run(read_ssp(write_ssp(system, tmp_path / "saved.ssp")))
    for n in RECORD:
        np.testing.assert_array_equal(again[n], first[n], err_msg=n)
    # the command line's --save-system writes the same file
    csv, saved = tmp_path / "r.csv", tmp_path / "cli.ssp"
    assert cli.main(["simulate", str(variants["a"]), "--stop-time", "0.01", "--step-size", "1e-3", "--output",
                     str(csv), "--quiet", "--save-system", str(saved)]) == 0
    cli_run = run(read_ssp(saved))
    for n in RECORD:
        np.testing.assert_array_equal(cli_run[n], first[n], err_msg=n)


def test_the_fmi2_twin_takes_its_units_from_the_ssd_connectors(ours, foreign, tmp_path):
    system = with_foreign_tractor(ours[0][2], foreign["mm", 2])
    folder = edit_ssd(write_folder(system, tmp_path / "a2"), lambda root: declare_connector_units(root, MILLI))
    mine = run(read_ssp(folder))
    difference = largest(mine, ours[1][2], RECORD)
    assert max(difference[n] for n in MOUNT) <= 1e-15 and max(difference.values()) <= 1e-9, difference
    # the wheels' metres arrive in millimetres; without the connectors' units nothing converts
    wheel = ["Track.z_fl", "Tractor.groundFL"]
    converted = simulate_system(read_ssp(folder), 0.1, STEP, outputs=wheel, progress=False)
    np.testing.assert_allclose(converted["Tractor.groundFL"], 1e3 * converted["Track.z_fl"], rtol=1e-15)
    plain = simulate_system(read_ssp(write_folder(system, tmp_path / "plain")), 0.1, STEP, outputs=wheel,
                            progress=False)
    np.testing.assert_array_equal(plain["Tractor.groundFL"], plain["Track.z_fl"])
    assert np.abs(plain["Track.z_fl"]).max() > 1e-3


def _connection(root, end_connector):
    return next(c for c in root.iter(f"{{{NS['ssd']}}}Connection") if c.get("endConnector") == end_connector)


def test_what_cannot_convert_is_refused_naming_the_connection(variants, tmp_path):
    def retarget(root):  # km/h into m
        _connection(root, "x_mount").set("startConnector", "surgeRate")
        _connection(root, "v_mount").set("startConnector", "surge")

    folder = edit_ssd(shutil.copytree(variants["a"], tmp_path / "exponents"), retarget)
    with pytest.raises(SystemDescriptionError, match=r"connection Tractor.surgeRate -> BoomPlant.x_mount: unit "
                                                     r"'km/h' \(m s-1\) cannot be converted to 'm' \(m\): "
                                                     "different base units"):
        read_ssp(folder)

    def mapping(root):
        c = _connection(root, "x_mount")
        table = ET.SubElement(c, f"{{{NS['ssc']}}}IntegerMappingTransformation")
        ET.SubElement(table, f"{{{NS['ssc']}}}MapEntry", source="1", target="2")

    folder = edit_ssd(shutil.copytree(variants["a"], tmp_path / "mapping"), mapping)
    with pytest.raises(SystemDescriptionError, match=r"connection Tractor.surge -> BoomPlant.x_mount: "
                                                     r"ssc:IntegerMappingTransformation maps Integer values, but this "
                                                     "master connects Real variables only"):
        read_ssp(folder)

    def conflicting(root):  # a connector unit that is not its FMU variable's
        for comp in root.iter(f"{{{NS['ssd']}}}Component"):
            if comp.get("name") == "BoomPlant":
                for connector in comp.iter(f"{{{NS['ssd']}}}Connector"):
                    if connector.get("name") == "x_mount":
                        connector.find("ssc:Real", NS).set("unit", "mm")

    folder = edit_ssd(shutil.copytree(variants["a"], tmp_path / "conflict"), conflicting)
    with pytest.raises(SystemDescriptionError, match="connector x_mount declares unit 'mm' but its FMU variable "
                                                     "has unit 'm'"):
        read_ssp(folder)
