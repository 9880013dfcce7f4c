"""C tools that drive built FMUs with no Python in the process: the harness (one FMU or a
system, for valgrind, the 24 h runs and the runs on other platforms), the seeded call-sequence
fuzzer, and the part of the abuse matrix that runs where Python cannot load the FMU.

The C sources are in ``fmubuild/c_tools/``; :func:`compile_tool` builds them (optionally with
sanitizers, or for another platform: :mod:`sprayboom.fmubuild.platforms`), :class:`FmuBinary` reads what
they need from an FMU (binary, token, resources, variables), :func:`harness_config` writes a
harness configuration, :func:`run_harness`, :func:`run_fuzzer` and :func:`run_abuse` run them
(under wine or qemu-user through a :class:`sprayboom.fmubuild.foreign.Runner`) and parse their ``key
value`` reports.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import fmpy
import numpy as np

from sprayboom.common.errors import BuildError, InputError
from sprayboom.common.values import parse_value
from sprayboom.fmubuild.compiler import compiler, fmi_headers_dir
from sprayboom.fmubuild.foreign import Runner
from sprayboom.fmubuild.platforms import Platform, native_platform

TOOLS_DIR = Path(__file__).resolve().parent / "c_tools"
TOOLS = ("fmu_harness", "fmu_fuzz", "fmu_abuse")
#: the tools that also build for Windows (the fuzzer's hang and crash guards are POSIX signals)
PORTABLE_TOOLS = ("fmu_harness", "fmu_abuse")
#: Sanitizer flags for the tools and the FMUs (float-cast-overflow is not part of gcc's "undefined").
SANITIZE_FLAGS = ("-fsanitize=address,undefined,float-cast-overflow", "-fno-omit-frame-pointer", "-g")
#: fmpy's type names (FMI 2 and 3) to the kinds of value the tools access. An Enumeration is its own kind:
#: FMI 2 accesses it with the Integer functions, FMI 3 with the Int64 ones (never Int32).
_KIND = {"Real": "real", "Float64": "real", "Integer": "int", "Int32": "int", "Enumeration": "enum",
         "Boolean": "bool", "String": "string"}
#: a kind's type name for sprayboom.common.values.parse_value
_TYPE_NAME = {"real": "Float64", "int": "Int32", "enum": "Enumeration", "bool": "Boolean", "string": "String"}


def compile_tool(name: str, out_dir: str | Path, extra_flags: Sequence[str] = (),
                 target: Platform | None = None) -> Path:
    """Compile ``c_tools/<name>.c`` with the shared host layer into ``out_dir/<name>`` (Windows:
    ``<name>.exe``, linked so that it needs only Windows' own DLLs) for ``target`` (default:
    this machine)."""
    if name not in TOOLS:
        raise ValueError(f"tool must be one of {TOOLS}, not {name!r}")
    target = target or native_platform()
    windows = target.suffix == ".dll"
    if windows and name not in PORTABLE_TOOLS:
        raise BuildError(f"{name} runs on POSIX systems only (tools for Windows: {', '.join(PORTABLE_TOOLS)})")
    out = Path(out_dir) / (name + (".exe" if windows else ""))
    out.parent.mkdir(parents=True, exist_ok=True)
    libraries = ["-static-libgcc", "-lm"] if windows else ["-ldl", "-lm"]
    # the Model Exchange host (the fuzzer's, POSIX only) beside the shared one where it runs
    hosts = [TOOLS_DIR / "fmi_host.c"] + ([] if windows else [TOOLS_DIR / "fmi_host_me.c"])
    command = [compiler(target), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", *target.cflags, *extra_flags,
               f"-I{TOOLS_DIR}", f"-I{fmi_headers_dir()}", str(TOOLS_DIR / f"{name}.c"), *map(str, hosts),
               "-o", str(out), *libraries]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling {name} failed:\n{' '.join(command)}\n{result.stderr.strip()}")
    return out


def _number(text: Any) -> float | None:
    return None if text in (None, "") else float(text)


@dataclass(frozen=True)
class Variable:
    """A variable of an FMU's model description (an FMI 3 array is one, with count > 1).

    An Enumeration (kind "enum") has its items, (name, value) pairs, and min and max are the
    smallest and the largest item (the build makes the items consecutive)."""

    name: str
    vr: int
    kind: str  # "real", "int", "enum", "bool", "string"
    causality: str
    variability: str
    count: int
    unit: str | None = None
    start: Any = None
    min: float | None = None
    max: float | None = None
    items: tuple[tuple[str, int], ...] = ()

    def item_values(self) -> dict[str, int]:
        """An Enumeration's items by name (empty for other kinds)."""
        return dict(self.items)


