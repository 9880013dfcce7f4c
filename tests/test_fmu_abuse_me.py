"""The abuse matrix for Model Exchange: every FMU (4 models x FMI 2/3) instantiated for Model
Exchange and driven through wrong call sequences and bad values. The rule of
tests/test_fmu_abuse.py holds: a bad call returns Error with a logged message naming what was
wrong and changes nothing; nothing crashes. tests/test_fmu_sanitizers.py runs this module on
AddressSanitizer/UndefinedBehaviorSanitizer builds too."""

from __future__ import annotations

import math

from tests.fmi_raw import ERROR, OK, Instance
from tests.test_fmu_abuse import refused


def integrating(target) -> Instance:
    """A Model Exchange instance in continuous-time mode after the initial event."""
    inst = target.instantiate(model_exchange=True)
    assert inst.handle, inst.text
    inst.start_integration()
    return inst


def euler(inst: Instance, t: float, n: int, h: float = 1e-5) -> float:
    """n explicit Euler steps of h from t, each completed; the time reached."""
    for _ in range(n):
        status, x = inst.get_states()
        assert status == OK, inst.text
        status, dx = inst.derivatives()
        assert status == OK and all(math.isfinite(v) for v in dx), inst.text
        t += h
        assert inst.set_time(t) == OK and inst.set_states([a + h * b for a, b in zip(x, dx)]) == OK, inst.text
        assert inst.completed_step()[0] in (OK, 1), inst.text
    return t


def test_states_derivatives_and_indicators_before_initialization_are_refused(target):
    inst = target.instantiate(model_exchange=True)
    try:
        nx, nz = target.n_states, target.n_indicators
        refused(inst, inst.get_states()[0], "not allowed in state 'instantiated'")
        refused(inst, inst.derivatives()[0], "not allowed in state 'instantiated'")
        refused(inst, inst.indicators()[0], "not allowed in state 'instantiated'")
        assert inst.nominals()[0] == OK  # a property of the model, known from the start
        refused(inst, inst.set_time(1.0), "not allowed in state 'instantiated'")
        refused(inst, inst.set_states([0.0] * nx), "not allowed in state 'instantiated'")
        refused(inst, inst.enter_event_mode(), "not allowed")
        refused(inst, inst.update_discrete()[0], "not allowed")
        refused(inst, inst.enter_continuous(), "not allowed")
        refused(inst, inst.completed_step()[0], "not allowed")
        inst.setup(0.0)
        assert inst.enter_init() == OK
        assert inst.get_states()[0] == OK and inst.derivatives()[0] == OK  # computed from the parameters
        assert inst.indicators(nz)[0] == OK
    finally:
        inst.free()


def test_non_finite_states_and_times_are_refused_and_change_nothing(target):
    inst = integrating(target)
    try:
        nx = target.n_states
        _, x = inst.get_states()
        for bad in (math.nan, math.inf, -math.inf):
            refused(inst, inst.set_time(bad), "time =")
            if nx:
                for j in (0, nx - 1):
                    crafted = list(x)
                    crafted[j] = bad
                    refused(inst, inst.set_states(crafted), "is not a finite number")
                    assert inst.get_states() == (OK, x)
        refused(inst, inst.set_time(2e10), "beyond")
        refused(inst, inst.set_time(-1.0), "before the start time")
        euler(inst, 0.0, 20)
    finally:
        inst.free()


def test_wrong_lengths_and_null_arrays_are_refused(target):
    inst = integrating(target)
    try:
        nx, nz = target.n_states, target.n_indicators
        for n in (nx + 1, nx + 100):
            refused(inst, inst.get_states(n)[0], f"nx = {n}")
            refused(inst, inst.derivatives(n)[0], f"nx = {n}")
            refused(inst, inst.nominals(n)[0], f"nx = {n}")
            refused(inst, inst.set_states([0.0] * n), f"nx = {n}")
        refused(inst, inst.indicators(nz + 1)[0], f"nEventIndicators = {nz + 1}")
        if nx:
            refused(inst, inst.get_states(nx - 1)[0], f"nx = {nx - 1}")
            refused(inst, inst.get_states(nx, null=True)[0], "NULL array")
            refused(inst, inst.derivatives(nx, null=True)[0], "NULL array")
            refused(inst, inst.set_states([], nx, null=True), "NULL array")
        if nz:
            refused(inst, inst.indicators(nz, null=True)[0], "NULL array")
        euler(inst, 0.0, 5)
    finally:
        inst.free()


