"""The FMI Cross-Check export: our eight FMUs in the fmi-cross-check repository layout, each with
its reference result, and our master importing them back.

:func:`export_cross_check` writes, for every model and FMI version,
``OUT/fmus/<2.0|3.0>/cs/linux64/sprayboom/<version>/<Model>/`` holding

* ``<Model>.fmu``;
* ``<Model>_in.csv`` (models with inputs): the signals the model's inputs see in the closed loop
  (rough track, controller on, every FMU at its start values), sampled every
  :data:`OUTPUT_INTERVAL_S`;
* ``<Model>_ref.csv``: the reference, our master's run of the FMU alone on those inputs (linearly
  interpolated to each communication point, as the rules ask) at :data:`STEP_S`, recorded every
  :data:`OUTPUT_INTERVAL_S`; at most 10 outputs (:data:`REFERENCE_OUTPUTS`, the rules' advice);
* ``<Model>_ref.opt``: StartTime, StopTime, StepSize, RelTol (required by the rules; the FMUs
  integrate with their own fixed step and do not use it) and OutputIntervalLength;
* ``ReadMe.md``: what the model is, how the reference was made, how to reproduce it.

The CSVs follow the rules: a header of quoted names (the modelDescription's), time first, C
number literals, below 1 MB. The platform folder is ``linux64`` for both versions (the rules'
name; FMI 3 calls the binary folder inside the FMU ``x86_64-linux``).

:func:`validate_export` runs fmpy's validator of vendor repositories on the layout (files, model
descriptions and CSVs; it simulates nothing; it checks FMI 1.0 and 2.0 folders only, so the 3.0
folders are given to its per-FMU check directly), and
:func:`simulate_from_inputs` is the import: our master runs a folder's FMU from its
``_in.csv`` with the ``_ref.opt`` settings, for fmpy's ``validate_result``
(:func:`check_against_reference`).
"""

from __future__ import annotations

import tempfile
import textwrap
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from sprayboom.common.errors import InputError
from sprayboom.common.provenance import sprayboom_version
from sprayboom.cosim.inputs import read_input_csv
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.results import write_result_csv
from sprayboom.cosim.system import ComponentSpec, System
from sprayboom.cosim.variables import describe_fmu
from sprayboom.fmubuild.build import build_all
from sprayboom.models.suspension import COMPONENTS, CONNECTIONS, boom_suspension

TOOL_NAME = "sprayboom"
PLATFORM = "linux64"
FMI_VERSIONS = (2, 3)
START_TIME_S = 0.0
#: 10 s: the rough track's lap is 25 s at 5 km/h; 10 s shows the tractor's and the boom's
#: transients and stays below the rules' 1 MB per CSV at a 10 ms sampling.
STOP_TIME_S = 10.0
STEP_S = 1e-3  # the FMUs' default communication step (and the controller's Ts)
OUTPUT_INTERVAL_S = 0.01
REL_TOL = 1e-4
#: Outputs in the reference (all of a model's outputs where it has at most 10).
REFERENCE_OUTPUTS = {
    "BoomPlant": ("a_left", "a_right", "tip_left", "tip_right", "rod_left", "rod_right", "x_frame", "psi_frame",
                  "pA_left", "pA_right"),
}
MAX_CSV_BYTES = 1_000_000  # the rules' limit for a CSV file


@dataclass(frozen=True)
class ExportedModel:
    """One folder of the export."""

    model: str
    fmi_version: int
    folder: Path

    @property
    def fmu(self) -> Path:
        return self.folder / f"{self.model}.fmu"

    @property
    def reference(self) -> Path:
        return self.folder / f"{self.model}_ref.csv"

    @property
    def inputs(self) -> Path:
        return self.folder / f"{self.model}_in.csv"

    @property
    def options(self) -> Path:
        return self.folder / f"{self.model}_ref.opt"


def model_folder(out_dir: str | Path, model: str, fmi_version: int) -> Path:
    """``out_dir/fmus/<v>.0/cs/linux64/sprayboom/<package version>/<model>``."""
    return (Path(out_dir) / "fmus" / f"{fmi_version}.0" / "cs" / PLATFORM / TOOL_NAME / sprayboom_version()
            / model)


def _outputs(fmu: Path, model: str) -> list[str]:
    wanted = REFERENCE_OUTPUTS.get(model)
    names = [n for n, v in describe_fmu(fmu).variables.items() if v.causality == "output" and v.is_real]
    return list(wanted) if wanted else names[:10]


