"""The same SSP in four masters: ours, libcosim (libcosimpy), ecos (ecospy) and fmpy's SSP simulator.

Schemes: libcosim's fixed-step algorithm, ecos's and fmpy's simulator are Jacobi (every
component steps on the others' outputs at the step start); ours runs Jacobi here for the exact
comparison and Gauss-Seidel by default (a component after its source sees the source at the
step end).

* ours (Jacobi) vs libcosim: the same scheme and the same initialization (libcosim also
  exchanges connected values before the first step), so the tips agree to rounding: 1e-9 m
  (measured: 1e-12 m after 20 s; libcosim's times are integer nanoseconds, ours start + k h,
  so the track positions differ in the last bits).
* ours (Gauss-Seidel) vs libcosim: each connection along Track -> Tractor -> BoomPlant moves by
  one step, so the difference is bounded by the tip rate times two steps.
* ours vs ecos, FMI 2 and FMI 3: the same two tolerances as for libcosim (measured: equal bit for
  bit in Jacobi). ecos applies an SSP's parameter sets by name (``init(parameter_set=...)``), so
  it is given the name every set of our SSPs has (:data:`sprayboom.cosim.ssp.PARAMETER_SET`). It cannot set
  FMI Enumeration variables (it warns "No variable named 'track' of type int"); the SSPs here
  give Track.track its start value (rough), so that costs nothing here. ecospy needs Debian's
  libtbb12 (``make test`` installs it); without it the ecos tests are skipped saying so.
* ours (Jacobi) vs fmpy: fmpy starts every input at 0 and exchanges nothing during
  initialization, so the tractor and the boom start from flat-ground rest; where the seals
  stick the boom keeps a memory of that start. The tip RMS agrees within 2 % and the largest
  difference stays below 15 % of the largest tip displacement.
"""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import read_ssp

DURATION, STEP = 20.0, 1e-3
N = int(round(DURATION / STEP))


def libcosim_tips(path) -> np.ndarray:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(path), step_size=int(round(STEP * 1e9)))
    observer = CosimObserver.create_time_series(buffer_size=N + 10)
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("BoomPlant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    for name in ("tip_left", "tip_right"):
        observer.start_time_series(plant, refs[name], CosimVariableType.REAL)
    assert execution.simulate_until(int(round(DURATION * 1e9)))
    columns = []
    for name in ("tip_left", "tip_right"):
        _, steps, values = observer.time_series_real_samples(plant, refs[name], from_step=1, sample_count=N)
        assert list(steps) == list(range(1, N + 1))
        columns.append(values)
    return np.array(columns).T  # row k: after step k + 1


def ecos_tips(path) -> np.ndarray:
    try:
        from ecospy import EcosLib, EcosSimulation
    except (ImportError, OSError) as exc:  # OSError: libecosc.so cannot load libtbb.so.12
        pytest.skip(f"ecos not available ({exc}): install Debian's libtbb12 (apt-get install -y libtbb12; "
                    "make test does it) and ecospy (pip install -e '.[test]')")
    from sprayboom.cosim.ssp import PARAMETER_SET

    EcosLib.set_log_level("err")
    sim = EcosSimulation(STEP, ssp_path=str(path))
    try:
        assert sim.init(0, PARAMETER_SET)
        tips = np.empty((N, 2))
        for k in range(N):  # row k: after step k + 1
            sim.step(1)
            tips[k] = sim.get_real("BoomPlant::tip_left"), sim.get_real("BoomPlant::tip_right")
        assert sim.get_time() == pytest.approx(DURATION, abs=STEP / 2)
        sim.terminate()
    finally:
        sim.free()
    return tips


@pytest.fixture(scope="module")
def ours(ssp_files):
    """Per FMI version and scheme, the tips after steps 1..N."""
    tips = ["BoomPlant.tip_left", "BoomPlant.tip_right"]
    out = {}
    for version in (2, 3):
        system = read_ssp(ssp_files[version])
        runs = {scheme: simulate_system(system, DURATION, STEP, scheme=scheme, outputs=tips, progress=False)
                for scheme in ("jacobi", "gauss-seidel")}
        out[version] = {k: np.column_stack([r[t] for t in tips])[1:] for k, r in runs.items()}
    return out


def _agree(mine: dict, theirs: np.ndarray) -> None:
    """Jacobi to rounding; Gauss-Seidel within the tip rate times two steps (module docstring)."""
    assert np.abs(mine["jacobi"] - theirs).max() < 1e-9
    rate = np.abs(np.diff(theirs, axis=0)).max() / STEP
    assert np.abs(mine["gauss-seidel"] - theirs).max() < 2 * STEP * rate


def test_ours_and_libcosim_agree(ours, ssp_files):
    _agree(ours[2], libcosim_tips(ssp_files[2]))


@pytest.mark.parametrize("version", (2, 3))
def test_ours_and_ecos_agree(ours, ssp_files, version, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # ecos unpacks the SSP there and never removes it
    theirs = ecos_tips(ssp_files[version])
    assert np.abs(theirs).max() > 0.01  # the boom moved: the comparison means something
    _agree(ours[version], theirs)


def test_ours_and_fmpy_ssp_agree(ours, ssp_files):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    # fmpy's simulator ignores the SSD's parameter bindings: pass them as its parameter set
    # (it sets a Boolean to `value != 0.0`, so booleans go in as 0.0 / 1.0)
    parameters = []
    for c in read_ssp(ssp_files[2]).components:
        for name, value in c.parameters.items():
            kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
            parameters.append(Parameter(name=f"{c.name}.{name}", type=kind,
                                        value=float(value) if isinstance(value, bool) else str(value)))
    result = simulate_ssp(str(ssp_files[2]), stop_time=DURATION, step_size=STEP,
                          parameter_set=ParameterSet(parameters=parameters))
    theirs = np.column_stack([result["BoomPlant.tip_left"], result["BoomPlant.tip_right"]])[:N]  # row k: after step k+1
    mine = ours[2]["jacobi"]
    for j in range(2):
        rms_mine, rms_theirs = np.sqrt(np.mean(mine[:, j] ** 2)), np.sqrt(np.mean(theirs[:, j] ** 2))
        assert rms_theirs == pytest.approx(rms_mine, rel=0.02)
        assert np.abs(mine[:, j] - theirs[:, j]).max() < 0.15 * np.abs(mine[:, j]).max()
