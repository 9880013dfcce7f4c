"""Other engines on an SSP whose foreign tractor works in mm, km/h, mrad (tests/foreign_tractors.py):
(a) connected by the units alone, (b) as our writer writes it (the conversion as a
LinearTransformation with suppressUnitConversion="true"). Measured: ecos (FMI 3) does not convert
units, so on (a) the wheels' metres arrive as millimetres unconverted (pinned here), and on (b) it
applies the transformations as we do. Against our master on the same file (Jacobi, as ecos steps),
BoomPlant's mount input agrees to the bound below.

libcosim and fmpy's SSP reader take FMI 2 only: they run the FMI 2 twin of the tractor
(pythonfmu, which declares no units: the SSD's connectors carry them). Measured: neither
converts units nor applies a LinearTransformation, with or without suppressUnitConversion, so on
both files the wheels' metres reach the tractor unconverted and its millimetres reach the plant
as metres (pinned here); our master, on the same files, converts. About 25 s."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import PARAMETER_SET, read_ssp
from sprayboom.models.suspension import boom_suspension
from tests.foreign_tractors import (MILLI, declare_connector_units, edit_ssd, units_alone, with_foreign_tractor,
                                   write_folder)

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
def files(foreign_tractor, fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("engines_units")
    system = with_foreign_tractor(boom_suspension(fmu_dir, 3, controller_enabled=False), foreign_tractor("mm", 3))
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


@pytest.fixture(scope="module")
def files2(foreign_tractor, fmu_dir, tmp_path_factory):
    """The FMI 2 files: (a) the units on the SSD's connectors alone, (b) as our writer writes them."""
    out = tmp_path_factory.mktemp("engines_units_fmi2")
    system = with_foreign_tractor(boom_suspension(fmu_dir, 2, controller_enabled=False), foreign_tractor("mm", 2))
    b = edit_ssd(write_folder(system, out / "b"), lambda root: declare_connector_units(root, MILLI))
    a = edit_ssd(shutil.copytree(b, out / "a"), units_alone)
    return {"a": a, "b": b}


def libcosim_run(path) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(path), step_size=int(round(STEP * 1e9)))
    observer = CosimObserver.create_time_series(buffer_size=N + 10)
    execution.add_observer(observer)
    where = {}
    for signal in SIGNALS:
        component, variable = signal.split(".")
        index = execution.slave_index_from_instance_name(component)
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        observer.start_time_series(index, refs[variable], CosimVariableType.REAL)
        where[signal] = (index, refs[variable])
    assert execution.simulate_until(int(round(DURATION * 1e9)))
    return {s: np.array(observer.time_series_real_samples(i, r, from_step=1, sample_count=N)[2])
            for s, (i, r) in where.items()}


def fmpy_ssp_run(path) -> dict[str, np.ndarray]:
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    # fmpy's simulator ignores the SSD's parameter bindings: pass them as its parameter set
    parameters = []
    for c in read_ssp(path).components:
        for name, value in c.parameters.items():
            kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
            parameters.append(Parameter(name=f"{c.name}.{name}", type=kind,
                                        value=float(value) if isinstance(value, bool) else str(value)))
    result = simulate_ssp(str(path), stop_time=DURATION, step_size=STEP, parameter_set=ParameterSet(parameters=parameters))
    return {s: np.asarray(result[s]) for s in SIGNALS}


@pytest.mark.parametrize("engine", ["libcosim", "fmpy"])
@pytest.mark.parametrize("variant", ["a", "b"])
def test_libcosim_and_fmpys_ssp_reader_neither_convert_units_nor_transform(files2, engine, variant):
    folder = files2[variant]
    theirs = (libcosim_run if engine == "libcosim" else fmpy_ssp_run)(archive(folder))
    assert np.abs(theirs["Track.z_fl"]).max() > 1e-3 and np.abs(theirs["Tractor.surge"]).max() > 1e-3
    # connected values pass unchanged: fmpy's row k holds a target with its source's value of the
    # same row, libcosim's with that of the row before (it records the value set for the next step)
    shift = 1 if engine == "libcosim" else 0
    for target, source in (("Tractor.groundFL", "Track.z_fl"), ("BoomPlant.x_mount", "Tractor.surge")):
        np.testing.assert_array_equal(theirs[target][shift:N], theirs[source][:N - shift], err_msg=target)
    ours = simulate_system(read_ssp(folder), DURATION, STEP, outputs=SIGNALS, scheme="jacobi", progress=False)
    np.testing.assert_allclose(ours["Tractor.groundFL"][1:], 1e3 * ours["Track.z_fl"][:-1], rtol=1e-15)
    np.testing.assert_allclose(ours["BoomPlant.x_mount"][1:], 1e-3 * ours["Tractor.surge"][:-1], rtol=1e-15)
