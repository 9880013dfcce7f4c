"""A raw ctypes driver for our FMUs, FMI 2.0 and 3.0 behind one interface, for the abuse tests.

fmpy's wrappers raise on a bad status and fill in arguments; the abuse tests need the opposite:
every status code, every logged message, NULL pointers and wrong call sequences on purpose. Each
call returns the FMI status (and values); the messages the FMU logged during the last call are in
:attr:`Instance.recent`. Values are addressed by kind (:attr:`sprayboom.fmubuild.harness.Variable.kind`): an
Enumeration ("enum") goes through fmi2Get/SetInteger in FMI 2 and fmi3Get/SetInt64 in FMI 3. The layout of our serialized FMU state (fmu_src/common/fmu_state.c,
``SerializedHeader``) is read by :class:`SerializedState`.
"""

from __future__ import annotations

import ctypes
import struct
from ctypes import (CFUNCTYPE, POINTER, byref, c_bool, c_char_p, c_double, c_int, c_int32, c_int64, c_size_t,
                    c_uint, c_void_p)
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from sprayboom.fmubuild.harness import FmuBinary, Variable

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

_LOG2 = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
_LOG3 = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
#: every model the abuse tests drive (each in FMI 2 and 3)
MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")

_ALLOC = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
_FREE = CFUNCTYPE(None, c_void_p)


class _Callbacks2(ctypes.Structure):
    _fields_ = [("logger", _LOG2), ("allocateMemory", _ALLOC), ("freeMemory", _FREE),
                ("stepFinished", c_void_p), ("componentEnvironment", c_void_p)]


class _EventInfo2(ctypes.Structure):
    _fields_ = [("newDiscreteStatesNeeded", c_int), ("terminateSimulation", c_int),
                ("nominalsOfContinuousStatesChanged", c_int), ("valuesOfContinuousStatesChanged", c_int),
                ("nextEventTimeDefined", c_int), ("nextEventTime", c_double)]