@dataclass(frozen=True)
class FmuBinary:
    """An FMU unzipped for the C tools."""

    path: Path
    version: int
    token: str
    library: Path  # the binary, on this machine
    resource: str  # as the tool sees it: FMI 2 the file URI of resources/, FMI 3 its path with a separator
    variables: Mapping[str, Variable]
    load_path: str = ""  # the binary as the tool sees it (wine: Z:\\...)
    n_states: int = 0  # Model Exchange: continuous states and event indicators
    n_indicators: int = 0

    @classmethod
    def unpack(cls, fmu: str | Path, folder: str | Path, runner: Runner | None = None) -> "FmuBinary":
        """Unzip ``fmu`` into ``folder`` (created) and read its model description; the binary of
        ``runner``'s platform (default: this machine's), paths as a tool run by it sees them."""
        fmu, folder = Path(fmu), Path(folder)
        runner = runner or Runner(native_platform())
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        md = fmpy.read_model_description(str(fmu))
        version = int(md.fmiVersion[0])
        library = folder / runner.target.binary_path(version, md.coSimulation.modelIdentifier)
        if not library.is_file():
            raise BuildError(f"{fmu} has no {runner.target.name} binary ({library.relative_to(folder)})")
        resource = runner.resource_location(folder, version)
        variables = {}
        for v in md.modelVariables:
            if v.causality == "independent":
                continue
            count = 1
            for d in getattr(v, "dimensions", None) or []:
                count *= int(d.start)
            kind = _KIND[v.type]
            low, high = _number(v.min), _number(v.max)
            items: tuple[tuple[str, int], ...] = ()
            if kind == "enum":
                items = tuple((i.name, int(i.value)) for i in v.declaredType.items)
                values = [value for _, value in items]
                low = low if low is not None else float(min(values))
                high = high if high is not None else float(max(values))
            variables[v.name] = Variable(v.name, v.valueReference, kind, v.causality, v.variability, count,
                                         v.unit, v.start, low, high, items)
        return cls(fmu, version, md.guid, library, resource, variables, runner.path(library),
                   md.numberOfContinuousStates, md.numberOfEventIndicators)

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].vr
        except KeyError:
            raise BuildError(f"{self.path} has no variable {name!r}") from None


#: amplitude of a test input by unit: signals of the size the models see (assumption; any smooth
#: signal of that size serves a run that checks robustness, memory and the clock)
INPUT_AMPLITUDE = {"m": 0.01, "m/s": 0.03, "rad": 0.002, "rad/s": 0.005, "m/s2": 0.5}


def sine_inputs(component: str, binary: FmuBinary) -> list[tuple[str, float, float]]:
    """A sine for every Real input of ``binary``: amplitude by unit (:data:`INPUT_AMPLITUDE`),
    frequencies 0.4, 0.5, 0.6 ... Hz in table order; for :func:`harness_config`."""
    inputs = [v for v in binary.variables.values() if v.causality == "input" and v.kind == "real"]
    return [(f"{component}.{v.name}", INPUT_AMPLITUDE.get(v.unit or "", 0.01), 0.4 + 0.1 * k)
            for k, v in enumerate(inputs)]


def _kv(text: str) -> dict[str, Any]:
    """The ``key value`` lines of a tool's report (repeated keys collect into lists)."""
    out: dict[str, Any] = {}
    for line in text.splitlines():
        key, _, value = line.partition(" ")
        if not value:
            continue
        try:
            parsed: Any = int(value)
        except ValueError:
            try:
                parsed = float(value)
            except ValueError:
                parsed = value
        if key in out:
            out[key] = (out[key] if isinstance(out[key], list) else [out[key]]) + [parsed]
        else:
            out[key] = parsed
    return out


