"""The friction compensation: the dead band measured on the rig, the dead-band inverse of the
controller FMU on the plant FMU, and its place in the design file."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sprayboom.fmubuild.build import build_model
from sprayboom.fmubuild.design_file import (DesignFileError, FrictionCompensation, pass_through_design, read_design_file,
                                            write_design_file)
from sprayboom.identification.deadband import identify_deadband
from sprayboom.plant.parameters import default_parameters
from sprayboom.plant.rig import run_experiment, through_compensator
from sprayboom.plant.simulate import simulate_plant


@pytest.fixture(scope="module")
def deadband(plant_fmu):
    return identify_deadband(plant_fmu(2))


@pytest.fixture(scope="module")
def compensators(tmp_path_factory, deadband):
    """Pass-through controller FMUs (FMI 2) with the compensation of the identified dead band, on and off."""
    out = tmp_path_factory.mktemp("compensators")
    paths = {}
    for on in (True, False):
        design = pass_through_design(1e-3, FrictionCompensation(on, deadband.extend_m, deadband.retract_m))
        path = write_design_file(out / f"pass_through_{on}.json", design)
        (paths[on],) = build_model("BoomController", out / str(on), (2,), design_file=path)
    return paths


def test_the_dead_band_follows_the_friction_over_the_loop_gain(deadband):
    """Extending, the bore area carries the load: the dead band is near the kinetic seal friction
    over Kp A_bore (the seal's share of the friction; sledge and pressure terms add a little);
    retracting, the annulus is 4.27 times smaller and the rod-side pressure presses the seal too."""
    p = default_parameters()
    area_bore = math.pi / 4 * p["d_piston"] ** 2
    expected_extend = p["dither_factor"] * p["F_coulomb"] / (p["Kp"] * area_bore)
    assert deadband.extend_m == pytest.approx(expected_extend, rel=0.25)
    assert 3.0 < deadband.retract_m / deadband.extend_m < 7.0
    for lag in deadband.lags:  # each lag exceeds the dead band: the speed adds to it
        assert lag.extending > deadband.extend_m and lag.retracting > deadband.retract_m
    assert {lag.side for lag in deadband.lags} == {"left", "right"}


def test_the_compensation_cuts_the_tracking_error_of_a_small_sine(plant_fmu, compensators):
    """A 5 mm, 0.5 Hz setpoint on both cylinders, less than the retracting dead band: alone, the
    rods hardly move (their motion at the setpoint's frequency is under 10 % of it); behind the
    compensation they follow at over half of it, and the RMS tracking error falls by over 25 %
    (what remains is the static friction's 40 % above the kinetic dead band that the inverse
    takes, and the slow retraction of the small annulus)."""
    frequency, amplitude = 0.5, 0.005
    t = np.arange(0.0, 12.0, 1e-3)
    u = amplitude * np.sin(2 * np.pi * frequency * t)
    outputs = ["rod_left", "rod_right"]
    alone = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, outputs=outputs)
    compensated = _rods_through(plant_fmu(2), compensators[True], t, np.column_stack([u, u]))
    after = t >= 4.0
    basis = np.column_stack([np.sin(2 * np.pi * frequency * t[after]), np.cos(2 * np.pi * frequency * t[after]),
                             np.ones(after.sum())])

    def gain(rod):
        c = np.linalg.lstsq(basis, rod[after], rcond=None)[0]
        return math.hypot(c[0], c[1]) / amplitude

    for i, name in enumerate(outputs):
        error_alone = np.std(u[after] - alone[name][after])
        error_compensated = np.std(u[after] - compensated[after, i])
        assert gain(alone[name]) < 0.1 and gain(compensated[:, i]) > 0.5, name
        assert error_compensated < 0.75 * error_alone, (name, error_alone, error_compensated)


def _rods_through(plant, compensator, t, setpoints):
    from sprayboom.cosim.master import simulate_system
    from sprayboom.cosim.system import ComponentSpec, Connection, System

    system = System("rig", (ComponentSpec("C", compensator), ComponentSpec("P", plant)),
                    tuple(Connection(f"C.u_{s}", f"P.u_{s}") for s in ("left", "right")))
    result = simulate_system(system, float(t[-1]), 1e-3, inputs={"time": t, "C.a_left": setpoints[:, 0],
                                                                 "C.a_right": setpoints[:, 1]},
                             outputs=["P.rod_left", "P.rod_right"], progress=False)
    return np.column_stack([result["P.rod_left"], result["P.rod_right"]])


def test_a_pass_through_without_compensation_leaves_the_rig_as_it_was(plant_fmu, compensators):
    rng = np.random.default_rng(3)
    period = 0.01 * rng.standard_normal(1000)
    alone = run_experiment(plant_fmu(2), "random", period, 1000.0, "differential", 2)
    through = run_experiment(plant_fmu(2), "random", period, 1000.0, "differential", 2,
                             compensator=compensators[False])
    assert np.allclose(through.a, alone.a, rtol=0, atol=1e-9 * np.abs(alone.a).max())
    assert np.array_equal(through.u, alone.u)  # the FRF's input is the excitation either way
    compensated = through_compensator(plant_fmu(2), compensators[True], np.arange(2000) / 1000.0, alone.u)
    assert np.abs(compensated - alone.a).max() > 0.1 * np.abs(alone.a).max()


def test_the_design_file_carries_the_compensation(tmp_path):
    design = pass_through_design(1e-3, FrictionCompensation(True, 0.002, 0.011))
    path = write_design_file(tmp_path / "d.json", design)
    back = read_design_file(path)
    assert back.friction_compensation == FrictionCompensation(True, 0.002, 0.011)
    _, starts = back.table_inputs()
    assert starts["fc_enabled"] is True and starts["fc_deadband_retract"] == 0.011
    assert read_design_file(write_design_file(tmp_path / "none.json", pass_through_design(1e-3))
                            ).friction_compensation is None


@pytest.mark.parametrize("block, field", [
    ({"enabled": "yes", "deadband_extend": 0.0, "deadband_retract": 0.0}, "friction_compensation.enabled"),
    ({"enabled": True, "deadband_extend": -0.001, "deadband_retract": 0.0}, "friction_compensation.deadband_extend"),
    ({"enabled": True, "deadband_extend": 0.0, "deadband_retract": 0.5}, "friction_compensation.deadband_retract"),
    ({"enabled": True, "deadband_extend": 0.0, "deadband_retract": 0.0, "gain": 1}, "friction_compensation.gain"),
    ([], "friction_compensation"),
])
def test_a_bad_compensation_block_is_refused_naming_the_field(tmp_path, block, field):
    doc = pass_through_design(1e-3).to_document()
    doc["friction_compensation"] = block
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(DesignFileError) as info:
        read_design_file(path)
    assert info.value.field == field and str(path) in str(info.value)