def _plain(result: np.ndarray, prefix: str) -> np.ndarray:
    """A result with ``prefix.name`` columns renamed to ``name`` (the cross-check CSVs' names)."""
    names = [n.removeprefix(prefix + ".") for n in result.dtype.names]
    out = np.empty(result.shape, dtype=[(n, float) for n in names])
    for old, new in zip(result.dtype.names, names):
        out[new] = result[old]
    return out


def _loop_signals(fmu_dir: Path, fmi_version: int) -> np.ndarray:
    """The closed loop's connected outputs every OUTPUT_INTERVAL_S, every FMU at its start values
    (what an importer that sets no parameter runs): rough track, 5 km/h, controller on."""
    loop = boom_suspension(fmu_dir, fmi_version)
    at_start = System(loop.name, tuple(ComponentSpec(c.name, c.fmu) for c in loop.components), loop.connections)
    sources = list(dict.fromkeys(c.source for c in CONNECTIONS))
    return simulate_system(at_start, STOP_TIME_S, STEP_S, start_time=START_TIME_S, outputs=sources,
                           output_interval=OUTPUT_INTERVAL_S, progress=False)


def _readme(model: str, fmi_version: int, fmu: Path, input_names: Sequence[str], output_names: Sequence[str]) -> str:
    md = describe_fmu(fmu).model_description
    sources = sorted({c.source_component for c in CONNECTIONS if c.target_component == model})
    inputs = (f"`{model}_in.csv` holds its inputs ({', '.join(input_names)}) as they are in the closed loop "
              f"Track -> Tractor -> BoomPlant <-> BoomController (outputs of {', '.join(sources)}), rough track, "
              "5 km/h, controller on, every FMU at its start values, sampled every "
              f"{OUTPUT_INTERVAL_S:g} s; apply them with linear interpolation." if input_names else
              "The model has no inputs: the reference is its run at its start values.")
    return textwrap.dedent(f"""\
        # {model} (FMI {fmi_version}.0, co-simulation, linux64)

        Exported by {TOOL_NAME} {sprayboom_version()}: {md.description}

        {inputs}

        `{model}_ref.csv` is the reference: the FMU alone, simulated by {TOOL_NAME}'s co-simulation master
        (fmpy-based, fixed communication step {STEP_S:g} s, inputs interpolated linearly to each communication
        point and held over the step) from {START_TIME_S:g} s to {STOP_TIME_S:g} s, recorded every
        {OUTPUT_INTERVAL_S:g} s: {', '.join(output_names)}. Units are SI (the modelDescription's).

        `{model}_ref.opt` gives the settings. RelTol is required by the cross-check rules only: the FMU
        integrates with its own fixed internal step inside each doStep. At StepSize an importer reproduces the
        reference to rounding. Step at StepSize: a coarser step (fmpy's cross-check driver picks 16 ms for
        10 s) holds the inputs over several of BoomController's 1 ms samples, so BoomController, and
        BoomPlant driven by its output, then leave the rules' band; Track and Tractor stay within it.

        The FMU passes fmpy's validation and fmu-manipulation-toolbox's checker; it ships its C sources
        (sources/) so that it can be rebuilt on another platform. Licence: {md.license or 'see the FMU'}.
        {md.copyright or ''}

        Reproduce: `sprayboom cross-check --out DIR`.
        """)


