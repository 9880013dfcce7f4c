"""The co-simulation master: fixed communication step over FMI 2.0 and 3.0 FMUs on fmpy.

:func:`simulate_system` is the one entry point. Schemes:

``"gauss-seidel"`` (default)
    Components step one after another in dependency order; each takes its inputs from the
    outputs its sources have when its turn comes, so a component after its source sees the
    source's values at the end of the step (t + h), one before it the values at t. The order
    is topological over the connections; a cycle is broken at a component whose connected
    outputs do not depend directly on the inputs closing it (the plant: its accelerations do
    not feed through from the setpoints), so in the boom loop the plant steps with the
    controller's output at t and the controller then sees the plant's output at t + h. A
    component connected to itself is a cycle like any other: accepted (with the one-step delay)
    when the input does not feed through to its outputs, refused as an algebraic loop when it does.
``"jacobi"``
    All inputs are set from the outputs at t, then all components step. This is the scheme of
    libcosim's fixed-step algorithm and of fmpy's SSP simulator.

Initialization: all components are instantiated with their parameters, enter initialization
mode, the connections are propagated twice (so values crossing a loop settle), and all exit
initialization mode. External inputs (arrays or CSV) are interpolated to the communication
points as fmpy's ``simulate_fmu`` does (:mod:`sprayboom.cosim.inputs`).

A run has two parts: a *plan* (:mod:`sprayboom.cosim.plan`: where each signal lives in one vector,
and the list of raw set/step/get calls that one communication step makes, in order) and the *loop* (:func:`run_plan`) that makes those calls step after step,
in chunks of about a quarter of a second, and hands each chunk's rows to a recorder
(:mod:`sprayboom.cosim.results`: memory, or a CSV file streamed chunk by chunk, so that a run's memory
does not grow with its length). Two engines make the same calls in the same order with the
same arithmetic, so their results are equal bit for bit:

``"c"``
    the C kernel (:mod:`sprayboom.cosim.kernel`): the step's calls as a table of function pointers, run
    without returning to Python within a chunk;
``"python"``
    the same calls through ctypes, one at a time;
``"auto"`` (default)
    the C kernel, or the Python loop with a warning where the kernel cannot be built (no C
    compiler).

Between chunks Python shows progress and takes Ctrl-C; an FMU that fails inside a chunk is
named with the call (the variables set or got, or its doStep), the time and the FMU's log.
"""

from __future__ import annotations

import ctypes
import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from tqdm import tqdm

from sprayboom.common.errors import InputError, SystemDescriptionError
from sprayboom.cosim import kernel
from sprayboom.cosim.inputs import input_table
from sprayboom.cosim.plan import RunPlan, initialize_plan, plan_run, stepping_order
from sprayboom.cosim.results import ArrayRecorder, CsvRecorder, StreamedResult, write_result_csv
from sprayboom.cosim.system import System, check_system

SCHEMES = ("gauss-seidel", "jacobi")
ENGINES = ("auto", "c", "python")
CLOCKS = ("multiply", "accumulate")
#: Wall time one chunk aims at [s]: progress and Ctrl-C are this responsive.
CHUNK_SECONDS = 0.25

#: Watches a run chunk by chunk: ``monitor(times, rows)`` (rows: the recorded outputs, in order)
#: returns True to end the run there.
Monitor = Callable[[np.ndarray, np.ndarray], bool]


