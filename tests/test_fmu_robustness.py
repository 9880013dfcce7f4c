"""Bad calls and bad values: the FMU returns Error with a message naming the culprit, loses
nothing and never crashes; instances are independent; reset and FMU state restore exactly."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

from sprayboom.common.errors import FMUError
from sprayboom.cosim.component import Component

VERSIONS = (2, 3)


def stepped(component: Component, n: int, h: float = 1e-3, t0: float = 0.0, u: float = 0.02) -> np.ndarray:
    """Step n times with a fixed setpoint, returning tip_left and a_left after each step."""
    port_in = component.real_port(["u_left", "u_right"])
    port_out = component.real_port(["tip_left", "a_left", "pA_left"])
    out = np.empty((n, 3))
    for k in range(n):
        port_in.values[0], port_in.values[1] = u * math.sin(7.0 * (t0 + k * h)), -u
        port_in.write()
        component.do_step(t0 + k * h, h)
        port_out.read()
        out[k] = port_out.array()
    return out


@pytest.mark.parametrize("version", VERSIONS)
def test_calls_in_the_wrong_state_return_error_with_a_message(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        with pytest.raises(FMUError, match="illegal call sequence"):
            c.do_step(0.0, 1e-3)
        with pytest.raises(FMUError, match="ExitInitializationMode: not allowed"):
            c.exit_initialization()
        c.initialize(0.0)
        with pytest.raises(FMUError, match="fixed parameter m_frame cannot be set"):
            c.set_values({"m_frame": 40.0})
        with pytest.raises(FMUError, match="is an output and cannot be set"):
            c.set_values({"tip_left": 1.0})
        stepped(c, 10)
        c.terminate()
        with pytest.raises(FMUError, match="not allowed in state 'terminated'"):
            c.do_step(0.01, 1e-3)
        c._call("reset", c.fmu.reset)  # and the instance is still usable
        c.initialize(0.0)
        assert np.all(np.isfinite(stepped(c, 10)))


@pytest.mark.parametrize("version", VERSIONS)
def test_non_finite_inputs_are_refused_and_lose_nothing(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        c.initialize(0.0)
        c.set_values({"u_left": 0.01})
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(FMUError, match=r"u_left = .* is not a finite number"):
                c.set_values({"u_left": bad})
        assert c.get_values(["u_left"]) == [0.01]  # the old value is kept
        assert np.all(np.isfinite(stepped(c, 5)))


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name, value", [("m_frame", 0.0), ("m_arm", -20.0), ("d_piston", 0.0),
                                         ("d_piston", -0.04), ("stroke", 0.0), ("V_hose", -1e-4),
                                         ("solver_step", 0.0), ("EI_arm", math.nan)])
def test_non_physical_parameters_are_refused_naming_the_variable(plant_fmu, version, name, value):
    with Component(plant_fmu(version)) as c:
        with pytest.raises(FMUError, match=rf"{name} = \S+ (must be > 0|is not a finite number)"):
            c.set_values({name: value})


@pytest.mark.parametrize("version", VERSIONS)
def test_inconsistent_parameters_are_refused_at_initialization(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        c.set_values({"d_rod": 0.05})
        with pytest.raises(FMUError, match="d_rod = 0.05 m must be smaller than d_piston"):
            c.initialize(0.0)


@pytest.mark.parametrize("version", VERSIONS)
def test_non_positive_steps_are_refused(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        c.initialize(0.0)
        for h in (0.0, -1e-3, math.nan):
            with pytest.raises(FMUError, match="communicationStepSize = .* must be a finite number > 0"):
                c.do_step(0.0, h)
        with pytest.raises(FMUError, match="does not match the FMU time"):
            c.do_step(0.5, 1e-3)
        assert np.all(np.isfinite(stepped(c, 5)))


@pytest.mark.parametrize("version", VERSIONS)
def test_two_instances_stepped_alternately_match_a_single_instance(plant_fmu, version):
    with Component(plant_fmu(version), "single") as single:
        single.initialize(0.0)
        expected_a = stepped(single, 400, u=0.02)
    with Component(plant_fmu(version), "one") as one, Component(plant_fmu(version), "two") as two:
        one.initialize(0.0)
        two.set_values({"F_coulomb": 400.0, "static_ratio": 1.25})
        two.initialize(0.0)
        got_a, got_b = [], []
        for k in range(400):
            got_a.append(stepped(one, 1, t0=k * 1e-3, u=0.02)[0])
            got_b.append(stepped(two, 1, t0=k * 1e-3, u=0.03)[0])
    np.testing.assert_array_equal(np.array(got_a), expected_a)
    assert not np.allclose(np.array(got_b), expected_a)


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_restores_the_start_state(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        c.set_values({"F_coulomb": 250.0})
        c.initialize(0.0)
        first = stepped(c, 300)
        c._call("reset", c.fmu.reset)
        c.enter_initialization(0.0)
        assert c.get_values(["F_coulomb"]) == [200.0]  # start values are back
        c.set_values({"F_coulomb": 250.0})
        c.exit_initialization()
        np.testing.assert_array_equal(stepped(c, 300), first)


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_get_set_and_serialization_round_trip_exactly(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        f = c.fmu
        c.initialize(0.0)
        stepped(c, 200)
        state = f.getFMUState() if version == 3 else f.getFMUstate()
        blob = f.serializeFMUState(state) if version == 3 else f.serializeFMUstate(state)
        after = stepped(c, 300, t0=0.2)
        (f.setFMUState if version == 3 else f.setFMUstate)(state)
        np.testing.assert_array_equal(stepped(c, 300, t0=0.2), after)
        restored = (f.deserializeFMUState if version == 3 else f.deSerializeFMUstate)(blob)
        (f.setFMUState if version == 3 else f.setFMUstate)(restored)
        np.testing.assert_array_equal(stepped(c, 300, t0=0.2), after)
        (f.freeFMUState if version == 3 else f.freeFMUstate)(state)
        (f.freeFMUState if version == 3 else f.freeFMUstate)(restored)
        with pytest.raises(FMUError, match="serialized state has 5 bytes"):
            c._call("deserialize", f.deserializeFMUState if version == 3 else f.deSerializeFMUstate, b"bogus")


def test_fmi3_accepts_a_null_logger_and_still_refuses_bad_calls(plant_fmu):
    with Component(plant_fmu(3)) as c:  # for its loaded library and token
        dll = c.fmu.dll
        token = c.model_description.guid.encode()
        resources = str(c._unzip / "resources").encode() + b"/"
        dll.fmi3InstantiateCoSimulation.restype = ctypes.c_void_p
        no_logger, no_update = fmi3LogMessageCallback(), fmi3IntermediateUpdateCallback()  # NULL pointers
        instance = dll.fmi3InstantiateCoSimulation(b"quiet", token, resources, False, True, False, False,
                                                   None, 0, None, no_logger, no_update)
        assert instance
        instance = ctypes.c_void_p(instance)
        flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
        assert dll.fmi3DoStep(instance, 0.0, 1e-3, True, *[ctypes.byref(x) for x in flags]) == 3  # Error
        dll.fmi3FreeInstance(instance)


@pytest.mark.parametrize("version", VERSIONS)
def test_a_wrong_instantiation_token_is_refused(plant_fmu, version):
    with Component(plant_fmu(version)) as c:
        c.model_description.guid = "{00000000-0000-0000-0000-000000000000}"
        with pytest.raises(FMUError, match="does not match this build"):
            c._instantiate(False)


@pytest.mark.parametrize("version", VERSIONS)
def test_setting_an_input_to_the_value_it_holds_changes_no_output(plant_fmu, version):
    """Outputs after a step use the mount extrapolated to the step's end (the state was integrated
    against it); setting a mount input to the value it holds must not move them, and setting a
    new value must."""
    names = ["a_left", "a_right", "rod_left", "rod_right", "tip_left"]
    with Component(plant_fmu(version)) as c:
        c.set_values({"noise_rms": 0.0})
        c.initialize(0.0)
        for k in range(50):
            t = k * 1e-3
            c.set_values({"x_mount": 0.01 * math.sin(9.0 * t), "v_mount": 0.09 * math.cos(9.0 * t)})
            c.do_step(t, 1e-3)
        before = c.get_values(names)
        held = c.get_values(["x_mount", "v_mount"])
        c.set_values({"x_mount": held[0], "v_mount": held[1]})
        assert c.get_values(names) == before
        c.set_values({"x_mount": held[0] + 1e-4})
        assert c.get_values(["rod_left"]) != before[2:3]
