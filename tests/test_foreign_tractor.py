"""Bring your own tractor: a pythonfmu FMU with its own names and units takes the Tractor's place
through an SSP file written by hand (renamed connectors, a millimetre-to-metre transformation)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sprayboom.models.suspension import boom_suspension
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import read_ssp, system_structure
from sprayboom.cosim.system import ComponentSpec, Connection
from sprayboom.cosim.component import Component

HERE = Path(__file__).resolve().parent
RENAMES = {"z_fl": "wheel_front_left", "z_fr": "wheel_front_right", "z_rl": "wheel_rear_left",
           "z_rr": "wheel_rear_right", "x_mount": "surge_mm", "v_mount": "surge_rate", "psi_mount": "heading",
           "r_mount": "heading_rate"}


@pytest.fixture(scope="module")
def foreign_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("foreign")
    builder = Path(sys.executable).with_name("pythonfmu")
    subprocess.run([str(builder), "build", "-f", str(HERE / "foreign" / "ForeignTractor.py"), "-d", str(out)],
                   check=True, capture_output=True)
    return out / "ForeignTractor.fmu"


@pytest.fixture(scope="module")
def foreign_system(fmu_dir, foreign_fmu, tmp_path_factory):
    """The SSP a user would write: our system with the foreign tractor, as a folder."""
    ours = boom_suspension(fmu_dir, 2, controller_enabled=False, parameters={"BoomPlant.noise_rms": 0.0})
    system = ours.with_component(ComponentSpec("Tractor", foreign_fmu), RENAMES)
    conversions = tuple(Connection(c.source, c.target, 1e-3) if c.source == "Tractor.surge_mm" else c
                        for c in system.connections)
    system = type(system)(system.name, system.components, conversions, system.step_size, 10.0)
    folder = tmp_path_factory.mktemp("byo")
    (folder / "resources").mkdir()
    for c in system.components:
        shutil.copy(c.fmu, folder / "resources" / Path(c.fmu).name)
    sources = {c.name: f"resources/{Path(c.fmu).name}" for c in system.components}
    (folder / "SystemStructure.ssd").write_text(system_structure(system, sources))
    return read_ssp(folder)


def test_foreign_tractor_runs_and_gives_what_its_equations_predict(foreign_system, plant_fmu):
    record = ["Track.z_fl", "Track.z_fr", "Track.z_rl", "Track.z_rr", "Tractor.ground_mean", "Tractor.surge_mm",
              "BoomPlant.x_mount", "BoomPlant.v_mount", "BoomPlant.psi_mount", "BoomPlant.r_mount",
              "BoomPlant.tip_left", "BoomPlant.tip_right"]
    r = simulate_system(foreign_system, outputs=record, progress=False)
    t = r["time"]
    w, wy = 2 * np.pi * 1.2, 2 * np.pi * 0.8
    # Gauss-Seidel: the plant steps on the tractor's values at the end of each step
    np.testing.assert_allclose(r["BoomPlant.x_mount"][1:], 5e-3 * np.sin(w * t[1:]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["BoomPlant.v_mount"][1:], 5e-3 * w * np.cos(w * t[1:]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(r["BoomPlant.psi_mount"][1:], 2e-3 * np.sin(wy * t[1:]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["BoomPlant.r_mount"][1:], 2e-3 * wy * np.cos(wy * t[1:]), rtol=0, atol=1e-14)
    ground = (r["Track.z_fl"] + r["Track.z_fr"] + r["Track.z_rl"] + r["Track.z_rr"]) / 4
    np.testing.assert_allclose(r["Tractor.ground_mean"][1:], ground[1:], rtol=0, atol=1e-15)
    assert np.abs(ground).max() > 1e-3  # the renamed wheel connections carried the track
    # the boom responds as the plant alone does to that mount motion: initialised at t = 0,
    # then each step from t[k] on the value at t[k + 1] (Gauss-Seidel)
    def motion(time):
        return [5e-3 * np.sin(w * time), 5e-3 * w * np.cos(w * time),
                2e-3 * np.sin(wy * time), 2e-3 * wy * np.cos(wy * time)]

    h = t[1] - t[0]
    with Component(plant_fmu(2)) as plant:
        mount = plant.real_port(["x_mount", "v_mount", "psi_mount", "r_mount"])
        tips = plant.real_port(["tip_left", "tip_right"])
        mount.values[:] = motion(0.0)
        mount.write()
        plant.initialize(0.0, {"noise_rms": 0.0})
        alone = np.empty((t.size - 1, 2))
        for k in range(t.size - 1):
            mount.values[:] = motion(t[k + 1])
            mount.write()
            plant.do_step(t[k], h)
            tips.read()
            alone[k] = tips.values
    for j, side in enumerate(("tip_left", "tip_right")):
        np.testing.assert_allclose(r[f"BoomPlant.{side}"][1:], alone[:, j], rtol=0, atol=1e-12)
