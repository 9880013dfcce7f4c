#!/usr/bin/env python3
"""Build the project's FMUs: ``python build_fmu.py --out DIR`` (see fmubuild.cli)."""

import sys

from fmubuild.cli import main

if __name__ == "__main__":
    sys.exit(main())