class Fmu:
    """An extracted FMU, its binary loaded once (ctypes) and its variables by name."""

    def __init__(self, path: str | Path, unzip_dir: str | Path):
        self.binary = FmuBinary.unpack(path, unzip_dir)
        self.path = Path(path)
        self.version = self.binary.version
        self.model = self.binary.library.stem
        self.token = self.binary.token
        self.dir = self.binary.library.parents[2]
        self.library = self.binary.library
        self.dll = ctypes.CDLL(str(self.library))
        self.variables: dict[str, Variable] = dict(self.binary.variables)
        self._bind()

    @property
    def resources(self) -> Path:
        return self.dir / "resources"

    def vars(self, causality: str | None = None, kind: str | None = None) -> list[Variable]:
        return [v for v in self.variables.values()
                if (causality is None or v.causality == causality) and (kind is None or v.kind == kind)]

    def _bind(self) -> None:
        d = self.dll
        vrs = POINTER(c_uint)
        if self.version == 2:
            sig = {
                "fmi2Instantiate": (c_void_p, [c_char_p, c_int, c_char_p, c_char_p, POINTER(_Callbacks2), c_int, c_int]),
                "fmi2SetupExperiment": (c_int, [c_void_p, c_int, c_double, c_double, c_int, c_double]),
                "fmi2DoStep": (c_int, [c_void_p, c_double, c_double, c_int]),
                "fmi2GetReal": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_double)]),
                "fmi2SetReal": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_double)]),
                "fmi2GetInteger": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int)]),
                "fmi2SetInteger": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int)]),
                "fmi2GetBoolean": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int)]),
                "fmi2SetBoolean": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int)]),
                "fmi2GetString": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_char_p)]),
                "fmi2SetString": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_char_p)]),
                "fmi2GetRealStatus": (c_int, [c_void_p, c_int, POINTER(c_double)]),
                "fmi2SetDebugLogging": (c_int, [c_void_p, c_int, c_size_t, POINTER(c_char_p)]),
            }
            state = "FMUstate"
            names = {"get_state": "fmi2GetFMUstate", "set_state": "fmi2SetFMUstate", "free_state": "fmi2FreeFMUstate",
                     "size": "fmi2SerializedFMUstateSize", "serialize": "fmi2SerializeFMUstate",
                     "deserialize": "fmi2DeSerializeFMUstate"}
            for f in ("EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset"):
                sig[f"fmi2{f}"] = (c_int, [c_void_p])
            sig["fmi2FreeInstance"] = (None, [c_void_p])
        else:
            flags = [POINTER(c_bool), POINTER(c_bool), POINTER(c_bool), POINTER(c_double)]
            sig = {
                "fmi3InstantiateCoSimulation": (c_void_p, [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool, c_bool,
                                                           vrs, c_size_t, c_void_p, _LOG3, c_void_p]),
                "fmi3EnterInitializationMode": (c_int, [c_void_p, c_bool, c_double, c_double, c_bool, c_double]),
                "fmi3DoStep": (c_int, [c_void_p, c_double, c_double, c_bool, *flags]),
                "fmi3GetFloat64": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_double), c_size_t]),
                "fmi3SetFloat64": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_double), c_size_t]),
                "fmi3GetInt32": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int32), c_size_t]),
                "fmi3SetInt32": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int32), c_size_t]),
                "fmi3GetInt64": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int64), c_size_t]),
                "fmi3SetInt64": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_int64), c_size_t]),
                "fmi3GetBoolean": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_bool), c_size_t]),
                "fmi3SetBoolean": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_bool), c_size_t]),
                "fmi3GetString": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_char_p), c_size_t]),
                "fmi3SetString": (c_int, [c_void_p, vrs, c_size_t, POINTER(c_char_p), c_size_t]),
                "fmi3SetDebugLogging": (c_int, [c_void_p, c_bool, c_size_t, POINTER(c_char_p)]),
            }
            names = {"get_state": "fmi3GetFMUState", "set_state": "fmi3SetFMUState", "free_state": "fmi3FreeFMUState",
                     "size": "fmi3SerializedFMUStateSize", "serialize": "fmi3SerializeFMUState",
                     "deserialize": "fmi3DeserializeFMUState"}
            for f in ("ExitInitializationMode", "Terminate", "Reset"):
                sig[f"fmi3{f}"] = (c_int, [c_void_p])
            sig["fmi3FreeInstance"] = (None, [c_void_p])
        # Model Exchange (the same signatures in both versions but for the event calls)
        v = self.version
        doubles = POINTER(c_double)
        for name in ("SetContinuousStates", "GetContinuousStates", "GetNominalsOfContinuousStates",
                     "GetEventIndicators", "GetDerivatives" if v == 2 else "GetContinuousStateDerivatives"):
            sig[f"fmi{v}{name}"] = (c_int, [c_void_p, doubles, c_size_t])
        sig[f"fmi{v}SetTime"] = (c_int, [c_void_p, c_double])
        for name in ("EnterEventMode", "EnterContinuousTimeMode"):
            sig[f"fmi{v}{name}"] = (c_int, [c_void_p])
        if v == 2:
            sig["fmi2NewDiscreteStates"] = (c_int, [c_void_p, POINTER(_EventInfo2)])
            sig["fmi2CompletedIntegratorStep"] = (c_int, [c_void_p, c_int, POINTER(c_int), POINTER(c_int)])
        else:
            sig["fmi3InstantiateModelExchange"] = (c_void_p, [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_void_p,
                                                              _LOG3])
            sig["fmi3UpdateDiscreteStates"] = (c_int, [c_void_p, *[POINTER(c_bool)] * 5, POINTER(c_double)])
            sig["fmi3CompletedIntegratorStep"] = (c_int, [c_void_p, c_bool, POINTER(c_bool), POINTER(c_bool)])
            sig["fmi3GetNumberOfContinuousStates"] = (c_int, [c_void_p, POINTER(c_size_t)])
            sig["fmi3GetNumberOfEventIndicators"] = (c_int, [c_void_p, POINTER(c_size_t)])
        sig[names["get_state"]] = (c_int, [c_void_p, POINTER(c_void_p)])
        sig[names["set_state"]] = (c_int, [c_void_p, c_void_p])
        sig[names["free_state"]] = (c_int, [c_void_p, POINTER(c_void_p)])
        sig[names["size"]] = (c_int, [c_void_p, c_void_p, POINTER(c_size_t)])
        sig[names["serialize"]] = (c_int, [c_void_p, c_void_p, c_char_p, c_size_t])
        sig[names["deserialize"]] = (c_int, [c_void_p, c_char_p, c_size_t, POINTER(c_void_p)])
        self.state_functions = names
        for name, (restype, argtypes) in sig.items():
            f = getattr(d, name)
            f.restype, f.argtypes = restype, argtypes
        self.f = d

    def instantiate(self, name: str = "abuse", logging_on: bool = False, token: str | None = None,
                    resources: bool = True, logger: bool = True, model_exchange: bool = False) -> "Instance":
        """A new instance (Instance.handle is None when the FMU refused to instantiate)."""
        return Instance(self, name, logging_on, self.token if token is None else token, resources, logger,
                        model_exchange)

    @property
    def n_states(self) -> int:
        return self.binary.n_states

    @property
    def n_indicators(self) -> int:
        return self.binary.n_indicators


