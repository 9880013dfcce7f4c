"""``sprayboom``: the command line.

    sprayboom run --out DIR        the main job (build the FMUs, then the pipeline stages)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sprayboom.main_job import run_main_job


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sprayboom", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="the main job: build, identify, design, validate, write results")
    run.add_argument("--out", type=Path, required=True, help="output folder")
    args = parser.parse_args(argv)
    if args.command == "run":
        summary = run_main_job(args.out)
        print(f"results in {args.out}: {', '.join(sorted(summary))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
