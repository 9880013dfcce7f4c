"""Other engines on an SSP whose foreign tractor works in mm, km/h, mrad (tests/foreign_tractors.py):
(a) connected by the units alone, (b) as our writer writes it (the conversion as a
LinearTransformation with suppressUnitConversion="true"). Measured: ecos (FMI 3) does not convert
units, so on (a) the wheels' metres arrive as millimetres unconverted (pinned here), and on (b) it
applies the transformations as we do. Against our master on the same file (Jacobi, as ecos steps),
BoomPlant's mount input agrees to the bound below. About 15 s."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import PARAMETER_SET, read_ssp
from sprayboom.models.suspension import boom_suspension
from tests.foreign_tractors import MILLI, build_foreign_tractor, edit_ssd, units_alone, with_foreign_tractor, write_folder

DURATION, STEP = 2.0, 1e-3
N = int(round(DURATION / STEP))
SIGNALS = ["Track.z_fl", "Tractor.groundFL", "Tractor.surge", "BoomPlant.x_mount", "BoomPlant.tip_left"]


def archive(folder):
    path = folder.with_suffix(".ssp")
    with zipfile.ZipFile(path, "w") as z:
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(folder))
    return path


@pytest.fixture(scope="module")
def files(fmu, fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("engines_units")
    tractor = build_foreign_tractor(3, MILLI, fmu("Tractor", 3), out / "tractor")
    system = with_foreign_tractor(boom_suspension(fmu_dir, 3, controller_enabled=False), tractor)
    b = write_folder(system, out / "b")
    a = edit_ssd(shutil.copytree(b, out / "a"), units_alone)
    return {"a": a, "b": b}


def ecos_run(path, tmp_path, monkeypatch) -> dict[str, np.ndarray]:
    try:
        from ecospy import EcosLib, EcosSimulation
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecos not available ({exc}): install Debian's libtbb12 (make test does it)")
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # ecos unpacks the SSP there
    EcosLib.set_log_level("err")
    sim = EcosSimulation(STEP, ssp_path=str(path))
    try:
        assert sim.init(0, PARAMETER_SET)
        rows = np.empty((N, len(SIGNALS)))
        for k in range(N):
            sim.step(1)
            rows[k] = [sim.get_real(s.replace(".", "::")) for s in SIGNALS]
        sim.terminate()
    finally:
        sim.free()
    return {s: rows[:, j] for j, s in enumerate(SIGNALS)}


def test_ecos_does_not_convert_units(files, tmp_path, monkeypatch):
    theirs = ecos_run(archive(files["a"]), tmp_path, monkeypatch)
    assert np.abs(theirs["Track.z_fl"]).max() > 1e-3
    np.testing.assert_array_equal(theirs["Tractor.groundFL"], theirs["Track.z_fl"])  # no m -> mm
    np.testing.assert_array_equal(theirs["BoomPlant.x_mount"], theirs["Tractor.surge"])  # no mm -> m
    ours = simulate_system(read_ssp(files["a"]), DURATION, STEP, outputs=SIGNALS, scheme="jacobi", progress=False)
    # ours converts (Jacobi: an input row holds the source's value at the step's start)
    np.testing.assert_allclose(ours["Tractor.groundFL"][1:], 1e3 * ours["Track.z_fl"][:-1], rtol=1e-15)


def test_ecos_reads_what_our_writer_writes_as_we_do(files, tmp_path, monkeypatch):
    theirs = ecos_run(archive(files["b"]), tmp_path, monkeypatch)
    ours = simulate_system(read_ssp(files["b"]), DURATION, STEP, outputs=SIGNALS, scheme="jacobi", progress=False)
    for name in SIGNALS:
        # an input as ecos reads it after a step is the value set for the next step; ours, the one
        # applied during the step: one row apart
        inputs = name in ("Tractor.groundFL", "BoomPlant.x_mount")
        mine, other = (ours[name][2:], theirs[name][:-1]) if inputs else (ours[name][1:], theirs[name])
        scale = np.abs(mine).max()
        assert scale > 0
        assert np.abs(other - mine).max() <= 1e-9 * scale, (name, np.abs(other - mine).max() / scale)