class Instance:
    """One instance; every method returns the FMI status (and the values of a getter)."""

    def __init__(self, fmu: Fmu, name: str, logging_on: bool, token: str, resources: bool, logger: bool,
                 model_exchange: bool = False):
        self.fmu = fmu
        self.model_exchange = model_exchange
        self.v = fmu.version
        self.name = name
        self.log: list[tuple[int, str]] = []  # (status, message) of every message
        self.recent: list[tuple[int, str]] = []  # the messages of the last call
        self.start_time = 0.0
        f = fmu.f
        if self.v == 2:
            self._cb_log = _LOG2(self._log2)
            self._callbacks = _Callbacks2(self._cb_log if logger else _LOG2(), _ALLOC(), _FREE(), None, None)
            uri = fmu.resources.as_uri() if resources else None
            self.handle = self._call(f.fmi2Instantiate, name.encode(), 0 if model_exchange else 1, token.encode(),
                                     uri.encode() if uri else None, byref(self._callbacks), 0, int(logging_on))
        else:
            self._cb_log = _LOG3(self._log3) if logger else _LOG3()
            path = (str(fmu.resources) + "/").encode() if resources else None
            if model_exchange:
                self.handle = self._call(f.fmi3InstantiateModelExchange, name.encode(), token.encode(), path, False,
                                         logging_on, None, self._cb_log)
            else:
                self.handle = self._call(f.fmi3InstantiateCoSimulation, name.encode(), token.encode(), path, False,
                                         logging_on, False, False, None, 0, None, self._cb_log, None)

    # ------------------------------------------------------------------ plumbing

    def _log2(self, env, instance_name, status, category, message):
        self._append(status, message.decode(errors="replace").replace("%%", "%"))

    def _log3(self, env, status, category, message):
        self._append(status, message.decode(errors="replace"))

    def _append(self, status, text):
        self.log.append((status, text))
        self.recent.append((status, text))

    def _call(self, function, *args):
        self.recent = []
        return function(*args)

    @property
    def text(self) -> str:
        """The messages of the last call, one per line."""
        return "\n".join(m for _, m in self.recent)

    def _fn(self, name2: str, name3: str):
        return getattr(self.fmu.f, name2 if self.v == 2 else name3)

    # ------------------------------------------------------------------ life cycle

    def setup(self, start_time: float = 0.0) -> int:
        """FMI 2: fmi2SetupExperiment; FMI 3: the start time for enter_initialization."""
        if self.v == 2:
            return self._call(self.fmu.f.fmi2SetupExperiment, self.handle, 0, 0.0, start_time, 0, 0.0)
        self.start_time = start_time
        return OK

    def enter_init(self) -> int:
        if self.v == 2:
            return self._call(self.fmu.f.fmi2EnterInitializationMode, self.handle)
        return self._call(self.fmu.f.fmi3EnterInitializationMode, self.handle, False, 0.0, self.start_time, False, 0.0)

    def exit_init(self) -> int:
        return self._call(self._fn("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"), self.handle)

    def initialize(self, start_time: float = 0.0, **values) -> None:
        """setup, set values by name, enter and exit initialization; AssertionError on a bad status."""
        assert self.setup(start_time) == OK, self.text
        assert self.enter_init() == OK, self.text
        if values:
            assert self.set_values(values) == OK, self.text
        assert self.exit_init() == OK, self.text

    def do_step(self, t: float, h: float) -> int:
        if self.v == 2:
            return self._call(self.fmu.f.fmi2DoStep, self.handle, t, h, 1)
        flags = [c_bool(), c_bool(), c_bool(), c_double()]
        return self._call(self.fmu.f.fmi3DoStep, self.handle, t, h, True, *[byref(x) for x in flags])

    def terminate(self) -> int:
        return self._call(self._fn("fmi2Terminate", "fmi3Terminate"), self.handle)

    def reset(self) -> int:
        return self._call(self._fn("fmi2Reset", "fmi3Reset"), self.handle)

    def free(self) -> None:
        if self.handle:
            self._call(self._fn("fmi2FreeInstance", "fmi3FreeInstance"), self.handle)
            self.handle = None

    def set_debug_logging(self, on: bool, categories: Sequence[str] = ()) -> int:
        array = (c_char_p * max(1, len(categories)))(*[c.encode() for c in categories])
        return self._call(self._fn("fmi2SetDebugLogging", "fmi3SetDebugLogging"), self.handle, on, len(categories),
                          array)

    # ------------------------------------------------------------------ values

    _C = {2: {"real": c_double, "int": c_int, "enum": c_int, "bool": c_int, "string": c_char_p},
          3: {"real": c_double, "int": c_int32, "enum": c_int64, "bool": c_bool, "string": c_char_p}}
    _NAMES = {2: {"real": "Real", "int": "Integer", "enum": "Integer", "bool": "Boolean", "string": "String"},
              3: {"real": "Float64", "int": "Int32", "enum": "Int64", "bool": "Boolean", "string": "String"}}

    def get(self, kind: str, vrs: Sequence[int], n_values: int | None = None) -> tuple[int, list]:
        """fmiGet<kind>; FMI 3 needs n_values when arrays are addressed (default: len(vrs))."""
        n = len(vrs) if n_values is None else n_values
        ctype = self._C[self.v][kind]
        out = (ctype * max(1, n))()
        array = (c_uint * max(1, len(vrs)))(*vrs)
        f = getattr(self.fmu.f, f"fmi{self.v}Get{self._NAMES[self.v][kind]}")
        args = (self.handle, array, len(vrs), out) + ((n,) if self.v == 3 else ())
        status = self._call(f, *args)
        values = list(out)[:n]
        if kind == "string":
            values = [x.decode(errors="replace") if x is not None else None for x in values]
        elif kind == "bool":
            values = [bool(x) for x in values]
        return status, values

    def set(self, kind: str, vrs: Sequence[int], values: Sequence[Any], n_values: int | None = None) -> int:
        n = len(values) if n_values is None else n_values
        ctype = self._C[self.v][kind]
        if kind == "string":
            data = [None if x is None else (x if isinstance(x, bytes) else str(x).encode()) for x in values]
        else:
            data = list(values)
        if kind in ("int", "enum"):  # ctypes would wrap a value that does not fit the C type
            limit = 2 ** (8 * ctypes.sizeof(ctype) - 1)
            wide = [x for x in data if not -limit <= x < limit]
            if wide:
                raise OverflowError(f"{wide} do not fit fmi{self.v}Set{self._NAMES[self.v][kind]}'s C type")
        array_values = (ctype * max(1, len(values)))(*data)
        array = (c_uint * max(1, len(vrs)))(*vrs)
        f = getattr(self.fmu.f, f"fmi{self.v}Set{self._NAMES[self.v][kind]}")
        args = (self.handle, array, len(vrs), array_values) + ((n,) if self.v == 3 else ())
        return self._call(f, *args)

    def var(self, name: str) -> Variable:
        return self.fmu.variables[name]

    def set_values(self, values: dict[str, Any]) -> int:
        """Set variables by name (an FMI 3 array takes a sequence); the worst status."""
        worst = OK
        for name, value in values.items():
            v = self.var(name)
            items = list(value) if v.count > 1 and self.v == 3 else [value]
            worst = max(worst, self.set(v.kind, [v.vr], items))
            if worst > WARNING:
                return worst
        return worst

    def get_value(self, name: str) -> tuple[int, Any]:
        v = self.var(name)
        n = v.count if self.v == 3 else 1
        status, values = self.get(v.kind, [v.vr], n)
        return status, (values if n > 1 else values[0])

    def outputs(self) -> tuple[int, list[float]]:
        """All Real outputs, in table order."""
        vrs = [v.vr for v in self.fmu.vars("output", "real")]
        return self.get("real", vrs)

    # ------------------------------------------------------------------ Model Exchange

    def set_time(self, t: float) -> int:
        return self._call(getattr(self.fmu.f, f"fmi{self.v}SetTime"), self.handle, t)

    def _array_call(self, name: str, n: int, values: Sequence[float] | None = None,
                    null: bool = False) -> tuple[int, list[float]]:
        array = None if null else (c_double * max(1, n))(*(values or []))
        status = self._call(getattr(self.fmu.f, f"fmi{self.v}{name}"), self.handle, array, n)
        return status, ([] if null else list(array)[:n])

    def set_states(self, x: Sequence[float], n: int | None = None, null: bool = False) -> int:
        return self._array_call("SetContinuousStates", len(x) if n is None else n, x, null)[0]

    def get_states(self, n: int | None = None, null: bool = False) -> tuple[int, list[float]]:
        return self._array_call("GetContinuousStates", self.fmu.n_states if n is None else n, null=null)

    def derivatives(self, n: int | None = None, null: bool = False) -> tuple[int, list[float]]:
        name = "GetDerivatives" if self.v == 2 else "GetContinuousStateDerivatives"
        return self._array_call(name, self.fmu.n_states if n is None else n, null=null)

    def indicators(self, n: int | None = None, null: bool = False) -> tuple[int, list[float]]:
        return self._array_call("GetEventIndicators", self.fmu.n_indicators if n is None else n, null=null)

    def nominals(self, n: int | None = None) -> tuple[int, list[float]]:
        return self._array_call("GetNominalsOfContinuousStates", self.fmu.n_states if n is None else n)

    def enter_event_mode(self) -> int:
        return self._call(getattr(self.fmu.f, f"fmi{self.v}EnterEventMode"), self.handle)

    def enter_continuous(self) -> int:
        return self._call(getattr(self.fmu.f, f"fmi{self.v}EnterContinuousTimeMode"), self.handle)

    def update_discrete(self) -> tuple[int, bool, float | None]:
        """fmi2NewDiscreteStates / fmi3UpdateDiscreteStates: (status, needs another update, next
        event time or None)."""
        if self.v == 2:
            info = _EventInfo2()
            status = self._call(self.fmu.f.fmi2NewDiscreteStates, self.handle, byref(info))
            return status, bool(info.newDiscreteStatesNeeded), \
                info.nextEventTime if info.nextEventTimeDefined else None
        flags = [c_bool() for _ in range(5)]
        next_time = c_double()
        status = self._call(self.fmu.f.fmi3UpdateDiscreteStates, self.handle, *[byref(x) for x in flags],
                            byref(next_time))
        return status, flags[0].value, next_time.value if flags[4].value else None

    def completed_step(self) -> tuple[int, bool]:
        """completedIntegratorStep: (status, enterEventMode)."""
        enter, terminate = (c_int(), c_int()) if self.v == 2 else (c_bool(), c_bool())
        status = self._call(getattr(self.fmu.f, f"fmi{self.v}CompletedIntegratorStep"), self.handle, 1,
                            byref(enter), byref(terminate))
        return status, bool(enter.value)

    def start_integration(self, start_time: float = 0.0, **values) -> float | None:
        """initialize, the initial event, continuous-time mode; the next event time."""
        self.initialize(start_time, **values)
        status, _, next_time = self.update_discrete()
        assert status == OK, self.text
        assert self.enter_continuous() == OK, self.text
        return next_time

    # ------------------------------------------------------------------ FMU state

    def _state_fn(self, what):
        return getattr(self.fmu.f, self.fmu.state_functions[what])

    def get_state(self, into: int | None = None) -> tuple[int, int | None]:
        state = c_void_p(into)
        status = self._call(self._state_fn("get_state"), self.handle, byref(state))
        return status, state.value

    def set_state(self, state: int | None) -> int:
        return self._call(self._state_fn("set_state"), self.handle, state)

    def free_state(self, state: int | None) -> int:
        s = c_void_p(state)
        return self._call(self._state_fn("free_state"), self.handle, byref(s))

    def serialized_size(self, state: int | None) -> tuple[int, int]:
        size = c_size_t()
        status = self._call(self._state_fn("size"), self.handle, state, byref(size))
        return status, size.value

    def serialize(self, state: int) -> tuple[int, bytes]:
        status, size = self.serialized_size(state)
        if status != OK:
            return status, b""
        buffer = ctypes.create_string_buffer(size)
        status = self._call(self._state_fn("serialize"), self.handle, state, buffer, size)
        return status, buffer.raw

    def deserialize(self, data: bytes, into: int | None = None) -> tuple[int, int | None]:
        state = c_void_p(into)
        status = self._call(self._state_fn("deserialize"), self.handle, data, len(data), byref(state))
        return status, state.value


