"""Assemble FMUs: generated variable layer + shared FMI layer + model file, compiled and zipped.

An FMU built here holds its Linux binary, modelDescription.xml, its complete C sources
(``sources/``, flat, with ``buildDescription.xml`` for FMI 3) so that any importer can rebuild it,
the model's resources and an HTML page of its variables.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Mapping

from fmubuild.codegen import generate_header, generate_source
from fmubuild.compiler import compile_shared_library
from fmubuild.controller_design import controller_table_inputs, default_design_path, read_design
from fmubuild.model_description import (build_description, fmi2_model_description, fmi3_model_description,
                                        variables_html)
from fmubuild.variables import MODELS, ModelTable, fmu_src_dir, load_model_table

COMMON_FILES = ("fmu_core.c", "fmu_core.h", "fmu_variables.h")
API_FILE = {2: "fmi2_api.c", 3: "fmi3_api.c"}
PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}
_TOKEN_NAMESPACE = uuid.UUID("6f6d8a52-3c1e-4c0e-9d55-5b1f0c2a9e10")


def package_version() -> str:
    try:
        return importlib.metadata.version("sprayboom")
    except importlib.metadata.PackageNotFoundError:
        return "0.0.0+source"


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


def build_fmu(table: ModelTable, fmi_version: int, out_dir: Path,
              resources: Mapping[str, bytes] | None = None) -> Path:
    """Build ``out_dir/fmi<version>/<Model>.fmu`` and return its path.

    Parameters
    ----------
    table : the model's variable table (see :func:`fmubuild.variables.load_model_table`)
    fmi_version : 2 or 3
    out_dir : folder that receives ``fmi2/`` and ``fmi3/``
    resources : files placed in the FMU's ``resources/`` folder, by name
    """
    if fmi_version not in API_FILE:
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    files, token = source_tree(table)
    other_api = API_FILE[5 - fmi_version]
    files.pop(other_api)
    c_files = sorted(n for n in files if n.endswith(".c"))
    fmu_path = Path(out_dir) / f"fmi{fmi_version}" / f"{table.name}.fmu"
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"build_{table.name}_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, data in files.items():
            (src / name).write_bytes(data)
        library = Path(tmp) / f"{table.name}.so"
        compile_shared_library(src, c_files, library)
        if fmi_version == 2:
            xml = fmi2_model_description(table, token, c_files, package_version())
        else:
            xml = fmi3_model_description(table, token, package_version())
            files["buildDescription.xml"] = build_description(table, c_files).encode()
        doc = variables_html(table).encode()
        partial = fmu_path.with_suffix(".fmu.part")  # never leave a half-written FMU behind
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.write(library, f"binaries/{PLATFORM_DIR[fmi_version]}/{table.name}.so")
            for name in sorted(files):
                z.writestr(f"sources/{name}", files[name])
            for name, data in sorted((resources or {}).items()):
                z.writestr(f"resources/{name}", data)
            z.writestr("documentation/index.html", doc)
            if fmi_version == 2:
                z.writestr("documentation/_main.html", doc)
        partial.replace(fmu_path)
    return fmu_path


def track_resources() -> dict[str, bytes]:
    """The built-in profiles of the Track FMU, generated by cosim.tracks (ISO 8608, fixed seeds)."""
    from cosim.tracks import BUILTIN_TRACKS, generate_track, profile_csv_text

    names = {1: "track_smooth.csv", 2: "track_rough.csv"}
    return {names[k]: profile_csv_text(generate_track(spec)).encode() for k, spec in BUILTIN_TRACKS.items()}


def model_inputs(model: str, controller_design: Path | None = None) -> tuple[ModelTable, dict[str, bytes]]:
    """The table and resources of one model; BoomController takes its matrices from a design file."""
    if model == "BoomController":
        design = read_design(controller_design or default_design_path())
        sizes, starts = controller_table_inputs(design)
        return load_model_table(model, sizes, starts), {}
    if model == "Track":
        return load_model_table(model), track_resources()
    return load_model_table(model), {}


def build_model(model: str, out_dir: Path, fmi_versions=(2, 3), controller_design: Path | None = None) -> list[Path]:
    """Build one model from its table in ``fmu_src/`` for the given FMI versions."""
    table, resources = model_inputs(model, controller_design)
    return [build_fmu(table, v, out_dir, resources) for v in fmi_versions]


def build_fixed_models(out_dir: Path, fmi_versions=(2, 3)) -> list[Path]:
    """Every model but BoomController, whose matrices come from a design built later."""
    return [path for model in MODELS if model != "BoomController"
            for path in build_model(model, out_dir, fmi_versions)]