def harness_config(binaries: Mapping[str, FmuBinary], parameters: Mapping[str, Mapping[str, Any]],
                   connections: Iterable[tuple[str, str]], sines: Iterable[tuple[str, float, float]],
                   outputs: Iterable[str], step: float, n_steps: int, clock: str = "multiply",
                   start_time: float = 0.0, states_every: int = 0, finish_reset: bool = False,
                   progress_every: int = 0, record_every: int = 0) -> str:
    """The harness configuration (see fmu_harness.c).

    Parameters
    ----------
    binaries : component name -> its unpacked FMU, in stepping order
    parameters : component name -> {variable: value} (Real, Integer, Enumeration (a value or an
        item's name) or Boolean), checked by :func:`sprayboom.common.values.parse_value`
    connections : (source, target) as ``Component.variable`` (Real to Real)
    sines : (``Component.variable``, amplitude, frequency [Hz]) inputs driven by a sine of time
    outputs : ``Component.variable`` Reals reported at the end
    step, n_steps : communication step [s] and number of steps
    clock : "multiply" (t = start + k h) or "accumulate" (t += h), the host's clock
    states_every : every so many steps each FMU's state goes through get, serialize,
        deserialize and set (0: never)
    finish_reset : after the run, reset, initialize again and run 100 more steps
    record_every : every so many steps the outputs, as a "sample" line (:func:`samples`)
    """
    if clock not in ("multiply", "accumulate"):
        raise ValueError(f"clock must be 'multiply' or 'accumulate', not {clock!r}")

    def split(name: str) -> tuple[str, int]:
        component, _, variable = name.partition(".")
        if component not in binaries:
            raise BuildError(f"{name!r}: no component {component!r}")
        return component, binaries[component].vr(variable)

    lines = [f"fmu {n} {b.version} {b.load_path} {b.token} {b.resource}" for n, b in binaries.items()]
    for component, values in parameters.items():
        for variable, value in values.items():
            v = binaries[component].variables[variable]
            if v.kind == "string":
                raise BuildError(f"{component}.{variable}: the harness sets no String parameters")
            try:
                parsed = parse_value(value, _TYPE_NAME[v.kind], f"{component}.{variable}", items=v.item_values())
            except InputError as exc:
                raise BuildError(str(exc)) from None
            text = repr(float(parsed)) if v.kind == "real" else str(int(parsed))
            lines.append(f"param {component} {v.kind} {v.vr} {text}")
    for source, target in connections:
        (a, va), (b, vb) = split(source), split(target)
        lines.append(f"connect {a} {va} {b} {vb}")
    for name, amplitude, frequency in sines:
        c, vr = split(name)
        lines.append(f"sine {c} {vr} {amplitude!r} {frequency!r}")
    for name in outputs:
        c, vr = split(name)
        lines.append(f"output {c} {vr}")
    lines.append(f"run {step!r} {n_steps} {clock} {start_time!r}")
    if states_every:
        lines.append(f"states {states_every}")
    if finish_reset:
        lines.append("finish reset")
    if progress_every:
        lines.append(f"progress {progress_every}")
    if record_every:
        lines.append(f"record {record_every}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class ToolRun:
    returncode: int
    report: dict[str, Any]
    stdout: str
    stderr: str


def run_harness(exe: Path, config: str, prefix: Sequence[str] = (), timeout: float | None = None,
                env: Mapping[str, str] | None = None, runner: Runner | None = None) -> ToolRun:
    """Run the harness on ``config`` (text), under ``prefix`` (e.g. valgrind and its options), or
    for another platform through ``runner``."""
    with tempfile.TemporaryDirectory(prefix="harness_") as tmp:
        path = Path(tmp) / "system.cfg"
        path.write_text(config)
        if runner is not None:
            result = runner.run([str(exe), runner.path(path)], timeout=timeout)
        else:
            result = subprocess.run([*prefix, str(exe), str(path)], capture_output=True, text=True, timeout=timeout,
                                    env=dict(env) if env is not None else None)
    return ToolRun(result.returncode, _kv(result.stdout), result.stdout, result.stderr)


def samples(run: ToolRun) -> np.ndarray:
    """The outputs a harness run recorded (``record_every``): one row per sample, the step count
    first, then the outputs in the configuration's order."""
    rows = [line.split()[1:] for line in run.stdout.splitlines() if line.startswith("sample ")]
    if not rows:
        raise BuildError(f"the harness recorded no samples (exit {run.returncode}): {run.stderr[-2000:]}")
    return np.array(rows, dtype=float)


def host_clock_runs(exe: Path, binary: FmuBinary, component: str, n_steps: int, record_every: int,
                    step: float = 1e-3) -> dict[str, np.ndarray]:
    """One FMU alone in the harness, once with a host clock that multiplies (t = k h) and once with
    one that adds up (t += h), the same sine inputs (:func:`sine_inputs`, from the step count):
    ``{"multiply": samples, "accumulate": samples, "outputs": names}``, the samples as
    :func:`samples` gives them (every Real output, every ``record_every`` steps)."""
    outputs = [n for n, v in binary.variables.items() if v.causality == "output" and v.kind == "real"]
    out: dict[str, np.ndarray] = {"outputs": np.array(outputs)}
    for clock in ("multiply", "accumulate"):
        config = harness_config({component: binary}, {}, [], sine_inputs(component, binary),
                                [f"{component}.{n}" for n in outputs], step, n_steps, clock=clock,
                                record_every=record_every)
        run = run_harness(exe, config, timeout=600)
        if run.returncode != 0:
            raise BuildError(f"{component} with the {clock} clock: {run.stderr[-2000:]}")
        out[clock] = samples(run)
    return out


def fuzz_variables(binary: FmuBinary) -> str:
    """The fuzzer's variable list: "VR KIND CAUSALITY COUNT LOW HIGH" per line (kind and causality
    by their first letter; LOW HIGH: the range of an Integer or Enumeration (of an Enumeration its
    items), 0 0 for the other kinds)."""
    lines = []
    for v in binary.variables.values():
        low, high = 0, 0
        if v.kind in ("int", "enum"):
            low = int(v.min) if v.min is not None else -2**31
            high = int(v.max) if v.max is not None else 2**31 - 1
        lines.append(f"{v.vr} {v.kind[0]} {v.causality[0]} {v.count} {low} {high}\n")
    return "".join(lines)


def run_fuzzer(exe: Path, binary: FmuBinary, seed: int, n: int, first: int = 0, timeout: float | None = None,
               env: Mapping[str, str] | None = None, prefix: Sequence[str] = ()) -> ToolRun:
    """Run ``n`` fuzz sequences (``first`` ... ``first + n - 1``) of ``seed`` on one FMU (under
    ``prefix``, such as valgrind and its options)."""
    with tempfile.TemporaryDirectory(prefix="fuzz_") as tmp:
        path = Path(tmp) / "variables.txt"
        path.write_text(fuzz_variables(binary))
        result = subprocess.run([*prefix, str(exe), str(binary.library), str(binary.version), binary.token,
                                 binary.resource,
                                 str(path), str(seed), str(n), str(first), str(binary.n_states),
                                 str(binary.n_indicators)], capture_output=True, text=True,
                                timeout=timeout, env=dict(env) if env is not None else None)
    return ToolRun(result.returncode, _kv(result.stdout), result.stdout, result.stderr)


def valgrind() -> str:
    """The valgrind executable; BuildError saying how to install it when missing."""
    path = shutil.which("valgrind")
    if not path:
        raise BuildError("valgrind is not installed: `make tools` installs it (Debian: apt-get install valgrind)")
    return path


#: memcheck that fails (exit 99) on any error and on any definite, indirect or possible leak.
VALGRIND_MEMCHECK = ("--tool=memcheck", "--leak-check=full", "--show-leak-kinds=definite,indirect,possible",
                     "--errors-for-leak-kinds=definite,indirect,possible", "--error-exitcode=99",
                     "--track-origins=yes")


def hex_double(x: float) -> str:
    """``x`` as the 16 hex digits of its IEEE bits, the way fmu_abuse.c reads doubles."""
    return struct.pack("<d", x)[::-1].hex()


def run_abuse(exe: Path, binary: FmuBinary, cases: str, runner: Runner | None = None,
              timeout: float | None = None) -> ToolRun:
    """Run the abuse checks ``cases`` (the text of fmu_abuse.c's CASES file; file paths in it as
    the tool sees them) on one FMU, natively or through ``runner``."""
    runner = runner or Runner(native_platform())
    with tempfile.TemporaryDirectory(prefix="abuse_") as tmp:
        path = Path(tmp) / "cases.txt"
        path.write_text(cases)
        result = runner.run([str(exe), binary.load_path, str(binary.version), binary.token, binary.resource,
                             runner.path(path)], timeout=timeout)
    return ToolRun(result.returncode, _kv(result.stdout), result.stdout, result.stderr)
