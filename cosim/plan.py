"""The plan of a co-simulation run: the order the components step in, where each signal lives,
and the raw calls one communication step makes.

:func:`stepping_order` gives the Gauss-Seidel order (see :mod:`sprayboom.cosim.master` for the
schemes); :func:`plan_run` instantiates the components and lays out one vector of signals
(per component in stepping order its connected or recorded outputs, then the external inputs)
and the list of :class:`StepCall` that one step makes, which both engines of the master make
alike; :func:`initialize_plan` takes the components through initialization.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import FMUError, SystemDescriptionError
from sprayboom.cosim import kernel
from sprayboom.cosim.component import Component, RealPort
from sprayboom.cosim.inputs import InputTable
from sprayboom.cosim.system import System, connection_map
from sprayboom.cosim.variables import FmuVariable

#: One raw FMI call of the plan: ``function(*args)`` returns an FMI status.
Action = tuple[Callable[..., int], tuple]


def stepping_order(system: System, variables: Mapping[str, Mapping[str, FmuVariable]]) -> list[str]:
    """Component names in Gauss-Seidel order (see the module docstring)."""
    declared = [c.name for c in system.components]
    # an edge into component d through input x is "strong" if some output of d feeds through from x
    strong: dict[str, set[str]] = {n: set() for n in declared}
    weak: dict[str, set[str]] = {n: set() for n in declared}
    feedthrough: list[str] = []
    for conn in system.connections:
        src, dst, var = conn.source_component, conn.target_component, conn.target_variable
        feeds_through = any(
            v.causality == "output" and (v.output_dependencies is None or var in v.output_dependencies)
            for v in variables[dst].values())
        if feeds_through:
            strong[dst].add(src)
            feedthrough.append(f"{conn.source} -> {conn.target}")
        elif src != dst:  # a delayed self-loop puts no constraint on the order
            weak[dst].add(src)
    order: list[str] = []
    while len(order) < len(declared):
        remaining = [n for n in declared if n not in order]
        ready = [n for n in remaining if not (strong[n] - set(order))]
        if not ready:
            closing = [c for c in feedthrough if c.split(".", 1)[0] in remaining
                       and c.split(" -> ")[1].split(".", 1)[0] in remaining]
            raise SystemDescriptionError(
                f"algebraic loop between {', '.join(n for n in remaining if strong[n] & set(remaining))}: every "
                "component of the loop has an output that feeds through from an input of the loop "
                f"(connections into feedthrough inputs: {'; '.join(closing)})")
        fully = [n for n in ready if not ((strong[n] | weak[n]) - set(order))]
        order.append((fully or ready)[0])
    return order


@dataclass(eq=False)
class StepCall:
    """One call of a communication step, made alike by both engines.

    ``kind`` is :data:`sprayboom.cosim.kernel.SET`, ``GATHER``, ``STEP`` or ``GET``; ``action`` is the
    call for the Python loop; ``values`` the values sent (SET), written (GET) or made (GATHER:
    ``values = signals[index] * factor + offset``).
    """

    kind: int
    owner: str
    names: tuple[str, ...]
    action: Action
    port: RealPort | None = None
    values: np.ndarray | None = None
    index: np.ndarray | None = None
    factor: np.ndarray | None = None
    offset: np.ndarray | None = None

    def describe(self) -> str:
        if self.kind == kernel.STEP:
            return "doStep"
        verb = "setting" if self.kind in (kernel.SET, kernel.GATHER) else "getting"
        return f"{verb} {', '.join(self.names)}"


def _input_calls(comp: Component, driven: list[tuple[str, int, float, float]], signals: np.ndarray) -> list[StepCall]:
    """Calls that feed a component's driven inputs from the signal vector.

    Runs of two or more inputs whose sources sit next to each other in the signal vector, with
    no conversion, are set straight from it; the rest are gathered (and converted) into one
    buffer first."""
    if not driven:
        return []
    driven = sorted(driven, key=lambda d: d[1])
    runs: list[list[tuple[str, int, float, float]]] = []
    for d in driven:
        plain = d[2] == 1.0 and d[3] == 0.0
        if runs and plain and runs[-1][-1][1] == d[1] - 1 and runs[-1][-1][2:] == (1.0, 0.0):
            runs[-1].append(d)
        else:
            runs.append([d])
    calls, rest = [], []
    for run in runs:
        if len(run) >= 2:
            names = tuple(d[0] for d in run)
            port = comp.real_port(names, signals[run[0][1]: run[0][1] + len(run)])
            calls.append(StepCall(kernel.SET, comp.name, names, port.raw_set, port, port.values))
        else:
            rest.extend(run)
    if rest:
        names = tuple(d[0] for d in rest)
        port = comp.real_port(names)
        index = np.array([d[1] for d in rest], dtype=np.int64)
        factor = np.array([d[2] for d in rest])
        offset = np.array([d[3] for d in rest])
        buffer = port.values

        def gather() -> int:
            buffer[:] = signals[index] * factor + offset
            return 0

        calls.append(StepCall(kernel.GATHER, comp.name, names, (gather, ()), None, buffer, index, factor, offset))
        calls.append(StepCall(kernel.SET, comp.name, names, port.raw_set, port, buffer))
    return calls


@dataclass(eq=False)
class RunPlan:
    """What one communication step does, prepared once (see the module docstring).

    ``signals`` holds, per component in stepping order, the outputs that are connected or
    recorded (contiguous), then the external inputs; ``calls`` are the calls of one step,
    ``pushes``/``pulls`` each component's input and output calls, ``steps`` its doStep.
    """

    order: list[str]
    components: dict[str, Component]
    signals: np.ndarray
    external_offset: int
    inputs: InputTable
    pushes: dict[str, list[StepCall]]
    pulls: dict[str, list[StepCall]]
    steps: dict[str, StepCall]
    calls: list[StepCall]
    record_index: np.ndarray
    time_arg: ctypes.c_double
    start_time: float
    step_size: float
    #: None: the communication points are start + h k; else the host adds up its time (t += h)
    #: in this value, which holds the next step's time (a check that the FMUs do not mind)
    clock: ctypes.c_double | None = None

    @property
    def actions(self) -> list[Action]:
        return [c.action for c in self.calls]

    @property
    def owners(self) -> list[str]:
        return [c.owner for c in self.calls]

    def step_time(self, k: int) -> float:
        """t_k = start + h k [s], the communication points (the same arithmetic in the C kernel)."""
        return self.start_time + self.step_size * k

    def step_times(self, k: np.ndarray) -> np.ndarray:
        return self.start_time + self.step_size * k

    def raise_for(self, call: StepCall, status: int, detail: str) -> None:
        """Raise FMUError for ``call`` having returned ``status``: component, variables, FMU log."""
        what = call.describe()
        if call.kind == kernel.SET:
            what += f" = {call.values.tolist()}"
        self.components[call.owner].raise_status(what, status, detail)

    def fail(self, args: tuple, status: int, t: float, phase: str = "") -> None:
        """Raise FMUError naming the component whose call (with these ``args``) returned ``status``."""
        for c in [*self.calls, *(x for n in self.order for x in (*self.pushes[n], *self.pulls[n]))]:
            if c.action[1] is args:
                self.raise_for(c, status, phase or f" at t = {t:.9g} s")
        raise FMUError(f"an FMI call returned status {status} at t = {t:.9g} s")

    def call(self, selection: Sequence[StepCall], phase: str) -> None:
        for c in selection:
            fn, args = c.action
            status = fn(*args)
            if status > 1:
                self.raise_for(c, status, phase)


def plan_run(system: System, variables: Mapping[str, Mapping[str, FmuVariable]], order: Sequence[str],
             scheme: str, outputs: Sequence[str], inputs: InputTable, start_time: float, step_size: float,
             logging_on: bool = False) -> RunPlan:
    """Instantiate the components and lay out the signal vector and the calls of one step."""
    reads: dict[str, list[str]] = {c.name: [] for c in system.components}
    for name in [c.source for c in system.connections] + list(outputs):
        comp, var = name.split(".", 1)
        if var not in reads[comp]:
            reads[comp].append(var)
    slot: dict[str, int] = {}
    for comp in order:
        for var in reads[comp]:
            slot[f"{comp}.{var}"] = len(slot)
    external_offset = len(slot)
    for j, name in enumerate(inputs.names):
        slot[f"external:{name}"] = external_offset + j
    signals = np.zeros(len(slot))

    sources: dict[str, list[tuple[str, int, float, float]]] = {c.name: [] for c in system.components}
    for conn in system.connections:
        sources[conn.target_component].append((conn.target_variable, slot[conn.source],
                                               *connection_map(system, conn, variables)))
    for name in inputs.names:
        comp, var = name.split(".", 1)
        sources[comp].append((var, slot[f"external:{name}"], 1.0, 0.0))

    components: dict[str, Component] = {}
    t_arg, h_arg = ctypes.c_double(start_time), ctypes.c_double(step_size)
    try:
        for spec in system.components:
            components[spec.name] = Component(spec.fmu, spec.name, logging_on=logging_on)
        pushes, steps, pulls = {}, {}, {}
        for name in order:
            comp = components[name]
            pushes[name] = _input_calls(comp, sources[name], signals)
            steps[name] = StepCall(kernel.STEP, name, (), comp.raw_step(t_arg, h_arg))
            pulls[name] = []
            if reads[name]:
                first = slot[f"{name}.{reads[name][0]}"]
                port = comp.real_port(reads[name], signals[first: first + len(reads[name])])
                pulls[name] = [StepCall(kernel.GET, name, tuple(reads[name]), port.raw_get, port, port.values)]
    except BaseException:
        for comp in components.values():
            comp.close()
        raise
    if scheme == "gauss-seidel":
        calls = [c for name in order for c in (*pushes[name], steps[name], *pulls[name])]
    else:
        calls = ([c for n in order for c in pushes[n]] + [steps[n] for n in order]
                 + [c for n in order for c in pulls[n]])
    return RunPlan(list(order), components, signals, external_offset, inputs, pushes, pulls, steps, calls,
                   np.array([slot[n] for n in outputs], dtype=np.int64), t_arg, start_time, step_size)


def initialize_plan(plan: RunPlan, system: System, start_time: float, stop_time: float) -> None:
    """Parameters, initialization mode with the connections propagated twice, exit."""
    if plan.inputs.names:
        plan.signals[plan.external_offset:] = plan.inputs.values(np.array([start_time]))[0]
    for spec in system.components:
        plan.components[spec.name].set_values(spec.parameters)
        plan.components[spec.name].enter_initialization(start_time, stop_time)
    for _ in range(2):
        plan.call([c for n in plan.order for c in (*plan.pushes[n], *plan.pulls[n])], " during initialization")
    for name in plan.order:
        plan.components[name].exit_initialization()
    plan.call([c for n in plan.order for c in plan.pulls[n]], " during initialization")


__all__ = ["Action", "StepCall", "RunPlan", "stepping_order", "plan_run", "initialize_plan"]
