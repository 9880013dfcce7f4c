"""``python build_fmu.py --out DIR``: build every FMU of the project in FMI 2.0 and 3.0, and the
system file DIR/fmi<version>/BoomSuspension.ssp of each version."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fmubuild.build import build_model
from fmubuild.compiler import BuildError
from fmubuild.controller_design import DesignError, default_design_path, read_design
from fmubuild.model_description import variables_markdown
from fmubuild.variables import MODELS, VariableTableError, load_model_table


def write_docs(folder: Path) -> list[Path]:
    """Write docs/<Model>.md for every model from its variable table (BoomController: the default design)."""
    from fmubuild.build import model_inputs

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for model in MODELS:
        table = model_inputs(model)[0] if model == "BoomController" else load_model_table(model)
        path = folder / f"{model}.md"
        path.write_text(variables_markdown(table), encoding="utf-8")
        paths.append(path)
    return paths


def write_system_files(out: Path, versions) -> list[Path]:
    """DIR/fmi<v>/BoomSuspension.ssp for the FMUs just built (rough track, controller on)."""
    from cosim.boom import boom_suspension
    from cosim.ssp import write_ssp

    return [write_ssp(boom_suspension(out, v), out / f"fmi{v}" / "BoomSuspension.ssp") for v in versions]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="build_fmu.py", description=__doc__)
    parser.add_argument("--out", type=Path, help="output folder; receives fmi2/ and fmi3/")
    parser.add_argument("--model", action="append", choices=MODELS,
                        help="build only this model (repeatable); default: all")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), action="append",
                        help="build only this FMI version (repeatable); default: both")
    parser.add_argument("--controller", type=Path,
                        help="controller design file (JSON) for BoomController; default: the committed design")
    parser.add_argument("--docs", type=Path, help="also write the variable reference (Markdown) to this folder")
    args = parser.parse_args(argv)
    if not args.out and not args.docs:
        parser.error("give --out DIR (and/or --docs DIR)")
    try:
        if args.docs:
            for path in write_docs(args.docs):
                print(f"wrote {path}")
        if args.out:
            versions = tuple(args.fmi_version or (2, 3))
            models = args.model or MODELS
            if "BoomController" in models:
                design_path = args.controller or default_design_path()
                design = read_design(design_path)
                print(f"BoomController: design {design_path}"
                      f"{'' if args.controller else ' (the committed default)'}: {design.n_states} states, "
                      f"Ts = {design.Ts:g} s; {design.provenance.get('summary', '')}")
            for model in models:
                start = time.perf_counter()
                paths = build_model(model, args.out, versions, args.controller)
                print(f"built {', '.join(str(p) for p in paths)}  ({time.perf_counter() - start:.1f} s)")
            if set(models) == set(MODELS):
                for path in write_system_files(args.out, versions):
                    print(f"wrote {path}")
    except (BuildError, VariableTableError, DesignError, FileNotFoundError) as exc:
        print(f"build_fmu.py: error: {exc}", file=sys.stderr)
        return 1
    return 0