def test_the_other_interfaces_functions_are_refused_by_name(target):
    me = integrating(target)
    cs = target.instantiate()
    try:
        refused(me, me.do_step(0.0, 1e-3), "co-simulation function", "Model Exchange")
        cs.initialize()
        refused(cs, cs.set_time(1.0), "Model Exchange function", "co-simulation")
        refused(cs, cs.get_states()[0], "Model Exchange function")
        refused(cs, cs.enter_event_mode(), "Model Exchange function" if target.version == 2 else "Model Exchange")
        refused(cs, cs.completed_step()[0], "Model Exchange function")
        assert cs.do_step(0.0, 1e-3) == OK, cs.text
    finally:
        me.free()
        cs.free()


def test_event_mode_calls_in_the_wrong_mode_are_refused(target):
    inst = integrating(target)
    try:
        refused(inst, inst.update_discrete()[0], "not allowed in state 'continuous-time mode'")
        refused(inst, inst.enter_continuous(), "not allowed in state 'continuous-time mode'")
        assert inst.enter_event_mode() == OK
        refused(inst, inst.enter_event_mode(), "not allowed in state 'event mode'")
        refused(inst, inst.completed_step()[0], "not allowed in state 'event mode'")
        for _ in range(3):  # event iteration: repeating the update is harmless
            status, needs, _ = inst.update_discrete()
            assert status == OK and not needs, inst.text
        assert inst.enter_continuous() == OK
        euler(inst, 0.0, 5)
        assert inst.terminate() == OK
        refused(inst, inst.set_time(1.0), "not allowed in state 'terminated'")
        assert inst.get_states()[0] == OK  # the final values stay readable
    finally:
        inst.free()


def test_tunable_parameters_change_at_events_only(raw_fmu):
    fmu = raw_fmu("BoomController", 2)
    inst = integrating(fmu)
    try:
        enabled = fmu.variables["enabled"]
        refused(inst, inst.set("bool", [enabled.vr], [False]), "cannot be set in state 'continuous-time mode'")
        assert inst.enter_event_mode() == OK
        assert inst.set("bool", [enabled.vr], [False]) == OK, inst.text
        assert inst.update_discrete()[0] == OK and inst.enter_continuous() == OK
    finally:
        inst.free()


def test_fmu_states_round_trip_across_modes_and_not_across_interfaces(target):
    """A state taken in continuous-time mode and restored after an event goes on exactly; a
    serialized Model Exchange state is refused by a co-simulation instance and the reverse."""
    inst = integrating(target)
    cs = target.instantiate()
    try:
        t = euler(inst, 0.0, 10)
        status, saved = inst.get_state()
        assert status == OK, inst.text
        _, x_saved = inst.get_states()
        t_end = euler(inst, t, 10)
        _, x_end = inst.get_states()
        assert inst.enter_event_mode() == OK  # restored in another mode, the state's mode comes back
        assert inst.set_state(saved) == OK, inst.text
        assert inst.get_states() == (OK, x_saved)
        refused(inst, inst.update_discrete()[0], "not allowed in state 'continuous-time mode'")
        assert euler(inst, t, 10) == t_end and inst.get_states() == (OK, x_end)
        status, blob = inst.serialize(saved)
        assert status == OK
        status, copy = inst.deserialize(blob)
        assert status == OK and inst.set_state(copy) == OK and inst.get_states() == (OK, x_saved)
        cs.initialize()
        status, _ = cs.deserialize(blob)
        refused(cs, status, "cannot be used by a co-simulation instance")
        _, cs_state = cs.get_state()
        _, cs_blob = cs.serialize(cs_state)
        status, _ = inst.deserialize(cs_blob)
        refused(inst, status, "cannot be used by a Model Exchange instance")
        assert inst.free_state(saved) == OK and inst.free_state(copy) == OK
        assert cs.free_state(cs_state) == OK
    finally:
        inst.free()
        cs.free()


def test_reset_returns_a_model_exchange_instance_to_its_start(target):
    inst = integrating(target)
    try:
        _, x0 = inst.get_states()
        euler(inst, 0.0, 10)
        assert inst.reset() == OK
        inst.start_integration()
        assert inst.get_states() == (OK, x0)
    finally:
        inst.free()


def test_a_failing_derivative_is_an_error_not_a_value(raw_fmu):
    """States a solver may try (far out, but finite) that make the equations overflow: the
    derivative call returns Error naming the state, and the instance is in the error state."""
    fmu = raw_fmu("BoomPlant", 3)
    inst = integrating(fmu)
    try:
        _, x = inst.get_states()
        huge = [1e300] * len(x)
        assert inst.set_states(huge) == OK  # finite: accepted
        status, _ = inst.derivatives()
        assert status == ERROR and "is not finite" in inst.text and "der(" in inst.text, inst.text
        refused(inst, inst.set_time(1.0), "not allowed in state 'error'")
        assert inst.reset() == OK
    finally:
        inst.free()