_HEADER = struct.Struct("<8sII64sIIIIIIIIQ")  # SerializedHeader in fmu_src/common/fmu_state.c
# time, start_time, input_time, sample_wait, initialized, outputs_valid, samples_done, elapsed, elapsed_lo
# (FmuSnapshot)
_SNAPSHOT = struct.Struct("<dddd??6xddd")


@dataclass
class SerializedState:
    """Our serialized FMU state: header, snapshot (raw C struct), model data; editable."""

    data: bytearray

    FIELDS = ("magic", "format_version", "header_size", "token", "mode", "snapshot_size", "variables_offset",
              "variables_size", "states_offset", "n_states", "model_state_offset", "model_state_size", "cache_size")

    def header(self) -> dict[str, Any]:
        return dict(zip(self.FIELDS, _HEADER.unpack_from(self.data, 0)))

    def set_header(self, **fields) -> None:
        h = self.header()
        h.update(fields)
        _HEADER.pack_into(self.data, 0, *[h[k] for k in self.FIELDS])

    @property
    def snapshot_offset(self) -> int:
        return _HEADER.size

    def region(self, name: str) -> tuple[int, int]:
        """(offset in data, size) of "variables", "states", "model_state", "cache" or "core"."""
        h = self.header()
        base = self.snapshot_offset
        if name == "core":
            return base, _SNAPSHOT.size
        if name == "variables":
            return base + h["variables_offset"], h["variables_size"]
        if name == "states":
            return base + h["states_offset"], 8 * h["n_states"]
        if name == "model_state":
            return base + h["model_state_offset"], h["model_state_size"]
        if name == "cache":
            return base + h["snapshot_size"], h["cache_size"]
        raise KeyError(name)

    def core(self) -> dict[str, Any]:
        names = ("time", "start_time", "input_time", "sample_wait", "initialized", "outputs_valid", "samples_done",
                 "elapsed", "elapsed_lo")
        return dict(zip(names, _SNAPSHOT.unpack_from(self.data, self.snapshot_offset)))

    def set_core(self, **fields) -> None:
        c = self.core()
        c.update(fields)
        _SNAPSHOT.pack_into(self.data, self.snapshot_offset, *c.values())

    def put(self, offset: int, raw: bytes) -> None:
        self.data[offset:offset + len(raw)] = raw

    def bytes(self) -> bytes:
        return bytes(self.data)
