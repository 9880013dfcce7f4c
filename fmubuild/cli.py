"""``python build_fmu.py --out DIR``: build every FMU of the project in FMI 2.0 and 3.0."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fmubuild.build import build_model
from fmubuild.compiler import BuildError
from fmubuild.model_description import variables_markdown
from fmubuild.variables import VariableTableError, load_model_table

BUILT_MODELS = ("BoomPlant",)


def write_docs(folder: Path) -> list[Path]:
    """Write docs/<Model>.md for every model from its variable table."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for model in BUILT_MODELS:
        path = folder / f"{model}.md"
        path.write_text(variables_markdown(load_model_table(model)), encoding="utf-8")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="build_fmu.py", description=__doc__)
    parser.add_argument("--out", type=Path, help="output folder; receives fmi2/ and fmi3/")
    parser.add_argument("--model", action="append", choices=BUILT_MODELS,
                        help="build only this model (repeatable); default: all")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), action="append",
                        help="build only this FMI version (repeatable); default: both")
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
            for model in args.model or BUILT_MODELS:
                for version in versions:
                    start = time.perf_counter()
                    (path,) = build_model(model, args.out, (version,))
                    print(f"built {path}  ({time.perf_counter() - start:.1f} s)")
    except (BuildError, VariableTableError, FileNotFoundError) as exc:
        print(f"build_fmu.py: error: {exc}", file=sys.stderr)
        return 1
    return 0