def _run_arguments(start_time: float, stop_time: float | None, step_size: float | None,
                   output_interval: float | None) -> tuple[int, int]:
    """(number of steps, steps per recorded row); InputError naming the argument."""
    if stop_time is None or step_size is None:
        raise InputError("give stop_time and step_size (the system defines no defaults)")
    if not (step_size > 0 and math.isfinite(step_size)):
        raise InputError(f"step_size = {step_size!r} s must be a finite number > 0")
    if not (math.isfinite(start_time) and math.isfinite(stop_time)):
        raise InputError(f"start_time = {start_time!r} s and stop_time = {stop_time!r} s must be finite")
    n_steps = int(round((stop_time - start_time) / step_size))
    if n_steps < 1 or abs(start_time + n_steps * step_size - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise InputError(f"stop_time - start_time = {stop_time - start_time:g} s is not a positive multiple of "
                         f"step_size = {step_size:g} s")
    if output_interval is not None and not (output_interval > 0 and math.isfinite(output_interval)):
        raise InputError(f"output_interval = {output_interval!r} s must be a finite number > 0")
    every = 1 if output_interval is None else int(round(output_interval / step_size))
    if every < 1 or abs(every * step_size - (output_interval or step_size)) > 1e-9 * step_size:
        raise InputError(f"output_interval = {output_interval!r} s must be a multiple of step_size = "
                         f"{step_size!r} s")
    return n_steps, every


class PythonLoop:
    """The steps of a plan made from Python, one ctypes call at a time."""

    name = "python"

    def __init__(self, plan: RunPlan):
        self.plan = plan

    def run(self, k_first: int, k_end: int, external: np.ndarray | None, every: int, rows: np.ndarray) -> None:
        """Steps ``k_first .. k_end - 1``; a row of the recorded signals into ``rows`` after every
        step k with (k + 1) % every == 0."""
        plan = self.plan
        signals, actions, record = plan.signals, plan.actions, plan.record_index
        offset, t_arg, start, h = plan.external_offset, plan.time_arg, plan.start_time, plan.step_size
        r, clock = 0, plan.clock
        for k in range(k_first, k_end):
            if clock is None:
                t_arg.value = start + h * k
            else:
                t_arg.value = clock.value
                clock.value += h
            if external is not None:
                signals[offset:] = external[k - k_first]
            for fn, args in actions:
                status = fn(*args)
                if status > 1:
                    plan.fail(args, status, t_arg.value)
            if (k + 1) % every == 0:
                rows[r] = signals[record]
                r += 1


class KernelLoop:
    """The steps of a plan made by the C kernel (:mod:`sprayboom.cosim.kernel`), the same calls in the same order.

    With ``profile`` the kernel adds the nanoseconds spent in each call to :attr:`profile_ns`
    (one counter per entry of ``plan.calls``; the timer's own cost included, see
    :func:`timer_cost_ns`).
    """

    name = "c"

    def __init__(self, plan: RunPlan, library: ctypes.CDLL, profile: bool = False):
        self.plan, self.library = plan, library
        self.table = (kernel.Operation * len(plan.calls))()
        for op, c in zip(self.table, plan.calls):
            comp = plan.components[c.owner]
            op.kind, op.fmi_version = c.kind, comp.fmi_version
            if c.kind != kernel.GATHER:
                op.instance = comp.instance_address
            if c.kind == kernel.STEP:
                op.function = comp.function_address(comp.step_function)
                continue
            op.n = c.values.size
            op.values = c.values.ctypes.data
            if c.kind == kernel.GATHER:
                op.index, op.factor, op.offset = c.index.ctypes.data, c.factor.ctypes.data, c.offset.ctypes.data
            else:
                op.vrs = ctypes.addressof(c.port.value_references)
                op.function = comp.function_address(c.port.set_function if c.kind == kernel.SET
                                                    else c.port.get_function)
        self.profile_ns = np.zeros(len(plan.calls), dtype=np.int64) if profile else None
        self.failure = kernel.Failure()

    def run(self, k_first: int, k_end: int, external: np.ndarray | None, every: int, rows: np.ndarray) -> None:
        """As :meth:`PythonLoop.run`."""
        plan = self.plan
        if external is not None:
            external = np.ascontiguousarray(external, dtype=np.float64)
        stopped = self.library.sb_run(
            self.table, len(self.table), plan.signals.ctypes.data, plan.start_time, plan.step_size, k_first, k_end,
            None if external is None else external.ctypes.data, plan.external_offset,
            0 if external is None else external.shape[1], every, plan.record_index.ctypes.data,
            plan.record_index.size, rows.ctypes.data,
            None if self.profile_ns is None else self.profile_ns.ctypes.data, ctypes.byref(self.failure),
            None if plan.clock is None else ctypes.byref(plan.clock))
        if stopped:
            f = self.failure
            plan.raise_for(plan.calls[f.op], f.status, f" at t = {plan.step_time(f.step):.9g} s")


def timer_cost_ns(library: ctypes.CDLL, repeats: int = 1_000_000) -> float:
    """The mean cost [ns] the kernel's profile timer adds to each profiled call."""
    return library.sb_timer_cost_ns(repeats) / repeats


@dataclass
class RunStats:
    """Timings of one run, filled in by :func:`simulate_system` when given one.

    ``load_s``: instantiating the FMUs; ``initialize_s``: parameters and initialization mode;
    ``stepping_s``: the steps (recording included); ``engine``: "c" or "python". With
    ``profile`` (C engine only) ``profile_ns`` gets one total per call of the step, in the order
    of ``calls`` ((component, kind, variables) of each), and ``timer_ns`` the timer's own
    cost per call.
    """

    profile: bool = False
    load_s: float = 0.0
    initialize_s: float = 0.0
    stepping_s: float = 0.0
    steps: int = 0
    engine: str = ""
    calls: list[tuple[str, str, tuple[str, ...]]] = field(default_factory=list)
    profile_ns: np.ndarray | None = None
    timer_ns: float = 0.0


def run_plan(plan: RunPlan, n_steps: int, every: int, recorder: Any, progress: bool | None = None,
             loop: PythonLoop | KernelLoop | None = None, monitor: Monitor | None = None,
             monitor_steps: int | None = None) -> int:
    """Step from the plan's start through ``n_steps`` steps, handing ``recorder.write(times, rows)``
    the initial row and then each chunk's rows (one per ``every`` steps).

    With a ``monitor``, chunks end on multiples of ``monitor_steps`` steps (when given) and the
    monitor sees every chunk the recorder sees; when it returns True the run ends there. Returns
    the steps made."""
    loop = loop or PythonLoop(plan)
    record = plan.record_index
    first = np.array([plan.start_time]), plan.signals[record][None, :]
    recorder.write(*first)
    if monitor is not None and monitor(*first):
        return 0
    bar = tqdm(total=n_steps, unit="step", disable=(None if progress is None else not progress),
               file=sys.stderr, mininterval=0.5)
    fixed = monitor_steps if monitor is not None and monitor_steps else None
    chunk, k = (fixed or min(n_steps, 1000)), 0
    try:
        while k < n_steps:
            k_end = min(n_steps, k + chunk)
            external = plan.inputs.values(plan.step_times(np.arange(k, k_end))) if plan.inputs.names else None
            recorded = np.arange((k // every + 1) * every, k_end + 1, every)  # steps done at each row
            rows = np.empty((recorded.size, record.size))
            began = time.perf_counter()
            loop.run(k, k_end, external, every, rows)
            elapsed = time.perf_counter() - began
            recorder.write(plan.step_times(recorded), rows)
            bar.update(k_end - k)
            k = k_end
            if monitor is not None and monitor(plan.step_times(recorded), rows):
                break
            if fixed is None:
                chunk = int(min(max(chunk * CHUNK_SECONDS / max(elapsed, 1e-6), 100), 4 * chunk, 1_000_000))
    finally:
        bar.close()
    return k


def _loop_factory(engine: str) -> Callable[[RunPlan], PythonLoop | KernelLoop]:
    """The engine's loop maker; the kernel is built (or found) here, before any FMU is loaded."""
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, not {engine!r}")
    if engine == "python":
        return PythonLoop
    try:
        library = kernel.load_kernel()
    except kernel.KernelUnavailable as exc:
        if engine == "c":
            raise
        warnings.warn(f"{exc}; running the slower Python loop instead", RuntimeWarning, stacklevel=3)
        return PythonLoop
    return lambda plan: KernelLoop(plan, library)


def simulate_system(system: System, stop_time: float | None = None, step_size: float | None = None, *,
                    start_time: float = 0.0, scheme: str = "gauss-seidel", outputs: Sequence[str] | None = None,
                    output_interval: float | None = None, inputs: Any = None,
                    parameters: Mapping[str, Any] | None = None, progress: bool | None = None,
                    logging_on: bool = False, output: str | Path | None = None, engine: str = "auto",
                    stats: RunStats | None = None, monitor: Monitor | None = None,
                    monitor_interval: float | None = None, clock: str = "multiply") -> np.ndarray | StreamedResult:
    """Run a system at a fixed communication step.

    Parameters
    ----------
    system : the components and connections (:class:`sprayboom.cosim.system.System`)
    stop_time, step_size : [s]; default the system's own
    start_time : [s]
    scheme : ``"gauss-seidel"`` or ``"jacobi"`` (module docstring)
    outputs : ``Component.variable`` names to record (default: every output of every component);
        a recorded input shows the value applied during the step that ended at the row's time
    output_interval : recording interval [s], a multiple of the step (default: every step)
    inputs : external inputs: a structured array whose first field is the time (fmpy's
        convention), a mapping with a ``time`` entry, or a CSV path; columns ``Component.variable``
        drive inputs that no connection drives
    parameters : ``Component.variable`` values overriding the system's
    progress : show a progress bar (default: only on a terminal)
    logging_on : ask the FMUs for their debug messages (events) too
    output : a CSV file to stream the rows to (checked before anything runs; written as
        ``output.part`` and renamed at the end; no file is left on a failure); memory then stays
        the same whatever the run's length
    engine : ``"auto"``, ``"c"`` or ``"python"`` (module docstring); the results are the same
    stats : a :class:`RunStats` to fill with the run's timings (and profile)
    monitor : ``monitor(times, rows)`` sees every recorded chunk (rows: the ``outputs`` in order)
        and returns True to end the run there: the result then stops at that chunk's last row
    monitor_interval : with a monitor, the chunks' length [s] (a multiple of the step; default:
        as without one, about a quarter of a second of wall time)
    clock : how the communication points are formed: ``"multiply"`` (t = start + k h, the
        default) or ``"accumulate"`` (t += h, as other masters do), to show that the FMUs give the
        same results either way; rows are stamped start + k h in both

    Returns
    -------
    without ``output``: a structured numpy array with ``time`` and one field per recorded
    variable; with ``output``: a :class:`~sprayboom.cosim.results.StreamedResult` (path, rows, columns)

    Raises
    ------
    SystemDescriptionError, FMUError, InputError
        with messages naming the component, variable or file
    """
    if scheme not in SCHEMES:
        raise InputError(f"scheme must be one of {SCHEMES}, not {scheme!r}")
    if clock not in CLOCKS:
        raise InputError(f"clock must be one of {CLOCKS}, not {clock!r}")
    if parameters:
        system = system.with_parameters(parameters)
    stop_time = system.stop_time if stop_time is None else stop_time
    step_size = system.step_size if step_size is None else step_size
    n_steps, every = _run_arguments(start_time, stop_time, step_size, output_interval)
    monitor_steps = None
    if monitor_interval is not None:
        monitor_steps = int(round(monitor_interval / step_size))
        if monitor_steps < 1 or abs(monitor_steps * step_size - monitor_interval) > 1e-9 * max(1.0, monitor_interval):
            raise InputError(f"monitor_interval = {monitor_interval!r} s must be a multiple of step_size = "
                             f"{step_size!r} s")

    variables = check_system(system)
    order = stepping_order(system, variables) if scheme == "gauss-seidel" else [c.name for c in system.components]
    all_vars = {f"{c}.{v}": info for c, vs in variables.items() for v, info in vs.items()}
    if outputs is None:
        outputs = [f"{c.name}.{v}" for c in system.components for v, info in variables[c.name].items()
                   if info.causality == "output" and info.is_real]
    outputs = list(outputs)
    for name in outputs:
        if name not in all_vars or not all_vars[name].is_real:
            raise SystemDescriptionError(f"cannot record {name!r}: no real variable of that name")
    input_targets = {n: v for n, v in all_vars.items() if v.causality == "input"}
    table = input_table(inputs, input_targets)
    clash = {c.target for c in system.connections}.intersection(table.names)
    if clash:
        raise SystemDescriptionError(f"input(s) {sorted(clash)} are driven by a connection and by external inputs")
    make_loop = _loop_factory(engine)
    recorder = CsvRecorder(output, outputs) if output is not None else ArrayRecorder(outputs)
    try:
        began = time.perf_counter()
        plan = plan_run(system, variables, order, scheme, outputs, table, start_time, step_size, logging_on)
        if clock == "accumulate":
            plan.clock = ctypes.c_double(start_time)
        try:
            loaded = time.perf_counter()
            initialize_plan(plan, system, start_time, stop_time)
            loop = make_loop(plan)
            if stats is not None and stats.profile and isinstance(loop, KernelLoop):
                loop = KernelLoop(plan, loop.library, profile=True)
            initialized = time.perf_counter()
            n_steps = run_plan(plan, n_steps, every, recorder, progress, loop, monitor, monitor_steps)
            stepped = time.perf_counter()
            for name in plan.order:
                plan.components[name].terminate()
        finally:
            for comp in plan.components.values():
                comp.close()
    except BaseException:
        recorder.abort()
        raise
    if stats is not None:
        stats.load_s, stats.initialize_s, stats.stepping_s = loaded - began, initialized - loaded, stepped - initialized
        stats.steps, stats.engine = n_steps, loop.name
        stats.calls = [(c.owner, {kernel.SET: "set", kernel.GATHER: "gather", kernel.STEP: "doStep",
                                  kernel.GET: "get"}[c.kind], c.names) for c in plan.calls]
        if isinstance(loop, KernelLoop) and loop.profile_ns is not None:
            stats.profile_ns, stats.timer_ns = loop.profile_ns.copy(), timer_cost_ns(loop.library)
    return recorder.finish()


__all__ = ["SCHEMES", "ENGINES", "CLOCKS", "RunStats", "PythonLoop", "KernelLoop", "run_plan", "simulate_system",
           "timer_cost_ns", "write_result_csv"]