def export_cross_check(out_dir: str | Path, fmu_dir: str | Path | None = None) -> list[ExportedModel]:
    """Write the cross-check layout (module docstring) for every model and FMI version.

    Parameters
    ----------
    out_dir : the repository root to write ``fmus/`` into (created if needed)
    fmu_dir : a folder holding ``fmi2/`` and ``fmi3/`` FMUs of every model (default: build them
        in a temporary folder)

    Returns
    -------
    the folders written, by model and version
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir} is a file, not a folder")
    exported = []
    with (tempfile.TemporaryDirectory(prefix="cross_check_") if fmu_dir is None else nullcontext(fmu_dir)) as where:
        fmu_dir = Path(where)
        if not (fmu_dir / "fmi2").is_dir():
            build_all(fmu_dir)
        for version in FMI_VERSIONS:
            signals = _loop_signals(fmu_dir, version)
            for model in COMPONENTS:
                fmu = fmu_dir / f"fmi{version}" / f"{model}.fmu"
                folder = model_folder(out_dir, model, version)
                folder.mkdir(parents=True, exist_ok=True)
                entry = ExportedModel(model, version, folder)
                entry.fmu.write_bytes(fmu.read_bytes())
                feeds = [(c.target_variable, c.source) for c in CONNECTIONS if c.target_component == model]
                table = None
                if feeds:
                    table = np.empty(signals.shape, dtype=[("time", float)] + [(v, float) for v, _ in feeds])
                    table["time"] = signals["time"]
                    for variable, source in feeds:
                        table[variable] = signals[source]
                    write_result_csv(entry.inputs, table)
                outputs = _outputs(entry.fmu, model)
                alone = System(model, (ComponentSpec(model, entry.fmu),), ())
                inputs = None if table is None else {
                    "time": table["time"], **{f"{model}.{v}": table[v] for v, _ in feeds}}
                result = simulate_system(alone, STOP_TIME_S, STEP_S, start_time=START_TIME_S, inputs=inputs,
                                         outputs=[f"{model}.{n}" for n in outputs],
                                         output_interval=OUTPUT_INTERVAL_S, progress=False)
                write_result_csv(entry.reference, _plain(result, model))
                entry.options.write_text(
                    f"StartTime, {START_TIME_S!r}\nStopTime, {STOP_TIME_S!r}\nStepSize, {STEP_S!r}\n"
                    f"RelTol, {REL_TOL!r}\nOutputIntervalLength, {OUTPUT_INTERVAL_S!r}\n", encoding="utf-8")
                (folder / "ReadMe.md").write_text(
                    _readme(model, version, entry.fmu, [v for v, _ in feeds], outputs), encoding="utf-8")
                for path in folder.glob("*.csv"):
                    if path.stat().st_size > MAX_CSV_BYTES:
                        raise InputError(f"{path} is {path.stat().st_size} bytes, more than the rules' 1 MB")
                exported.append(entry)
    return exported


def validate_export(out_dir: str | Path) -> tuple[int, list[str]]:
    """fmpy's check of a vendor repository: (FMUs found, problems). fmpy's ``validate_repo``
    checks the 1.0 and 2.0 folders; the 3.0 folders get its per-FMU check (``validate_test_fmu``)."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu

    count, _, problems = validate_repo(str(out_dir))
    for folder in sorted((Path(out_dir) / "fmus" / "3.0").glob("*/*/*/*/*")):
        if folder.is_dir():
            problems += validate_test_fmu(str(folder))
    return count, problems


def simulate_from_inputs(folder: str | Path, step_size: float | None = None) -> np.ndarray:
    """Import a cross-check folder: our master runs its FMU from ``_in.csv`` with the
    ``_ref.opt`` settings, recording the ``_ref.csv`` columns at every step.

    Returns
    -------
    a structured array with ``time`` and the reference's columns (the modelDescription's names)
    """
    from fmpy.util import read_ref_opt_file

    folder = Path(folder)
    model = folder.name
    fmu = folder / f"{model}.fmu"
    for path in (fmu, folder / f"{model}_ref.opt", folder / f"{model}_ref.csv"):
        if not path.is_file():
            raise InputError(f"{folder} is not a cross-check folder: {path.name} is missing")
    try:
        opts = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    except Exception as exc:  # fmpy raises plain exceptions for a bad options file
        raise InputError(f"{folder / (model + '_ref.opt')}: {exc}") from exc
    with open(folder / f"{model}_ref.csv", encoding="utf-8") as f:
        columns = [name.strip().strip('"') for name in f.readline().strip().split(",")][1:]
    inputs = None
    if (folder / f"{model}_in.csv").is_file():
        time, table = read_input_csv(folder / f"{model}_in.csv")
        inputs = {"time": time, **{f"{model}.{name}": values for name, values in table.items()}}
    result = simulate_system(System(model, (ComponentSpec(model, fmu),), ()), opts["StopTime"],
                             step_size or opts["StepSize"], start_time=opts["StartTime"], inputs=inputs,
                             outputs=[f"{model}.{n}" for n in columns], progress=False)
    return _plain(result, model)


def check_against_reference(folder: str | Path, result: np.ndarray) -> str | None:
    """fmpy's ``validate_result`` of the cross-check (the band test applied to importers'
    results): None when ``result`` matches the folder's ``_ref.csv``, else the problem."""
    from fmpy.cross_check import validate_result
    from fmpy.cross_check.validate_vendor_repo import read_csv
    from fmpy.util import read_ref_opt_file

    folder = Path(folder)
    model = folder.name
    opts = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    reference = read_csv(str(folder / f"{model}_ref.csv"))
    return validate_result(result=result, reference=reference, t_start=opts["StartTime"], t_stop=opts["StopTime"])
