"""What modelDescription.xml says beyond the variables, in all eight FMUs (4 models x FMI 2/3):
display units, unit "1" for dimensionless quantities, Track.track as an enumeration (and how
the FMI layer reads and writes it), BoomController's sampled outputs as discrete, and the
copyright and licence of the project."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi1 import FMICallException

from sprayboom.common.errors import FMUError
from sprayboom.cosim.component import Component
from sprayboom.fmubuild.legal import LICENSE_IN_FMU, license_file
from sprayboom.fmubuild.units import DISPLAY_UNITS
from sprayboom.fmubuild.build import model_inputs
from sprayboom.fmubuild.variables import VariableTableError, discover_models, parse_model_table

MODELS = discover_models()
VERSIONS = (2, 3)
ALL = [(m, v) for m in MODELS for v in VERSIONS]


def variables(path):
    return {v.name.split("[")[0]: v for v in fmpy.read_model_description(str(path)).modelVariables}


def test_every_model_is_covered():
    assert set(MODELS) == {"BoomController", "BoomPlant", "Track", "Tractor"}


@pytest.mark.parametrize("model, version", ALL)
def test_fmpy_reads_the_display_units_the_table_declares(fmu, model, version):
    md = fmpy.read_model_description(str(fmu(model, version)))
    shown = {u.name: {d.name: (d.factor, d.offset) for d in u.displayUnits} for u in md.unitDefinitions}
    read = variables(fmu(model, version))
    for v in model_inputs(model).table.variables:
        if v.display_unit:
            assert read[v.name].displayUnit == v.display_unit, v.name
            factor, offset = DISPLAY_UNITS[v.unit][v.display_unit]
            assert shown[v.unit][v.display_unit] == (pytest.approx(factor, rel=1e-15), offset)
    # what a user expects to see: bar, mm, deg, km/h, l/min
    expected = {"BoomPlant": {"pA_left": "bar", "p_supply": "bar", "tip_left": "mm", "rod_right": "mm",
                              "psi_frame": "deg", "psi_mount": "deg", "Q_pump": "l/min", "Q_valve_max": "l/min"},
                "Track": {"speed": "km/h", "z_fl": "mm"},
                "Tractor": {"speed": "km/h", "x_mount": "mm", "psi_mount": "deg", "pitch": "deg"},
                "BoomController": {"u_left": "mm", "u_max": "mm"}}[model]
    for name, display in expected.items():
        assert read[name].displayUnit == display, name


def test_display_unit_factors_convert_as_stated(fmu):
    units = {u.name: {d.name: d for d in u.displayUnits}
             for u in fmpy.read_model_description(str(fmu("BoomPlant", 3))).unitDefinitions}
    assert units["Pa"]["bar"].factor * 130e5 == pytest.approx(130.0)  # the valves' 130 bar
    assert units["m3/s"]["l/min"].factor * (50.0 / 60000.0) == pytest.approx(50.0)  # the pump's 50 l/min
    assert units["rad"]["deg"].factor * math.pi == pytest.approx(180.0)
    assert units["m"]["mm"].factor * 0.1485 == pytest.approx(148.5)
    track_units = {u.name: {d.name: d for d in u.displayUnits}
                   for u in fmpy.read_model_description(str(fmu("Track", 2))).unitDefinitions}
    assert track_units["m/s"]["km/h"].factor * (5 / 3.6) == pytest.approx(5.0)


@pytest.mark.parametrize("model, version", ALL)
def test_dimensionless_variables_have_unit_1(fmu, model, version):
    read = variables(fmu(model, version))
    real = {n: v for n, v in read.items() if v.type in ("Real", "Float64") and n != "time"}
    without = {n for n, v in real.items() if not v.unit}
    # only the controller's B and C have none: its state has no physical unit
    assert without == ({"B", "C"} if model == "BoomController" else set())
    if model == "BoomPlant":
        for name in ("zeta_valve", "static_ratio", "mu_seal", "dither_factor", "zeta_arm1", "zeta_arm2"):
            assert read[name].unit == "1", name
    if model == "BoomController":
        assert read["A"].unit == "1" and read["D"].unit == "s2"
    md = fmpy.read_model_description(str(fmu(model, version)))
    declared = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in real.values() if v.unit} <= declared


@pytest.mark.parametrize("version", VERSIONS)
def test_track_is_an_enumeration_that_fmpy_reads_and_sets(fmu, version):
    track = variables(fmu("Track", version))["track"]
    assert track.type == "Enumeration" and track.declaredType.name == "TrackChoice"
    assert [(i.name, int(i.value)) for i in track.declaredType.items] == [("profile", 0), ("smooth", 1), ("rough", 2)]
    assert int(track.start) == 2
    smooth, rough = (fmpy.simulate_fmu(str(fmu("Track", version)), stop_time=2.0, output_interval=0.1,
                                       start_values={"track": k}, output=["z_fl"])["z_fl"] for k in (1, 2))
    assert abs(smooth).max() > 0 and abs(rough).max() > 2 * abs(smooth).max()  # class D against class B


@pytest.mark.parametrize("version", VERSIONS)
def test_enumeration_access_goes_through_the_fmi_layer_checks(fmu, version):
    with Component(fmu("Track", version)) as c:
        f, vr = c.fmu, [c.variable("track").value_reference]
        c.set_values({"track": 1})
        c.enter_initialization(0.0)  # values can be read from here on; a fixed parameter still set
        assert c.get_values(["track"]) == [1]
        # FMI 2: Integer functions; FMI 3: Int64 functions, and Int32 ones refuse an Enumeration
        if version == 2:
            assert f.getInteger(vr) == [1]
            wrong, set_raw = (lambda: f.setReal(vr, [1.0])), (lambda x: f.setInteger(vr, [x]))
        else:
            assert list(f.getInt64(vr)) == [1]
            wrong, set_raw = (lambda: f.setInt32(vr, [1])), (lambda x: f.setInt64(vr, [x]))
        with pytest.raises(FMICallException):
            wrong()
        assert "of type Enumeration, which" in c.log[-1] and "does not access" in c.log[-1]
        bad = [3, -1] + ([2**40] if version == 3 else [])  # an Int64 beyond Int32 is refused, not truncated
        for value in bad:
            with pytest.raises(FMICallException):
                set_raw(value)
            assert f"track = {value} is outside its range [0, 2]" in c.log[-1]
        assert c.get_values(["track"]) == [1]  # nothing was lost
        c.exit_initialization()
        with pytest.raises(FMUError, match="fixed parameter track cannot be set"):
            c.set_values({"track": 2})
        c.terminate()


@pytest.mark.parametrize("version", VERSIONS)
def test_controller_outputs_are_discrete(fmu, version):
    read = variables(fmu("BoomController", version))
    assert read["u_left"].variability == read["u_right"].variability == "discrete"
    assert read["u_left"].initial in (None, "calculated")  # an output: calculated, no start value
    assert read["u_left"].start is None


@pytest.mark.parametrize("model, version", ALL)
def test_copyright_and_license_come_from_the_license_file(fmu, model, version):
    """The source tree's LICENSE, through the installed metadata's copy, into every FMU."""
    text = (Path(__file__).resolve().parents[1] / "LICENSE").read_text()
    assert license_file().read_text() == text
    with zipfile.ZipFile(fmu(model, version)) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        shipped = z.read(LICENSE_IN_FMU).decode()
    assert root.get("copyright") == "Copyright (c) 2026 the sprayboom developers"
    assert root.get("copyright") in text
    assert root.get("license").startswith("MIT License") and LICENSE_IN_FMU in root.get("license")
    assert shipped == text


def test_bad_display_units_and_enumerations_are_refused(tmp_path):
    path = tmp_path / "variables.toml"
    head = '[model]\nname = "M"\n'
    cases = {
        '[outputs.y]\nunit = "m"\ndisplay_unit = "bar"\ndescription = "d"\n': "display unit 'bar'",
        '[outputs.y]\ndisplay_unit = "mm"\ndescription = "d"\n': "display unit 'mm'",
        ('[parameters.k]\ntype = "Enumeration"\ndeclared_type = "K"\nstart = 0\ndescription = "d"\nsource = "s"\n'
         'items = [{name = "a", value = 0, description = "x"}, {name = "b", value = 2, description = "y"}]\n'):
            "consecutive",
        ('[parameters.k]\ntype = "Enumeration"\nstart = 0\ndescription = "d"\nsource = "s"\n'
         'items = [{name = "a", value = 0, description = "x"}]\n'): "declared_type",
        ('[parameters.k]\ntype = "Enumeration"\ndeclared_type = "K"\nstart = 5\ndescription = "d"\nsource = "s"\n'
         'items = [{name = "a", value = 0, description = "x"}]\n'): "start 5",
        '[parameters.k]\nstart = 1\nitems = []\ndescription = "d"\nsource = "s"\n': "belong to an Enumeration",
        '[parameters.k]\nstart = 1\nunit = "m"\ndescription = "d"\nsource = "s"\n': "only a Float64",
    }
    for text, word in cases.items():
        with pytest.raises(VariableTableError) as info:
            parse_model_table(head + text, path)
        assert str(path) in str(info.value) and word in str(info.value), (word, str(info.value))


def test_an_enumeration_item_can_be_given_by_name(ssp_files, tmp_path, capsys):
    import re

    from sprayboom.cosim.ssp import read_ssp
    from sprayboom import cli

    folder = tmp_path / "ssp"
    with zipfile.ZipFile(ssp_files[3]) as z:
        z.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    text, n = re.subn(r'(<ssv:Parameter name="track">\s*)<ssv:Integer value="2"\s*/>',
                      r'\1<ssv:Enumeration value="smooth" />', ssd.read_text())
    assert n == 1
    ssd.write_text(text)  # as a tool that writes SSP 1.0 enumerations by item name would
    assert read_ssp(folder).component("Track").parameters["track"] == 1
    out = tmp_path / "r.csv"
    assert cli.main(["simulate", str(ssp_files[3]), "--stop-time", "0.01", "--output", str(out),
                     "--set", "Track.track=smooth", "--record", "Track.z_fl"]) == 0
    capsys.readouterr()
    assert cli.main(["simulate", str(ssp_files[3]), "--stop-time", "0.01", "--output", str(out),
                     "--set", "Track.track=bumpy"]) == 1
    err = capsys.readouterr().err.strip()
    assert "Track.track = 'bumpy'" in err and "smooth (1)" in err and len(err.splitlines()) == 1
