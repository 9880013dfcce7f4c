"""Wall time of the main job, ``sprayboom run``, at its default settings (target: at most 5 min on
this 2-core machine, with the 600 s gate (c) for both variants and the criterion's calibration).

    python benchmarks/main_job.py [--out DIR]

Runs the command as a user would (a fresh process, default settings: build, both
identifications, both designs through the three gates, every Monte Carlo of gate (c), the
validation runs) and prints the wall time of each stage from its log lines (one per stage when
piped), the number of Monte Carlos run, the total, the CPU time the job and its dask workers
used (a figure that other jobs on the machine change far less than the wall time), the load
average before and after, and the headline numbers of the summary.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="keep the results here (default: a temporary folder)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "run"
        load_before = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "sprayboom.cli", "run", "--out", str(out)],
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        load_after = os.getloadavg()[0]
        if proc.returncode:
            sys.exit(f"sprayboom run failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        summary = json.loads((out / "summary.json").read_text())
    print("| stage | wall [s] |\n|---|---:|")
    previous = 0.0
    for stage, seconds in re.findall(r"^\[([^\]]+)\] .*\(([\d.]+) s\)$", proc.stderr, re.MULTILINE):
        print(f"| {stage} | {float(seconds):.1f} |")
        previous += float(seconds)
    print(f"| other (start-up, summary) | {wall - previous:.1f} |")
    print(f"| **total** | **{wall:.1f}** |")
    shipped = summary["variants"][summary["shipped"]]
    rough = next(v for v in shipped["validation"] if v["track"] == "rough" and v["variant"] == "nominal")
    runs = {k: len(v["acceptance"]["monte_carlo"]) for k, v in summary["variants"].items()}
    samples = shipped["acceptance"]["monte_carlo"][-1]["samples"]
    early = sum(m["stopped_early"] for v in summary["variants"].values() for m in v["acceptance"]["monte_carlo"])
    print(f"\nsprayboom run at the default settings: {wall:.1f} s wall on {os.cpu_count()} cores (target <= 300 s), "
          f"{usage.ru_utime + usage.ru_stime:.0f} s CPU; load average {load_before:.2f} before, {load_after:.2f} "
          f"after; Monte Carlos of {samples} samples of {summary['settings']['monte_carlo']['duration_s']:g} s: "
          f"{', '.join(f'{n} ({k})' for k, n in runs.items())}, {early} controller-on runs stopped early; shipped "
          f"{summary['shipped']}, rough-track tip reduction {rough['reduction_both_tips']:.2f}")


if __name__ == "__main__":
    main()
