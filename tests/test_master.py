"""The co-simulation master: schemes, external inputs, recording, and the errors users meet."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.models.suspension import boom_suspension
from sprayboom.common.errors import FMUError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.plan import stepping_order
from sprayboom.common.errors import SystemDescriptionError
from sprayboom.cosim.system import ComponentSpec, Connection, check_system
from sprayboom.cli import main as cli_main

TIPS = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


def test_gauss_seidel_order_breaks_the_loop_at_the_plant(fmu_dir):
    system = boom_suspension(fmu_dir, 2)
    assert stepping_order(system, check_system(system)) == ["Track", "Tractor", "BoomPlant", "BoomController"]


def test_schemes_differ_by_the_one_step_shift_of_the_chain(fmu_dir):
    system = boom_suspension(fmu_dir, 2, controller_enabled=False)
    gs = simulate_system(system, 5.0, 1e-3, outputs=TIPS + ["Tractor.x_mount", "BoomPlant.x_mount"], progress=False)
    jacobi = simulate_system(system, 5.0, 1e-3, scheme="jacobi", outputs=TIPS + ["Tractor.x_mount",
                                                                                   "BoomPlant.x_mount"],
                             progress=False)
    # Gauss-Seidel: the plant steps on the tractor's value at the end of the step; Jacobi: at its start
    np.testing.assert_array_equal(gs["BoomPlant.x_mount"][1:], gs["Tractor.x_mount"][1:])
    np.testing.assert_array_equal(jacobi["BoomPlant.x_mount"][1:], jacobi["Tractor.x_mount"][:-1])
    tip_rate = np.abs(np.gradient(jacobi["BoomPlant.tip_left"], 1e-3)).max()
    # the chain Track -> Tractor -> BoomPlant shifts by up to two steps: bounded by the tip rate
    assert np.abs(gs["BoomPlant.tip_left"] - jacobi["BoomPlant.tip_left"]).max() < 3 * 1e-3 * tip_rate


def test_external_inputs_drive_inputs_and_are_interpolated(fmu):
    system = boom_suspension(fmu("Track", 2).parent.parent, 2)
    plant_only = type(system)("plant", (ComponentSpec("BoomPlant", fmu("BoomPlant", 2), {"noise_rms": 0.0}),), ())
    table = np.zeros(3, dtype=[("time", float), ("BoomPlant.u_left", float), ("BoomPlant.u_right", float)])
    table["time"] = [0.0, 1.0, 2.0]
    table["BoomPlant.u_left"] = [0.0, 0.01, 0.01]
    r = simulate_system(plant_only, 2.0, 0.1, inputs=table, outputs=["BoomPlant.u_left", "BoomPlant.rod_left"],
                        progress=False)
    # a recorded input shows the value applied during the step that ended at the row's time
    np.testing.assert_allclose(r["BoomPlant.u_left"][1:12], np.linspace(0, 0.01, 11), atol=1e-15)
    assert r["BoomPlant.rod_left"][-1] > 0.005


def test_external_inputs_from_csv_through_the_command_line(fmu, tmp_path, capsys):
    from sprayboom.cosim.ssp import write_ssp
    from sprayboom.cosim.system import System

    ssp = write_ssp(System("plant", (ComponentSpec("BoomPlant", fmu("BoomPlant", 3)),), ()), tmp_path / "p.ssp")
    (tmp_path / "u.csv").write_text('"time","BoomPlant.u_left"\n0,0\n1,0.02\n')
    out = tmp_path / "r.csv"
    assert cli_main(["simulate", str(ssp), "--stop-time", "1", "--step-size", "0.001", "--output", str(out),
                     "--input", str(tmp_path / "u.csv"), "--set", "BoomPlant.noise_rms=0",
                     "--record", "BoomPlant.u_left"]) == 0
    printed = capsys.readouterr().out
    assert "set BoomPlant.noise_rms = 0" in printed and "wrote" in printed
    lines = out.read_text().splitlines()
    assert lines[0] == '"time","BoomPlant.u_left"' and len(lines) == 1002
    assert float(lines[-1].split(",")[1]) == pytest.approx(0.02 * 0.999)


def test_unknown_component_or_variable_in_a_connection_is_named(fmu_dir):
    system = boom_suspension(fmu_dir, 2)
    bad = type(system)(system.name, system.components,
                       system.connections + (Connection("Trailer.x", "BoomPlant.u_left"),))
    with pytest.raises(SystemDescriptionError, match="unknown component 'Trailer'"):
        simulate_system(bad, 1.0, 1e-3, progress=False)
    bad = type(system)(system.name, system.components,
                       system.connections[:-1] + (Connection("BoomController.u_middle", "BoomPlant.u_right"),))
    with pytest.raises(SystemDescriptionError, match=r"BoomController \(BoomController.fmu\) has no variable 'u_middle'"):
        simulate_system(bad, 1.0, 1e-3, progress=False)
    with pytest.raises(SystemDescriptionError, match="input BoomPlant.u_left is driven twice"):
        check_system(type(system)(system.name, system.components,
                                  system.connections + (Connection("BoomController.u_right", "BoomPlant.u_left"),)))


def test_units_of_different_base_units_are_refused_naming_the_connection(fmu_dir):
    """m/s cannot convert into m (SSP 1.0 converts only units of equal base-unit exponents), with a
    linear transformation or without; suppressing unit conversion lets the transformation through."""
    system = boom_suspension(fmu_dir, 2)
    for factor in (1.0, 0.5):
        wrong = tuple(Connection("Tractor.v_mount", "BoomPlant.x_mount", factor) if c.target == "BoomPlant.x_mount"
                      else c for c in system.connections)
        with pytest.raises(SystemDescriptionError, match=r"connection Tractor.v_mount -> BoomPlant.x_mount: unit "
                                                         r"'m/s' \(m s-1\) cannot be converted to 'm' \(m\): "
                                                         "different base units"):
            simulate_system(type(system)(system.name, system.components, wrong), 1.0, 1e-3, progress=False)
    meant = tuple(Connection("Tractor.v_mount", "BoomPlant.x_mount", 0.5, suppress_unit_conversion=True)
                  if c.target == "BoomPlant.x_mount" else c for c in system.connections)
    r = simulate_system(type(system)(system.name, system.components, meant), 0.01, 1e-3, progress=False,
                        outputs=["Tractor.v_mount", "BoomPlant.x_mount"])
    np.testing.assert_array_equal(r["BoomPlant.x_mount"][1:], 0.5 * r["Tractor.v_mount"][1:])


def test_an_fmu_error_carries_that_fmus_log(fmu_dir, tmp_path, capsys):
    system = boom_suspension(fmu_dir, 2)
    with pytest.raises(FMUError, match=r"BoomPlant.*during initialization(.|\n)*d_rod = 0.05 m must be smaller "
                                       r"than d_piston = 0.04 m"):
        simulate_system(system, 1.0, 1e-3, parameters={"BoomPlant.d_rod": 0.05}, progress=False)
    from sprayboom.cosim.ssp import write_ssp

    ssp = write_ssp(system, tmp_path / "s.ssp")
    out = tmp_path / "never.csv"
    assert cli_main(["simulate", str(ssp), "--stop-time", "1", "--step-size", "0.001", "--output", str(out),
                     "--set", "BoomPlant.d_rod=0.05"]) == 1
    assert "d_rod = 0.05 m must be smaller than d_piston" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "never.csv.part").exists()  # no half-written output


def test_a_missing_fmu_file_is_named(fmu_dir, tmp_path):
    system = boom_suspension(fmu_dir, 2)
    missing = system.with_component(ComponentSpec("Tractor", tmp_path / "Tractor.fmu"))
    with pytest.raises(SystemDescriptionError, match=f"FMU file {tmp_path / 'Tractor.fmu'} does not exist"):
        simulate_system(missing, 1.0, 1e-3, progress=False)


def test_a_step_off_the_controller_sample_period_samples_on_its_grid(fmu_dir):
    # 1.5 ms steps on Ts = 1 ms: the controller samples on its grid inside the steps
    system = boom_suspension(fmu_dir, 2)
    r = simulate_system(system, 0.3, 1.5e-3, outputs=["BoomController.u_left", "BoomPlant.tip_left"],
                        progress=False)
    assert np.all(np.isfinite(r["BoomController.u_left"])) and np.any(r["BoomController.u_left"] != 0.0)


def test_bad_run_arguments_are_refused(fmu_dir):
    system = boom_suspension(fmu_dir, 2)
    with pytest.raises(ValueError, match="not a positive multiple of step_size"):
        simulate_system(system, 1.0, 3e-3, progress=False)
    with pytest.raises(ValueError, match="scheme must be one of"):
        simulate_system(system, 1.0, 1e-3, scheme="newton", progress=False)
    with pytest.raises(SystemDescriptionError, match="cannot record 'BoomPlant.nothing'"):
        simulate_system(system, 1.0, 1e-3, outputs=["BoomPlant.nothing"], progress=False)


@pytest.mark.parametrize("engine", ["c", "python"])
def test_a_monitor_sees_every_chunk_and_ends_the_run_where_it_says(fmu_dir, engine):
    system = boom_suspension(fmu_dir, 2, controller_enabled=False)
    full = simulate_system(system, 4.0, 1e-3, outputs=TIPS, progress=False, engine=engine)
    seen = []

    def monitor(times, rows):
        seen.append((times.copy(), rows.copy()))
        return times[-1] >= 2.5 - 1e-9

    stopped = simulate_system(system, 4.0, 1e-3, outputs=TIPS, progress=False, engine=engine, monitor=monitor,
                              monitor_interval=0.5)
    # the initial row, then chunks of 0.5 s; the run ends with the chunk the monitor stopped at
    assert [round(float(t[-1]), 9) for t, _ in seen] == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    assert stopped["time"][-1] == pytest.approx(2.5) and stopped.size == 2501
    np.testing.assert_array_equal(np.concatenate([r for _, r in seen]), np.column_stack([stopped[n] for n in TIPS]))
    # up to the stop, the run is the uninterrupted one bit for bit
    for name in TIPS:
        np.testing.assert_array_equal(stopped[name], full[name][:2501])


def test_a_monitor_interval_off_the_step_is_refused(fmu_dir):
    from sprayboom.common.errors import InputError

    system = boom_suspension(fmu_dir, 2)
    with pytest.raises(InputError, match="monitor_interval = 0.0005 s must be a multiple of step_size"):
        simulate_system(system, 1.0, 1e-3, outputs=TIPS, progress=False, monitor=lambda t, r: False,
                        monitor_interval=5e-4)
