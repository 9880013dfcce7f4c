"""Assemble FMUs: generated variable layer + shared FMI layer + model file, compiled and zipped.

The builder knows no model by name. A model is a folder ``fmu_src/<Model>/`` with its
``variables.toml``, its C files, and what its table's ``[model]`` section declares: resources
(``resources/``) and a design file (:mod:`sprayboom.fmubuild.design_file`). An FMU built here holds its
binaries for each platform built (:mod:`sprayboom.fmubuild.platforms`; by default this machine's only, the
command line adds every platform whose compiler is installed), modelDescription.xml, its complete C sources (``sources/``, flat, with
``buildDescription.xml`` for FMI 3) so that any importer can rebuild it, the model's resources,
an HTML page of its variables and the project's licence (:mod:`sprayboom.fmubuild.legal`).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from sprayboom.common.errors import BuildError
from sprayboom.common.provenance import sprayboom_version
from sprayboom.fmubuild.codegen import generate_header, generate_source
from sprayboom.fmubuild.compiler import compile_objects, link_shared_library
from sprayboom.fmubuild.design_file import DesignFile, read_design_file
from sprayboom.fmubuild.legal import LICENSE_IN_FMU, project_license
from sprayboom.fmubuild.model_description import (build_description, fmi2_model_description, fmi3_model_description,
                                                  variables_html)
from sprayboom.fmubuild.platforms import Platform, native_platform, platforms_of_version
from sprayboom.fmubuild.variables import ModelTable, discover_models, fmu_src_dir, model_header, parse_model_table, table_path

COMMON_FILES = ("fmu_core.c", "fmu_values.c", "fmu_state.c", "fmu_me.c", "fmu_core.h", "fmu_internal.h", "fmu_variables.h")
API_FILE = {2: "fmi2_api.c", 3: "fmi3_api.c"}
FMI_VERSIONS = (2, 3)
_TOKEN_NAMESPACE = uuid.UUID("6f6d8a52-3c1e-4c0e-9d55-5b1f0c2a9e10")


@dataclass(frozen=True)
class ModelInputs:
    """Everything one model's FMUs are built from."""

    table: ModelTable
    resources: Mapping[str, bytes]
    design_file: Path | None = None  # the design file the table's sizes and starts came from
    design: DesignFile | None = None  # its content


def model_inputs(model: str, design_file: str | Path | None = None) -> ModelInputs:
    """The table and resources of ``fmu_src/<model>/``.

    Parameters
    ----------
    model : a folder name of ``fmu_src/`` (:func:`sprayboom.fmubuild.variables.discover_models`)
    design_file : for a model whose table declares a design file: another one to use instead of
        its default (e.g. the pipeline's new controller); refused for other models
    """
    path = table_path(model)
    if not path.is_file():
        raise BuildError(f"no model {model!r}: {path} does not exist (models: {', '.join(discover_models())})")
    text = path.read_text(encoding="utf-8")
    header = model_header(text, path)
    sizes, starts, used, design = {}, {}, None, None
    if design_file is not None and "design_file" not in header:
        raise BuildError(f"{model} takes no design file ({path} declares none)")
    if "design_file" in header:
        used = Path(design_file) if design_file is not None else path.parent / header["design_file"]
        design = read_design_file(used)
        sizes, starts = design.table_inputs()
    table = parse_model_table(text, path, sizes, starts)
    resources = {}
    for name in table.resources:
        file = path.parent / "resources" / name
        if not file.is_file():
            raise BuildError(f"{path}: resource {name!r} declared, but {file} does not exist")
        resources[name] = file.read_bytes()
    return ModelInputs(table, resources, used, design)


def _model_sources(model: str) -> dict[str, bytes]:
    """The model's own C files (model.c, model.h, ...), by file name."""
    folder = fmu_src_dir() / model
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.suffix in (".c", ".h")}


def instantiation_token(table: ModelTable, sources: Mapping[str, bytes]) -> str:
    """A GUID that changes whenever the variables or any source changes (same inputs, same token)."""
    digest = hashlib.sha256()
    for v in table.variables:
        digest.update(repr(v).encode())
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name])
    return "{" + str(uuid.uuid5(_TOKEN_NAMESPACE, table.name + digest.hexdigest())) + "}"


def source_tree(table: ModelTable) -> tuple[dict[str, bytes], str]:
    """All C sources of the model's FMU (both API files included) and its token."""
    common = fmu_src_dir() / "common"
    files = {name: (common / name).read_bytes() for name in (*COMMON_FILES, *API_FILE.values())}
    files.update(_model_sources(table.name))
    token = instantiation_token(table, files)
    files["model_variables.h"] = generate_header(table, token).encode()
    files["model_variables.c"] = generate_source(table).encode()
    return files, token


