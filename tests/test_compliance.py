"""What FMI tools see: fmpy's validation, fmu-manipulation-toolbox's checker, simulation in fmpy
and libcosim, and the FMU rebuilt from its own sources."""

from __future__ import annotations

import logging
import shutil
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from sprayboom.plant.simulate import simulate_plant

VERSIONS = (2, 3)
MODELS = ("BoomController", "BoomPlant", "Track", "Tractor")


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validation_finds_no_problem(fmu, model, version):
    assert validate_fmu(str(fmu(model, version))) == []


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_manipulation_toolbox_checker_has_no_finding(fmu, model, version):
    from fmu_manipulation_toolbox.checker import OperationGenericCheck, OperationSemanticCheck, get_checkers
    from fmu_manipulation_toolbox.operations import FMU

    records = []
    handler = logging.Handler(level=logging.WARNING)
    handler.emit = records.append
    logger = logging.getLogger("fmu_manipulation_toolbox")
    logger.addHandler(handler)
    try:
        checkers = [c() for c in get_checkers()]
        with FMU(str(fmu(model, version))) as opened:
            for checker in checkers:
                opened.apply_operation(checker)
    finally:
        logger.removeHandler(handler)
    generic = next(c for c in checkers if isinstance(c, OperationGenericCheck))
    semantic = next(c for c in checkers if isinstance(c, OperationSemanticCheck))
    assert generic.compliant_with_version == f"{version}.0"
    assert semantic.errors == []
    assert [r.getMessage() for r in records if r.levelno >= logging.ERROR] == []


def _demo_input(t):
    u = 0.02 * np.sin(2 * np.pi * 0.7 * t)
    return {"u_left": u, "u_right": -0.5 * u}


def test_fmpy_simulates_both_versions_identically(plant_fmu):
    t = np.arange(0, 3.0 + 1e-9, 1e-3)
    inputs = np.zeros(t.size, dtype=[("time", float), ("u_left", float), ("u_right", float)])
    inputs["time"] = t
    for k, v in _demo_input(t).items():
        inputs[k] = v
    results = [fmpy.simulate_fmu(str(plant_fmu(v)), stop_time=3.0, output_interval=1e-3, input=inputs)
               for v in VERSIONS]
    assert np.abs(results[0]["rod_left"]).max() > 1e-3  # it moved
    for name in ("tip_left", "a_right", "pA_left", "rod_right"):
        np.testing.assert_array_equal(results[0][name], results[1][name])


def test_libcosim_gives_the_same_outputs_as_fmpy(plant_fmu):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    h, n = 1e-3, 2000
    inputs = {"u_left": 0.03, "u_right": -0.02, "psi_mount": 0.001}
    t = np.arange(n + 1) * h
    ours = simulate_plant(plant_fmu(2), t, {k: np.full(t.size, v) for k, v in inputs.items()})

    execution = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(plant_fmu(2)), instance_name="BoomPlant"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name, value in inputs.items():
        execution.real_initial_value(index, refs[name], value)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    names = ("tip_left", "a_left", "rod_right", "pB_left")
    for name in names:
        observer.start_time_series(index, refs[name], CosimVariableType.REAL)
    assert execution.simulate_until(int(round(n * h * 1e9)))
    for name in names:
        times, steps, values = observer.time_series_real_samples(index, refs[name], from_step=1, sample_count=n)
        step_index = np.asarray(steps)
        np.testing.assert_allclose(values, ours[name][step_index], rtol=0, atol=1e-9 * max(1, np.abs(ours[name]).max()))


def test_fmu_rebuilt_from_its_sources_gives_the_same_results(plant_fmu, tmp_path):
    from fmpy.build import build_platform_binary

    t = np.arange(0, 2.0 + 1e-9, 1e-3)
    inputs = _demo_input(t)
    for version in VERSIONS:
        unzipped = (tmp_path / f"v{version}").resolve()
        with zipfile.ZipFile(plant_fmu(version)) as z:
            z.extractall(unzipped)
        shutil.rmtree(unzipped / "binaries")
        build_platform_binary(str(unzipped))
        rebuilt = tmp_path / f"rebuilt{version}.fmu"
        shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzipped)
        rebuilt.with_suffix(".zip").rename(rebuilt)
        a = simulate_plant(plant_fmu(version), t, inputs)
        b = simulate_plant(rebuilt, t, inputs)
        for name in ("tip_left", "a_left", "pA_right"):
            np.testing.assert_allclose(b[name], a[name], rtol=1e-9, atol=1e-12)
