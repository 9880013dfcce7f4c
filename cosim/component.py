"""One FMU instance in a co-simulation, on fmpy's FMU2Slave / FMU3Slave.

fmpy loads the FMU, instantiates it and handles typed get/set; the stepping hot path goes
straight to the FMU's C functions with preallocated ctypes arrays (:class:`RealPort`), which is
several times cheaper than fmpy's Python wrappers. Every failing FMI call raises
:class:`~sprayboom.common.errors.FMUError` carrying the FMU's own log lines. Values given by users are
converted by :func:`sprayboom.common.values.parse_value`, one rule for every typed value.
"""

from __future__ import annotations

import copy
import ctypes
import shutil
from collections import deque
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import FMU3Slave

from sprayboom.common.errors import FMUError, SystemDescriptionError
from sprayboom.common.values import parse_value, value_kind
from sprayboom.cosim.variables import FmuVariable, describe_fmu, is_extracted_fmu

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def _needed_to_run(name: str) -> bool:
    return not name.startswith(("sources/", "documentation/"))


def _is_sequence(value: Any) -> bool:
    return hasattr(value, "__len__") and not isinstance(value, (str, bytes))


class Component:
    """A loaded and instantiated FMU (FMI 2.0 or 3.0 co-simulation).

    Parameters
    ----------
    fmu_path : path of the .fmu file, or of a folder holding an FMU already extracted (its
        modelDescription.xml at the top), which is then used in place
    instance_name : name of the instance (also used in messages)
    logging_on : ask the FMU for its debug messages too

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, fmu_path: str | Path, instance_name: str | None = None, logging_on: bool = False):
        self.path = Path(fmu_path)
        if not (self.path.is_file() or is_extracted_fmu(self.path)):
            raise FMUError(f"FMU file {self.path} does not exist")
        self.name = instance_name or self.path.stem
        # every message the FMU logged (the last 1000); an error shows those since the call began
        self.log: deque[str] = deque(maxlen=1000)
        self._logged = 0  # messages received in all
        self._mark = 0  # self._logged when the current typed call began
        try:
            description = describe_fmu(self.path)
        except SystemDescriptionError as exc:
            raise FMUError(f"{self.name}: {exc}") from exc
        # a shallow copy: the description is cached per file, what a caller sets here stays here
        self.model_description = md = copy.copy(description.model_description)
        if md.coSimulation is None:
            raise FMUError(f"{self.name}: {self.path} is not a co-simulation FMU")
        self.fmi_version = description.fmi_version
        self.variables: dict[str, FmuVariable] = description.variables
        # the binaries, resources and model description; not the sources and documentation an FMU
        # ships; an extracted FMU (one extraction for many runs) is used where it is
        self._owns_unzip = not self.path.is_dir()
        self._unzip = (Path(fmpy.extract(str(self.path), include=_needed_to_run)) if self._owns_unzip
                       else self.path).resolve()
        self._closed = False
        try:
            self._instantiate(logging_on)
        except Exception:
            self._remove_unzip()
            raise

    # ------------------------------------------------------------------ set-up

    def _instantiate(self, logging_on: bool) -> None:
        md = self.model_description
        kwargs = dict(guid=md.guid, unzipDirectory=str(self._unzip),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        try:
            if self.fmi_version == 2:
                self.fmu = FMU2Slave(**kwargs)
                self._callbacks = fmi2CallbackFunctions()
                self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
                self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
                self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
            elif self.fmi_version == 3:
                self.fmu = FMU3Slave(**kwargs)
                self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
            else:
                raise FMUError(f"{self.name}: FMI {md.fmiVersion} is not supported (FMI 2.0 or 3.0 only)")
        except FMUError:
            raise
        except Exception as exc:
            raise FMUError(f"{self.name}: cannot instantiate {self.path}: {exc}{self._log_text()}") from exc
        self._c = self.fmu.component
        self._dll = self.fmu.dll
        # A second handle on the same loaded library whose functions have no argtypes: called
        # with ready-made ctypes arguments they skip the per-call conversion (about half the
        # cost of a call), which is what the hot loops use.
        self._raw = ctypes.CDLL(self.fmu.dll._name)
        self._handle = ctypes.c_void_p(self._c)
        if self.fmi_version == 3:
            self._step_flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
            self._step_refs = [ctypes.byref(x) for x in self._step_flags]
        self._step_time, self._step_size = ctypes.c_double(), ctypes.c_double()
        self._step_call = self.raw_step(self._step_time, self._step_size)

    def _log2(self, env, instance_name, status, category, message) -> None:
        # FMI 2 messages are printf formats. fmpy's formatting proxy keeps one logger for the
        # whole process, which would mix the instances' logs, so none is used: a message that
        # escapes '%' as '%%' (as ours do) reads right; another FMU's arguments stay unexpanded.
        text = message.decode(errors="replace").replace("%%", "%")
        self._append(f"[{STATUS_NAMES.get(status, status)}] {text}")

    def _log3(self, env, status, category, message) -> None:
        self._append(f"[{STATUS_NAMES.get(status, status)}] {message.decode(errors='replace')}")

    def _append(self, line: str) -> None:
        self.log.append(line)
        self._logged += 1

    def _log_text(self, recent: int | None = None) -> str:
        """The FMU's messages since the current call began (or the last ``recent``), for an error."""
        n = self._logged - self._mark if recent is None else recent
        lines = list(self.log)[-n:] if n > 0 else []
        return ("\n  FMU log:\n    " + "\n    ".join(lines)) if lines else ""

    def _call(self, what: str, function, *args):
        """Run a wrapped fmpy call, turning failures into FMUError with the FMU's log."""
        self._mark = self._logged
        try:
            return function(*args)
        except FMICallException as exc:
            raise FMUError(f"{self.name}: {exc}{self._log_text()}") from exc
        except Exception as exc:
            raise FMUError(f"{self.name}: {what} failed: {exc}{self._log_text()}") from exc

    def variable(self, name: str) -> FmuVariable:
        try:
            return self.variables[name]
        except KeyError:
            raise FMUError(f"{self.name} ({self.path.name}) has no variable {name!r}") from None

    # ------------------------------------------------------------------ typed access (not the hot path)

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set variables by name; each value (or text) is converted to the variable's FMI type by
        :func:`sprayboom.common.values.parse_value`, which refuses what does not fit (InputError)."""
        for name, value in values.items():
            v = self.variable(name)
            where = f"{self.name}.{name}"
            vr = [v.value_reference]
            f = self.fmu
            kind = value_kind(v.type)
            items = list(value) if _is_sequence(value) else [value]
            data = [parse_value(x, v.type, where, finite=isinstance(x, str), items=v.item_values) for x in items]
            if kind == "Float64":
                call = f.setReal if self.fmi_version == 2 else f.setFloat64
            elif kind == "Int32":  # FMI 2 sets an Enumeration as an Integer, FMI 3 as an Int64
                call = f.setInteger if self.fmi_version == 2 else (f.setInt64 if v.type == "Enumeration" else f.setInt32)
            elif kind == "Boolean":
                call = f.setBoolean
            else:
                call = f.setString
            self._call(f"setting {name} = {value!r}", call, vr, data)

    def get_values(self, names: Iterable[str]) -> list[Any]:
        """Get variables by name (FMI 3 arrays come back as lists)."""
        out = []
        for name in names:
            v = self.variable(name)
            f = self.fmu
            if v.type in ("Real", "Float64"):
                call = f.getReal if self.fmi_version == 2 else f.getFloat64
            elif v.type in ("Integer", "Int32", "Enumeration"):
                call = f.getInteger if self.fmi_version == 2 else (f.getInt64 if v.type == "Enumeration" else f.getInt32)
            elif v.type == "Boolean":
                call = f.getBoolean
            elif v.type == "String":
                call = f.getString
            else:
                raise FMUError(f"{self.name}: variable {name} has type {v.type}, which cannot be read")
            if self.fmi_version == 3:
                values = self._call(f"getting {name}", call, [v.value_reference], v.count)
            else:
                values = self._call(f"getting {name}", call, [v.value_reference])
            values = [x.decode() if isinstance(x, bytes) else x for x in values]
            out.append(values[0] if v.count == 1 else list(values))
        return out

    # ------------------------------------------------------------------ life cycle

    def enter_initialization(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        if self.fmi_version == 2:
            self._call("setupExperiment", self.fmu.setupExperiment, None, start_time, stop_time)
            self._call("enterInitializationMode", self.fmu.enterInitializationMode)
        else:
            self._call("enterInitializationMode", self.fmu.enterInitializationMode, None, start_time, stop_time)

    def exit_initialization(self) -> None:
        self._call("exitInitializationMode", self.fmu.exitInitializationMode)

    def initialize(self, start_time: float = 0.0, parameters: Mapping[str, Any] | None = None,
                   stop_time: float | None = None) -> None:
        """Set parameters, then run initialization mode."""
        if parameters:
            self.set_values(parameters)
        self.enter_initialization(start_time, stop_time)
        self.exit_initialization()

    def do_step(self, time: float, step_size: float) -> None:
        """One communication step through the raw C function (see :meth:`raw_step`)."""
        self._step_time.value, self._step_size.value = time, step_size
        function, args = self._step_call
        status = function(*args)
        if status > 1:
            self._raise_status("doStep", status, f" at t = {time:.9g} s with step {step_size:.9g} s")

    def _raise_status(self, what: str, status: int, detail: str = "") -> None:
        # raw calls in hot loops set no mark: show the FMU's last messages
        raise FMUError(f"{self.name}: {what}{detail} returned {STATUS_NAMES.get(status, status)}"
                       f"{self._log_text(recent=20)}")

    def raise_status(self, what: str, status: int, detail: str = "") -> None:
        """Raise FMUError for a raw call that returned ``status``, with the FMU's log."""
        self._raise_status(what, status, detail)

    def real_port(self, names: Sequence[str], buffer: np.ndarray | None = None) -> "RealPort":
        """A preallocated fast accessor for the Real/Float64 scalars ``names`` (see RealPort)."""
        for name in names:
            v = self.variable(name)
            if v.type not in ("Real", "Float64"):
                raise FMUError(f"{self.name}: {name} is {v.type}, not a real variable")
        return RealPort(self, list(names), buffer)

    @property
    def instance_address(self) -> int:
        """The FMU instance (fmi2Component / fmi3Instance) as an address, for the C kernel."""
        return self._c

    def function_address(self, name: str) -> int:
        """Address of the FMU library's exported function ``name`` (e.g. "fmi2DoStep"), for the C kernel."""
        return ctypes.cast(getattr(self._raw, name), ctypes.c_void_p).value

    @property
    def step_function(self) -> str:
        return "fmi2DoStep" if self.fmi_version == 2 else "fmi3DoStep"

    def raw_step(self, time: ctypes.c_double, step_size: ctypes.c_double):
        """The raw doStep as ``(function, args)`` for hot loops: ``function(*args)`` steps from
        ``time.value`` by ``step_size.value`` and returns the FMI status."""
        if self.fmi_version == 2:
            return self._raw.fmi2DoStep, (self._handle, time, step_size, ctypes.c_int(1))
        return self._raw.fmi3DoStep, (self._handle, time, step_size, ctypes.c_bool(True), *self._step_refs)

    def terminate(self) -> None:
        self._call("terminate", self.fmu.terminate)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.fmu.freeInstance()
        finally:
            self._remove_unzip()

    def _remove_unzip(self) -> None:
        if self._owns_unzip:
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> "Component":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RealPort:
    """Fixed list of real scalars of one component, read or written in one raw FMI call.

    ``values`` is a float64 numpy array: the port's own, or a contiguous slice of a larger
    array given as ``buffer`` (the master's signal vector), which the FMU then reads from or
    writes into directly.
    """

    def __init__(self, component: Component, names: list[str], buffer: np.ndarray | None = None):
        self.component = component
        self.names = names
        n = len(names)
        self.values = np.zeros(n) if buffer is None else buffer
        if self.values.shape != (n,) or self.values.dtype != np.float64 or not self.values.flags.c_contiguous:
            raise ValueError(f"buffer must be a contiguous float64 array of {n} values")
        self._vrs = (ctypes.c_uint32 * n)(*[component.variables[x].value_reference for x in names])
        pointer = self.values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        dll, count = component._raw, ctypes.c_size_t(n)  # raw functions: arguments ready-made
        if component.fmi_version == 2:
            self.get_function, self.set_function = "fmi2GetReal", "fmi2SetReal"
            args = (component._handle, self._vrs, count, pointer)
        else:
            self.get_function, self.set_function = "fmi3GetFloat64", "fmi3SetFloat64"
            args = (component._handle, self._vrs, count, pointer, count)
        self._get, self._put = getattr(dll, self.get_function), getattr(dll, self.set_function)
        self._args = args

    @property
    def value_references(self) -> ctypes.Array:
        """The ports' value references (a ctypes uint32 array that lives as long as the port)."""
        return self._vrs

    @property
    def raw_get(self) -> tuple[Callable[..., int], tuple]:
        """``(function, args)``: ``function(*args)`` fetches the values into :attr:`values` and
        returns the FMI status (for hot loops that check statuses themselves)."""
        return self._get, self._args

    @property
    def raw_set(self) -> tuple[Callable[..., int], tuple]:
        """``(function, args)``: ``function(*args)`` sends :attr:`values` and returns the FMI status."""
        return self._put, self._args

    def read(self) -> None:
        """Fetch the current values into :attr:`values`."""
        status = self._get(*self._args)
        if status > 1:
            self.component._raise_status("get", status, f" of {self.names}")

    def write(self) -> None:
        """Send :attr:`values` to the FMU."""
        status = self._put(*self._args)
        if status > 1:
            self.component._raise_status("set", status, f" of {self.names} = {list(self.values)}")

    def array(self) -> np.ndarray:
        return self.values
