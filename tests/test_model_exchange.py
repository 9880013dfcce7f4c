"""Model Exchange beside co-simulation in every FMU (issue 21): the model descriptions declare
both, the states, derivatives and event indicators match the C tables, and the results of
host solvers agree with co-simulation.

The agreement runs feed the same recorded inputs to both interfaces through fmpy (CVode for Model
Exchange, 1 ms steps for co-simulation). BoomPlant's reference is the co-simulation converged in
its sub-step (solver_step 20 us): the default 0.2 ms sub-step is itself about 1 % off on the tips
over 20 s (benchmarks/model_exchange.py prints both)."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy import simulate_fmu

from sprayboom.cosim.master import simulate_system
from sprayboom.fmubuild.variables import load_model_table
from sprayboom.models.mount_replay import replay_system
from sprayboom.models.suspension import boom_suspension
from tests.fmi_raw import OK
from tests.me_host import MOUNT, relative_error, run_closed_loop, table

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
ALL = [(m, v) for m in MODELS for v in (2, 3)]
WHEELS = ("z_fl", "z_fr", "z_rl", "z_rr")


@pytest.fixture(scope="module")
def rough_run(fmu_dir):
    """20 s on the rough track, controller off, co-simulated at 1 ms: the wheel elevations and
    the mount motion, the inputs the agreement runs replay."""
    names = [f"Track.{w}" for w in WHEELS] + [f"Tractor.{m}" for m in MOUNT]
    rec = simulate_system(boom_suspension(fmu_dir, 2), 20.0, 1e-3, parameters={"BoomController.enabled": False},
                          outputs=names, progress=False)
    return rec["time"], {n.split(".")[1]: rec[n] for n in names}


# ---------------------------------------------------------------------------------------------
# the model descriptions
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model, version", ALL, ids=[f"{m}-fmi{v}" for m, v in ALL])
def test_both_interfaces_and_the_states_of_the_table(fmu, raw_fmu, model, version):
    md = fmpy.read_model_description(str(fmu(model, version)))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == model
    t = load_model_table(model) if model != "BoomController" else None
    n_states = {"Track": 0, "Tractor": 14, "BoomPlant": 28, "BoomController": 0}[model]
    n_indicators = {"Track": 0, "Tractor": 4, "BoomPlant": 13, "BoomController": 0}[model]
    assert md.numberOfContinuousStates == n_states and md.numberOfEventIndicators == n_indicators
    by_vr = {v.valueReference: v for v in md.modelVariables}
    states = [d.variable.derivative for d in md.derivatives]
    assert [s.name for s in states] == ([st.name for st in t.states] if t else [])
    assert [d.variable.name for d in md.derivatives] == [f"der({s.name})" for s in states]
    nominals = [float(s.nominal) for s in states]
    if t:
        assert nominals == [st.nominal for st in t.states]
        assert [by_vr[t.state_value_reference(k)].name for k in range(n_states)] == [s.name for s in states]
    # the C tables: counts, nominals, and the states read by value reference are the state vector
    inst = raw_fmu(model, version).instantiate(model_exchange=True)
    try:
        status, got = inst.nominals()
        assert status == OK and got == nominals, inst.text
        inst.initialize()
        status, x = inst.get_states()
        assert status == OK, inst.text
        if states:
            assert inst.get("real", [s.valueReference for s in states])[1] == x
            status, dx = inst.derivatives()
            assert status == OK and inst.get("real", [d.variable.valueReference for d in md.derivatives])[1] == dx
        refused = inst.get_states(n=n_states + 1)[0]
        assert refused != OK and f"has {n_states}" in inst.text
    finally:
        inst.free()


def test_declared_derivative_dependencies_hold(raw_fmu):
    """A derivative with declared dependencies changes with nothing else: each state is perturbed
    in turn and the derivatives that must not see it stay the same."""
    for model in ("Tractor", "BoomPlant"):
        t = load_model_table(model)
        inst = raw_fmu(model, 2).instantiate(model_exchange=True)
        try:
            inst.start_integration()
            _, x = inst.get_states()
            _, base = inst.derivatives()
            names = [st.name for st in t.states]
            for j in range(len(names)):
                bumped = list(x)
                bumped[j] += 1e-3 * t.states[j].nominal + 1e-9
                assert inst.set_states(bumped) == OK, inst.text
                _, dx = inst.derivatives()
                for k, st in enumerate(t.states):
                    if st.depends_on is not None and names[j] not in st.depends_on:
                        assert dx[k] == base[k], f"{model}: der({st.name}) changes with {names[j]}"
            assert inst.set_states(x) == OK
        finally:
            inst.free()


# ---------------------------------------------------------------------------------------------
# agreement with co-simulation
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", (2, 3))
def test_track_as_model_exchange_reproduces_co_simulation(fmu, version):
    path = str(fmu("Track", version))
    cs = simulate_fmu(path, stop_time=20.0, output_interval=1e-3, fmi_type="CoSimulation")
    me = simulate_fmu(path, stop_time=20.0, output_interval=1e-3, fmi_type="ModelExchange", solver="CVode")
    for n in cs.dtype.names[1:]:
        assert np.array_equal(me[n], cs[n]), n  # a function of time in both: the same numbers


def test_tractor_as_model_exchange_agrees_with_co_simulation(fmu, rough_run):
    time, signals = rough_run
    inputs = table(WHEELS, time, signals)
    path = str(fmu("Tractor", 2))
    cs = simulate_fmu(path, stop_time=20.0, output_interval=1e-3, fmi_type="CoSimulation", input=inputs, output=MOUNT)
    me = simulate_fmu(path, stop_time=20.0, output_interval=1e-3, fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=1e-6, input=inputs, output=MOUNT)
    for n in MOUNT:
        assert relative_error(cs[n], cs["time"], me["time"], me[n]) < 0.01, n  # measured 0.1-0.2 %


def stuck(time: np.ndarray, rod: np.ndarray) -> np.ndarray:
    """Where a rod stands still (below 1 mm/s): its stick phases."""
    return np.abs(np.gradient(rod, time)) < 1e-3


@pytest.mark.slow
def test_boom_plant_as_model_exchange_converges_to_co_simulation(fmu, rough_run):
    """8 s of the rough track's mount motion, open loop, against the co-simulation converged in its
    sub-step (20 us). At rtol 1e-6: the tips within 1 % of their RMS (measured 0.08 %), the rods
    within 5 % (0.9 and 3.2 %) and over three times closer than at rtol 1e-5, the rods' slip
    phases (moving faster than 1 mm/s) the same samples (intersection over union above 0.95;
    measured 0.985, 0.963). So the result converges to co-simulation's although the check valves
    that hold a vented chamber at tank pressure have no event indicator (variables.toml says why):
    CVode's error control takes that kink. (20 s, benchmarks/model_exchange.py: rods 4.1-5.5, 1.0-1.5
    and 0.36 % at rtol 1e-5, 1e-6, 1e-7; the default 0.2 ms sub-step is itself 3-13 % off on the rods.)"""
    time, signals = rough_run
    stop = 8.0
    keep = time <= stop + 1e-9
    inputs = table(MOUNT, time[keep], {n: signals[n][keep] for n in MOUNT})
    outputs = ["rod_left", "rod_right", "tip_left", "tip_right"]
    path = str(fmu("BoomPlant", 2))
    cs = simulate_fmu(path, stop_time=stop, output_interval=1e-3, fmi_type="CoSimulation", input=inputs,
                      output=outputs, start_values={"solver_step": 2e-5})
    errors, me = {}, None
    for rtol in (1e-5, 1e-6):
        me = simulate_fmu(path, stop_time=stop, output_interval=1e-3, fmi_type="ModelExchange", solver="CVode",
                          relative_tolerance=rtol, input=inputs, output=outputs)
        errors[rtol] = {n: relative_error(cs[n], cs["time"], me["time"], me[n]) for n in outputs}
    for n in ("tip_left", "tip_right"):
        assert errors[1e-6][n] < 0.01, (n, errors)
    for n in ("rod_left", "rod_right"):
        assert errors[1e-6][n] < 0.05 and errors[1e-6][n] < errors[1e-5][n] / 3, (n, errors)
        slip_cs = ~stuck(cs["time"], cs[n])
        slip_me = ~stuck(cs["time"], np.interp(cs["time"], me["time"], me[n]))
        assert slip_cs.mean() > 0.02  # the rods do slip on this track (5-13 % of the time)
        assert (slip_cs & slip_me).sum() / (slip_cs | slip_me).sum() > 0.95, n


@pytest.mark.slow
def test_closed_loop_as_model_exchange_agrees_with_co_simulation(fmu, fmu_dir, rough_run):
    """BoomPlant integrated by CVode and BoomController at its time events (tests/me_host.py)
    against our master's closed loop at 1 ms on the same mount motion (the plant's sub-step 20 us,
    converged), 2 s: the tips' RMS agree within 2 %.

    The trajectories themselves agree less closely with the shipped controller, which acts (its
    predecessor hardly did, and the loops then agreed within 0.5 % over 20 s): 3.1 / 1.2 % of the
    tip RMS over 2 s, 3.3 / 3.2 % over 20 s, where the RMS agree within 1.4-1.5 %. The two hosts
    differ by a sample in when the controller sees the accelerometers (the master's Gauss-Seidel
    order hands it the plant's output at the end of the step), and the loop, which feeds back the
    accelerations of seals that stick and slip, carries such differences on; co-simulation at the
    default 0.2 ms sub-step differs from its converged self by 10 % of the tip RMS over 2 s
    (README, Model Exchange)."""
    time, signals = rough_run
    stop = 2.0
    mount = {n: signals[n] for n in MOUNT}
    cs = simulate_system(replay_system(boom_suspension(fmu_dir, 2)), stop, 1e-3,
                         inputs={"time": time, **{f"BoomPlant.{n}": v for n, v in mount.items()}},
                         parameters={"BoomController.enabled": True, "BoomPlant.solver_step": 2e-5},
                         outputs=["BoomPlant.tip_left", "BoomPlant.tip_right"], progress=False)
    me = run_closed_loop(fmu("BoomPlant", 2), fmu("BoomController", 2), time, mount, stop)
    assert me.time_events == round(stop / 1e-3)  # one per sample instant
    for n in ("tip_left", "tip_right"):
        rms_cs = float(np.sqrt(np.mean(cs[f"BoomPlant.{n}"] ** 2)))
        rms_me = float(np.sqrt(np.mean(np.interp(cs["time"], me.time, me.values[n]) ** 2)))
        assert abs(rms_me - rms_cs) < 0.02 * rms_cs, (n, rms_me, rms_cs)
        # the trajectories: within the loop's own sensitivity (module docstring)
        assert relative_error(cs[f"BoomPlant.{n}"], cs["time"], me.time, me.values[n]) < 0.1, n


# ---------------------------------------------------------------------------------------------
# events
# ---------------------------------------------------------------------------------------------


def sign_changes(time: np.ndarray, z: np.ndarray) -> list[tuple[float, int]]:
    """(time, new sign) where z changes sign (an event's own sample at zero is skipped)."""
    keep = z != 0.0
    t, s = time[keep], np.sign(z[keep])
    return [(float(t[k + 1]), int(s[k + 1])) for k in np.nonzero(s[1:] != s[:-1])[0]]


def test_event_indicators_change_sign_at_stick_slip_and_end_stop(fmu):
    """A constructed run: the left setpoint ramps at 0.1 m/s to 0.2 m, beyond the stroke. The seal
    sticks until the loop's force breaks it away, slips, and the rod runs onto its end stop and
    sticks there. The Model Exchange indicators change sign at these instants, as the same
    indicators read from a co-simulation of the run (converged, 5 us sub-steps) do."""
    time = np.arange(0.0, 2.5 + 1e-9, 1e-3)
    inputs = table(("u_left",), time, {"u_left": np.minimum(0.1 * time, 0.2)})
    path = str(fmu("BoomPlant", 2))
    watched = ["slip_seal_left", "stop_left", "rod_left"]
    me = simulate_fmu(path, stop_time=2.5, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-6,
                      input=inputs, output=watched, output_interval=1e-3)
    cs = simulate_fmu(path, stop_time=2.5, fmi_type="CoSimulation", input=inputs, output=watched,
                      output_interval=1e-4, start_values={"solver_step": 5e-6})
    slip_me, slip_cs = sign_changes(me["time"], me["slip_seal_left"]), sign_changes(cs["time"], cs["slip_seal_left"])
    stop_me, stop_cs = sign_changes(me["time"], me["stop_left"]), sign_changes(cs["time"], cs["stop_left"])
    # breakaway (stick -> slip), then stuck on the end stop; the rod reaches the stop zone once
    assert [s for _, s in slip_me][:2] == [1, -1] and [s for _, s in slip_cs][:2] == [1, -1]
    assert stop_me[0][1] == -1 and stop_cs[0][1] == -1
    assert 0.02 < slip_me[0][0] < 0.2 and 1.4 < stop_me[0][0] < 1.6
    for a, b in ((slip_me[0], slip_cs[0]), (slip_me[1], slip_cs[1]), (stop_me[0], stop_cs[0])):
        assert abs(a[0] - b[0]) < 2e-3, (a, b)
    # the end-stop indicator is the rod's distance to the stop zone, read from the same run
    crossing = me["time"][np.argmax(me["rod_left"] > 0.5 * 0.297 - 0.005)]
    assert abs(crossing - stop_me[0][0]) < 2e-3


def test_tractor_lift_off_indicator_changes_sign_where_the_wheel_lifts(raw_fmu):
    """A front wheel's ground dropped by 20 cm: the tyre lifts off (its indicator, the contact
    force plus the static load, goes negative) and lands again."""
    inst = raw_fmu("Tractor", 2).instantiate(model_exchange=True)
    try:
        inst.start_integration()
        vr = inst.var("z_fl").vr
        assert inst.set("real", [vr], [-0.2]) == OK
        _, x = inst.get_states()
        signs, t, h = [], 0.0, 1e-4
        for _ in range(20000):  # 2 s of explicit Euler: the tyre is soft enough for 0.1 ms steps
            _, z = inst.indicators()
            signs.append(math.copysign(1.0, z[0]))
            _, dx = inst.derivatives()
            x = [a + h * b for a, b in zip(x, dx)]
            t += h
            assert inst.set_time(t) == OK and inst.set_states(x) == OK, inst.text
        changes = [k for k in range(1, len(signs)) if signs[k] != signs[k - 1]]
        assert signs[0] > 0 and len(changes) >= 2 and signs[changes[0]] < 0  # lifts off, then lands
    finally:
        inst.free()


# ---------------------------------------------------------------------------------------------
# BoomController: a sampled system with time events
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", (2, 3))
def test_controller_runs_at_its_time_events_and_holds_its_outputs(raw_fmu, version):
    """nextEventTime is the next sample instant (from a count: k Ts exactly); between events a
    new input changes no output; at each event the outputs are those of co-simulation at the same
    inputs, bit for bit."""
    fmu = raw_fmu("BoomController", version)
    ts = 1e-3
    inputs = [fmu.variables["a_left"].vr, fmu.variables["a_right"].vr]
    outputs = [fmu.variables["u_left"].vr, fmu.variables["u_right"].vr]
    me = fmu.instantiate(model_exchange=True)
    cs = fmu.instantiate()
    try:
        cs.initialize()
        me.setup(0.0)
        assert me.enter_init() == OK
        a0 = [0.3, -0.2]
        assert me.set("real", inputs, a0) == OK and cs.set("real", inputs, a0) == OK
        assert me.exit_init() == OK
        status, needs, next_time = me.update_discrete()
        assert status == OK and not needs and next_time == ts
        assert me.enter_continuous() == OK
        for k in range(1, 400):
            a = [math.sin(0.05 * k), math.cos(0.03 * k)]
            assert cs.get("real", outputs)[0] == OK
            assert cs.do_step((k - 1) * ts, ts) in (OK,)
            held = me.get("real", outputs)[1]
            for t in ((k - 0.7) * ts, (k - 0.2) * ts):  # between events: inputs change nothing
                assert me.set_time(t) == OK
                assert me.set("real", inputs, [7.0 * t, -3.0]) == OK
                assert me.get("real", outputs)[1] == held
            assert me.set_time(next_time) == OK
            assert me.set("real", inputs, a) == OK and cs.set("real", inputs, a) == OK
            assert me.enter_event_mode() == OK
            status, needs, next_time = me.update_discrete()
            assert status == OK and not needs and next_time == (k + 1) * ts
            assert me.enter_continuous() == OK
            assert me.get("real", outputs)[1] == cs.get("real", outputs)[1], k
    finally:
        me.free()
        cs.free()
