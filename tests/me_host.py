"""A small Model Exchange host for the tests: BoomPlant integrated by fmpy's CVode (BDF, the
solver fmpy's simulate_fmu uses), BoomController as a sampled FMU run at its time events, both
FMI 2 Model Exchange instances.

Unlike fmpy's simulate_fmu, which sets inputs only between integrator steps, this host sets the
plant's mount inputs at every evaluation (interpolated from a recording), as a host with the
tractor in the same equation system would. Plant state events and the controller's sample
instants end an integration interval; after each the solver restarts (the controller's output,
a plant input, jumps there)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.sundials import CVodeSolver

MOUNT = ("x_mount", "v_mount", "psi_mount", "r_mount")


def table(names, time: np.ndarray, columns) -> np.ndarray:
    """An fmpy input table: ``time`` and the ``names`` columns."""
    out = np.zeros(len(time), dtype=[("time", float)] + [(n, float) for n in names])
    out["time"] = time
    for n in names:
        out[n] = columns[n]
    return out


def relative_error(reference: np.ndarray, time: np.ndarray, other_time: np.ndarray, other: np.ndarray) -> float:
    """RMS of the difference over the RMS of the reference (other interpolated on its times)."""
    return float(np.sqrt(np.mean((np.interp(time, other_time, other) - reference) ** 2)) /
                 np.sqrt(np.mean(reference ** 2)))


@dataclass
class MeRun:
    """A run's samples: ``time`` [s] and the requested plant outputs, and its counts."""

    time: np.ndarray
    values: dict[str, np.ndarray]
    state_events: int
    time_events: int


class _Me:
    """One FMI 2 Model Exchange instance and its variables by name."""

    def __init__(self, path, name: str):
        self.md = read_model_description(str(path))
        self.fmu = FMU2Model(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName=name)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu.instantiate()

    def set(self, values: dict[str, float]) -> None:
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def get(self, names) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])


def run_closed_loop(plant_path, controller_path, mount_time: np.ndarray, mount: dict[str, np.ndarray],
                    stop_time: float, outputs=("tip_left", "tip_right"), relative_tolerance: float = 1e-6,
                    controller_on: bool = True, output_interval: float = 1e-3) -> MeRun:
    """BoomPlant and BoomController in closed loop (``a_*`` to the controller, ``u_*`` back) from
    0 to ``stop_time`` [s], the plant's mount inputs interpolated from ``mount`` at ``mount_time``."""
    plant, ctrl = _Me(plant_path, "plant"), _Me(controller_path, "controller")

    def apply_mount(t: float) -> None:
        plant.set({n: float(np.interp(t, mount_time, mount[n])) for n in MOUNT})

    for inst in (plant, ctrl):
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
    ctrl.fmu.setBoolean([ctrl.vr["enabled"]], [controller_on])
    apply_mount(0.0)
    plant.fmu.exitInitializationMode()
    ctrl.set(dict(zip(("a_left", "a_right"), plant.get(("a_left", "a_right")))))
    ctrl.fmu.exitInitializationMode()
    info = ctrl.fmu.newDiscreteStates()  # the sample at the start
    plant.set(dict(zip(("u_left", "u_right"), ctrl.get(("u_left", "u_right")))))
    plant.fmu.newDiscreteStates()
    for inst in (plant, ctrl):
        inst.fmu.enterContinuousTimeMode()
    next_sample = info[5]  # (..., nextEventTimeDefined, nextEventTime)

    def set_time(t: float) -> None:
        plant.fmu.setTime(t)
        apply_mount(t)

    md = plant.md
    solver = CVodeSolver(set_time=set_time, startTime=0.0, maxStep=0.1, relativeTolerance=relative_tolerance,
                         nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                         get_x=plant.fmu.getContinuousStates, set_x=plant.fmu.setContinuousStates,
                         get_dx=plant.fmu.getDerivatives, get_z=plant.fmu.getEventIndicators,
                         get_nominals=plant.fmu.getNominalsOfContinuousStates, input=_NoInput())
    times, rows = [0.0], [plant.get(outputs)]
    t, state_events, time_events = 0.0, 0, 0
    next_output = output_interval
    while t < stop_time - 1e-12:
        t_end = min(next_sample, next_output, stop_time)
        state_event, _, t = solver.step(t, t_end)
        set_time(t)
        plant.fmu.completedIntegratorStep()
        restart = False
        if state_event:
            state_events += 1
            plant.fmu.enterEventMode()
            plant.fmu.newDiscreteStates()
            plant.fmu.enterContinuousTimeMode()
            restart = True
        if abs(t - next_sample) <= 1e-12 * max(1.0, t):  # the controller's sample instant
            time_events += 1
            ctrl.fmu.setTime(t)
            ctrl.set(dict(zip(("a_left", "a_right"), plant.get(("a_left", "a_right")))))
            ctrl.fmu.enterEventMode()
            info = ctrl.fmu.newDiscreteStates()
            ctrl.fmu.enterContinuousTimeMode()
            next_sample = info[5]  # (..., nextEventTimeDefined, nextEventTime)
            plant.set(dict(zip(("u_left", "u_right"), ctrl.get(("u_left", "u_right")))))
            restart = True
        if abs(t - next_output) <= 1e-12 * max(1.0, t):
            times.append(t)
            rows.append(plant.get(outputs))
            next_output = output_interval * (len(times))
        if restart:
            solver.reset(t)
    for inst in (plant, ctrl):
        inst.fmu.terminate()
        inst.fmu.freeInstance()
    values = np.array(rows)
    return MeRun(np.array(times), {n: values[:, k] for k, n in enumerate(outputs)}, state_events, time_events)


class _NoInput:
    """fmpy's CVodeSolver applies its input in the root function; this host sets them itself."""

    def apply(self, time, continuous=True, discrete=True, after_event=False):
        pass
