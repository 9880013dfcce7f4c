"""SSP system files: what we write is valid SSP 1.0 and reads back; files written by hand load."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd

from sprayboom.models.suspension import COMPONENTS, CONNECTIONS
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import read_ssp
from sprayboom.common.errors import SystemDescriptionError

TIPS = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


@pytest.mark.parametrize("version", (2, 3))
def test_written_ssp_is_valid_and_reads_back(ssp_files, version):
    path = ssp_files[version]
    ssd = read_ssd(str(path), validate=True)  # fmpy's reader validates against the SSP 1.0 schema
    assert [e.name for e in ssd.system.elements] == list(COMPONENTS)
    with zipfile.ZipFile(path) as z:
        assert {f"resources/{m}.fmu" for m in COMPONENTS} <= set(z.namelist())
    system = read_ssp(path)
    assert [c.name for c in system.components] == list(COMPONENTS)
    assert set(system.connections) == set(CONNECTIONS)
    assert system.component("Track").parameters == {"track": 2, "speed": pytest.approx(5 / 3.6)}
    assert system.component("BoomController").parameters == {"enabled": False}
    assert system.step_size == 1e-3 and system.stop_time == 20.0


def test_fmi3_variant_gives_the_fmi2_results(ssp_files):
    runs = [simulate_system(read_ssp(ssp_files[v]), 5.0, outputs=TIPS + ["Tractor.x_mount"], progress=False)
            for v in (2, 3)]
    for name in TIPS + ["Tractor.x_mount"]:
        np.testing.assert_allclose(runs[1][name], runs[0][name], rtol=0, atol=1e-9)
    assert np.abs(runs[0]["BoomPlant.tip_left"]).max() > 1e-3


def test_a_hand_written_ssp_with_parameter_file_and_transformation_loads(fmu, tmp_path):
    """As another tool might write it: FMUs in a folder, parameters in an .ssv file, a
    connection converting millimetres (a linear transformation) and no DefaultExperiment."""
    folder = tmp_path / "system"
    (folder / "fmus").mkdir(parents=True)
    for m in ("Track", "Tractor"):
        (folder / "fmus" / f"{m}.fmu").write_bytes(fmu(m, 2).read_bytes())
    (folder / "track.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="track"><ssv:Integer value="1"/></ssv:Parameter>'
        '<ssv:Parameter name="speed"><ssv:Real value="2.0"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    wheels = ("z_fl", "z_fr", "z_rl", "z_rr")
    connections = "".join(
        f'<ssd:Connection startElement="Track" startConnector="{w}" endElement="Tractor" endConnector="{w}">'
        + ('<ssc:LinearTransformation factor="2.0" offset="0.0"/>' if w == "z_fl" else "") + "</ssd:Connection>"
        for w in wheels)
    (folder / "SystemStructure.ssd").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="hand">'
        '<ssd:System name="hand"><ssd:Elements>'
        '<ssd:Component name="Track" source="fmus/Track.fmu"><ssd:ParameterBindings>'
        '<ssd:ParameterBinding source="track.ssv"/></ssd:ParameterBindings></ssd:Component>'
        '<ssd:Component name="Tractor" source="fmus/Tractor.fmu"/>'
        f'</ssd:Elements><ssd:Connections>{connections}</ssd:Connections></ssd:System>'
        '</ssd:SystemStructureDescription>\n')
    system = read_ssp(folder)
    assert system.component("Track").parameters == {"track": 1, "speed": 2.0}
    r = simulate_system(system, 2.0, 0.01, outputs=["Track.z_fl", "Tractor.z_fl", "Track.z_fr", "Tractor.z_fr"],
                        progress=False)
    np.testing.assert_allclose(r["Tractor.z_fl"], 2.0 * r["Track.z_fl"], rtol=1e-12)
    np.testing.assert_array_equal(r["Tractor.z_fr"], r["Track.z_fr"])


def test_unreadable_system_files_are_refused_naming_them(tmp_path, ssp_files):
    with pytest.raises(SystemDescriptionError, match="does not exist"):
        read_ssp(tmp_path / "none.ssp")
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    with pytest.raises(SystemDescriptionError, match="not an SSP archive"):
        read_ssp(bad)
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp_files[2]) as z:
        z.extractall(folder)
    (folder / "resources" / "Tractor.fmu").unlink()
    with pytest.raises(SystemDescriptionError, match="component Tractor: FMU file resources/Tractor.fmu not found"):
        read_ssp(folder)
    (folder / "SystemStructure.ssd").write_text("<ssd:System")
    with pytest.raises(SystemDescriptionError, match="not well-formed XML"):
        read_ssp(folder)
