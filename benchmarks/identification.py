"""Wall time of the whole identification at the default settings (target: under 60 s here).

    python benchmarks/identification.py [--fmu BoomPlant.fmu]

Four excitations in common and differential mode (8 experiments of 18 periods of 20 s at
1 kHz, run in parallel processes), FRFs, decoupling, fits and the order tables.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from sprayboom.identification.identify import IdentificationSettings, identify
from sprayboom.reporting.identification import summary_table
from sprayboom.fmubuild.build import build_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=Path, help="BoomPlant.fmu (default: build one)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = args.fmu or build_model("BoomPlant", Path(tmp), (2,))[0]
        settings = IdentificationSettings()
        start = time.perf_counter()
        ident = identify(fmu, settings)
        wall = time.perf_counter() - start
    simulated = 8 * (settings.n_periods + settings.n_extra_periods) * settings.period_s
    print(summary_table(ident))
    print(f"identification at the default settings: {wall:.1f} s wall on {os.cpu_count()} cores "
          f"({simulated:.0f} s of plant time simulated; target < 60 s)")


if __name__ == "__main__":
    main()
