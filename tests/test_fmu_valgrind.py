"""valgrind memcheck of the four-FMU closed loop in a C host (fmubuild/c_tools/fmu_harness.c):
instantiate, initialize, 3 s at 1 ms with FMU state get/serialize/deserialize/set every 0.5 s,
terminate, reset, initialize and run again, free; and of the fuzzer's random call sequences on
each FMU, a third of them Model Exchange ones (set time and states, derivatives, event
indicators, event iteration, completed integrator steps, states across modes). No error, no
leak. valgrind comes from Debian (`make tools` installs it)."""

from __future__ import annotations

import pytest

from sprayboom.fmubuild.harness import VALGRIND_MEMCHECK, FmuBinary, harness_config, run_fuzzer, run_harness, valgrind
from sprayboom.models.suspension import boom_suspension

pytestmark = pytest.mark.slow
OUTPUTS = ["BoomPlant.tip_left", "BoomPlant.a_right", "BoomController.u_left", "Tractor.x_mount", "Track.z_fl"]


def closed_loop(fmu_dir, version: int, folder, states_every: int, n_steps: int = 3000) -> str:
    system = boom_suspension(fmu_dir, version)
    binaries = {c.name: FmuBinary.unpack(c.fmu, folder / c.name) for c in system.components}
    return harness_config(binaries, {c.name: dict(c.parameters) for c in system.components},
                          [(c.source, c.target) for c in system.connections], [], OUTPUTS, 1e-3, n_steps,
                          states_every=states_every, finish_reset=True)


@pytest.mark.parametrize("version", (2, 3))
def test_the_closed_loop_under_memcheck_has_no_error_and_no_leak(fmu_dir, c_tools, tmp_path, version):
    config = closed_loop(fmu_dir, version, tmp_path, states_every=500)
    checked = run_harness(c_tools["fmu_harness"], config, prefix=[valgrind(), *VALGRIND_MEMCHECK], timeout=600)
    assert checked.returncode == 0, checked.stderr[-6000:]
    assert "ERROR SUMMARY: 0 errors from 0 contexts" in checked.stderr, checked.stderr[-3000:]
    assert "All heap blocks were freed -- no leaks are possible" in checked.stderr, checked.stderr[-3000:]
    assert checked.report["steps"] == 3000
    # natively, and without the state round trips, the same numbers: the round trips are exact
    plain = run_harness(c_tools["fmu_harness"], closed_loop(fmu_dir, version, tmp_path / "plain", states_every=0))
    assert plain.returncode == 0, plain.stderr
    assert plain.report["output"] == checked.report["output"]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("model", ("Track", "Tractor", "BoomPlant", "BoomController"))
def test_random_call_sequences_under_memcheck_have_no_error_and_no_leak(fmu, c_tools, tmp_path, model, version):
    binary = FmuBinary.unpack(fmu(model, version), tmp_path / "fmu")
    run = run_fuzzer(c_tools["fmu_fuzz"], binary, 20261221, 120, prefix=[valgrind(), *VALGRIND_MEMCHECK], timeout=600)
    assert run.returncode == 0 and run.report["violations"] == 0, run.stderr[-6000:]
    assert "ERROR SUMMARY: 0 errors from 0 contexts" in run.stderr, run.stderr[-3000:]
    assert "All heap blocks were freed -- no leaks are possible" in run.stderr, run.stderr[-3000:]
    assert run.report["me_sequences"] > 25 and run.report["me_steps_ok"] > 3, run.stdout