def _package(inputs: ModelInputs, fmi_version: int, files: Mapping[str, bytes], token: str,
             libraries: Mapping[str, Path], fmu_path: Path) -> None:
    """Zip one FMU (written to a .part file first, so a failure leaves no half-written FMU);
    ``libraries``: path in the FMU -> the built library."""
    table = inputs.table
    other_api = API_FILE[5 - fmi_version]
    sources = {n: d for n, d in files.items() if n != other_api}
    c_files = sorted(n for n in sources if n.endswith(".c"))
    if fmi_version == 2:
        xml = fmi2_model_description(table, token, c_files, sprayboom_version())
    else:
        xml = fmi3_model_description(table, token, sprayboom_version())
        sources["buildDescription.xml"] = build_description(table, c_files).encode()
    doc = variables_html(table).encode()
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    partial = fmu_path.with_suffix(".fmu.part")
    try:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            for name, library in sorted(libraries.items()):
                z.write(library, name)
            for name in sorted(sources):
                z.writestr(f"sources/{name}", sources[name])
            for name, data in sorted(inputs.resources.items()):
                z.writestr(f"resources/{name}", data)
            z.writestr("documentation/index.html", doc)
            z.writestr(LICENSE_IN_FMU, project_license().text)
            if fmi_version == 2:
                z.writestr("documentation/_main.html", doc)
        partial.replace(fmu_path)
    finally:
        partial.unlink(missing_ok=True)


def build_model(model: str, out_dir: str | Path, fmi_versions: Sequence[int] = FMI_VERSIONS,
                design_file: str | Path | None = None, platforms: Sequence[Platform] | None = None) -> list[Path]:
    """Build ``out_dir/fmi<version>/<Model>.fmu`` for each version; returns the paths.

    Parameters
    ----------
    model : a folder name of ``fmu_src/``
    out_dir : folder that receives ``fmi2/`` and ``fmi3/``
    fmi_versions : 2, 3 or both
    design_file : see :func:`model_inputs`
    platforms : the binaries to build (:func:`sprayboom.fmubuild.platforms.resolve_platforms`); default:
        this machine's only. FMI 2 FMUs leave out those it has no name for (aarch64-linux).
    """
    return build_inputs(model_inputs(model, design_file), out_dir, fmi_versions, platforms)


def build_inputs(inputs: ModelInputs, out_dir: str | Path, fmi_versions: Sequence[int] = FMI_VERSIONS,
                 platforms: Sequence[Platform] | None = None) -> list[Path]:
    """:func:`build_model` from inputs already read. Per platform, the shared layer, the model and
    its generated variable layer are compiled once; each FMI version adds its API file and is
    linked on its own."""
    for v in fmi_versions:
        if v not in API_FILE:
            raise ValueError(f"fmi_version must be 2 or 3, not {v!r}")
    targets = list(platforms) if platforms is not None else [native_platform()]
    for v in fmi_versions:
        if not platforms_of_version(targets, v):
            raise BuildError(f"FMI {v}: none of the platforms {', '.join(t.name for t in targets)} has an FMI {v} "
                             f"binaries folder")
    model = inputs.table.name
    files, token = source_tree(inputs.table)
    paths = []
    with tempfile.TemporaryDirectory(prefix=f"build_{model}_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, data in files.items():
            (src / name).write_bytes(data)
        shared = sorted(n for n in files if n.endswith(".c") and n not in API_FILE.values())
        libraries: dict[int, dict[str, Path]] = {v: {} for v in fmi_versions}

        def build_for(target: Platform) -> None:
            versions = [v for v in fmi_versions if target.binary_dir(v) is not None]
            if not versions:
                return
            objects = compile_objects(src, shared + [API_FILE[v] for v in versions], Path(tmp) / "obj" / target.name,
                                      target)
            for v in versions:
                library = Path(tmp) / f"fmi{v}" / target.name / f"{model}{target.suffix}"
                link_shared_library([objects[n] for n in shared] + [objects[API_FILE[v]]], library, target)
                libraries[v][target.binary_path(v, model)] = library

        # the platforms' compilers run side by side (each compiles its files one after another)
        with ThreadPoolExecutor(max_workers=min(len(targets), os.cpu_count() or 1)) as pool:
            for done in [pool.submit(build_for, t) for t in targets]:
                done.result()
        for v in fmi_versions:
            path = Path(out_dir) / f"fmi{v}" / f"{model}.fmu"
            _package(inputs, v, files, token, libraries[v], path)
            paths.append(path)
    return paths


def build_all(out_dir: str | Path, fmi_versions: Sequence[int] = FMI_VERSIONS,
              design_files: Mapping[str, str | Path] | None = None,
              models: Sequence[str] | None = None, platforms: Sequence[Platform] | None = None) -> list[Path]:
    """Build every model of ``fmu_src/`` (or ``models``); ``design_files`` maps a model to the
    design file it is built with instead of its default; ``platforms`` as in :func:`build_model`."""
    design_files = dict(design_files or {})
    chosen = list(models) if models is not None else list(discover_models())
    unknown = set(design_files) - set(chosen)
    if unknown:
        raise BuildError(f"design file given for {sorted(unknown)}, which is not built")
    return [p for m in chosen for p in build_model(m, out_dir, fmi_versions, design_files.get(m), platforms)]


def design_file_models() -> tuple[str, ...]:
    """The models whose tables declare a design file (built again once a design exists)."""
    return tuple(m for m in discover_models() if "design_file" in model_header(
        table_path(m).read_text(encoding="utf-8"), table_path(m)))
