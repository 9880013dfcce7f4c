"""``python build_fmu.py --out DIR`` (also ``sprayboom build``): build every FMU of the project in
FMI 2.0 and 3.0, with binaries for this machine and every platform whose cross compiler is
installed (or those ``--platforms`` names), and the system file DIR/fmi<version>/BoomSuspension.ssp
of each version."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sprayboom.common.errors import InputError, SprayboomError, one_line
from sprayboom.fmubuild.build import FMI_VERSIONS, build_inputs, design_file_models, model_inputs
from sprayboom.fmubuild.model_description import variables_markdown
from sprayboom.fmubuild.platforms import FMI2_MISSING, PLATFORMS, resolve_platforms
from sprayboom.fmubuild.variables import discover_models
from sprayboom.models.suspension import write_system_files


def write_docs(folder: Path) -> list[Path]:
    """Write docs/<Model>.md for every model from its variable table (with its default design file)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for model in discover_models():
        path = folder / f"{model}.md"
        path.write_text(variables_markdown(model_inputs(model).table), encoding="utf-8")
        paths.append(path)
    return paths


def add_arguments(parser: argparse.ArgumentParser) -> None:
    models = discover_models()
    parser.add_argument("--out", type=Path, help="output folder; receives fmi2/ and fmi3/")
    parser.add_argument("--model", action="append", choices=models,
                        help="build only this model (repeatable); default: all")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, action="append",
                        help="build only this FMI version (repeatable); default: both")
    parser.add_argument("--controller", type=Path,
                        help="design file (JSON) for the models that take one (BoomController); default: the "
                             "committed design")
    parser.add_argument("--docs", type=Path, help="also write the variable reference (Markdown) to this folder")
    parser.add_argument("--platforms", type=lambda text: [p.strip() for p in text.split(",") if p.strip()],
                        metavar="P1,P2", help=f"the binaries to build, of {', '.join(PLATFORMS)}; default: this "
                                              "machine's and every other whose compiler is installed")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    if not args.out and not args.docs:
        parser.error("give --out DIR (and/or --docs DIR)")
    if args.docs:
        for path in write_docs(args.docs):
            print(f"wrote {path}")
    if args.out:
        versions = tuple(args.fmi_version or FMI_VERSIONS)
        models = args.model or list(discover_models())
        takes_design = design_file_models()
        if args.controller and not set(models) & set(takes_design):
            raise InputError(f"--controller {args.controller}: none of the models built ({', '.join(models)}) "
                             f"takes a design file (those that do: {', '.join(takes_design)})")
        # every table and design file is read (and checked) before anything is compiled
        inputs = [model_inputs(m, args.controller if m in takes_design else None) for m in models]
        platforms, skipped = resolve_platforms(args.platforms)
        print(f"platforms: {', '.join(p.name for p in platforms)}")
        for name, reason in skipped.items():
            print(f"skipped {name}: {reason}")
        for p in platforms:
            if 2 in versions and p.binary_dir(2) is None:
                print(f"{p.name}: in the FMI 3 FMUs only ({FMI2_MISSING})")
        for model_input in inputs:
            if model_input.design is not None:
                design = model_input.design
                print(f"{model_input.table.name}: design {model_input.design_file}"
                      f"{'' if args.controller else ' (the committed default)'}: {design.n_states} states, "
                      f"Ts = {design.Ts:g} s; {design.provenance.get('summary', '')}")
            start = time.perf_counter()
            paths = build_inputs(model_input, args.out, versions, platforms)
            print(f"built {', '.join(str(p) for p in paths)}  ({time.perf_counter() - start:.1f} s)")
        if set(models) == set(discover_models()):
            for path in write_system_files(args.out, versions):
                print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="build_fmu.py", description=__doc__)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args, parser)
    except SprayboomError as exc:
        print(f"build_fmu.py: error: {one_line(exc)}", file=sys.stderr)
        return 1
