"""A long run of the master on the four-FMU closed loop, streamed to a CSV, with peak memory.

    python benchmarks/master_24h.py [--hours 24] [--fmi 2] [--output-interval 0.1] [--engine auto]

The closed loop (rough track, repeated; controller on) at a 1 ms step for ``--hours``, the two
tip displacements recorded every ``--output-interval`` seconds and streamed to a CSV in a
temporary folder (``--keep FILE`` keeps it). Prints the wall time, the real-time factor, the
rows written, the file size and the process's peak resident memory (``ru_maxrss``), so a
short and a long run can be compared: memory must not grow with the run's length (issue 10,
item 9; before the streaming results a 24 h run asked for 17.4 GiB).
A 24 h run takes about 86.4 million steps: about 6 minutes on the C engine here. An FMU that
fails on the way (the FMUs of main before issue 10, item 5, stop at 13.55 h on their time
drift) ends the run with its error, the time it took and the peak memory.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

from sprayboom.common.errors import FMUError, one_line
from sprayboom.cosim.master import ENGINES, RunStats, simulate_system
from sprayboom.fmubuild.build import build_all
from sprayboom.models.suspension import boom_suspension

STEP = 1e-3


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hours", type=float, default=24.0, help="simulated time [h]")
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the FMUs")
    parser.add_argument("--output-interval", type=float, default=0.1, help="recording interval [s]")
    parser.add_argument("--engine", choices=ENGINES, default="auto")
    parser.add_argument("--fmu-dir", type=Path, help="folder with fmi2/ and fmi3/ FMUs (default: build them)")
    parser.add_argument("--keep", type=Path, help="keep the result CSV here")
    args = parser.parse_args()
    seconds = round(args.hours * 3600 / STEP) * STEP
    with tempfile.TemporaryDirectory() as tmp:
        fmu_dir = args.fmu_dir or Path(tmp) / "fmus"
        if not args.fmu_dir:
            build_all(fmu_dir, (args.fmi,))
        system = boom_suspension(fmu_dir, args.fmi, controller_enabled=True, parameters={"Track.repeat": True})
        before = peak_rss_mib()
        output = Path(tmp) / "result.csv"
        stats = RunStats()
        start = time.perf_counter()
        try:
            result = simulate_system(system, seconds, STEP, outputs=["BoomPlant.tip_left", "BoomPlant.tip_right"],
                                     output_interval=args.output_interval, output=output, engine=args.engine,
                                     progress=True, stats=stats)
        except FMUError as exc:
            # the master's figures still count: how far it got, in what time and memory
            print(f"stopped after {time.perf_counter() - start:.1f} s wall by an FMU error: {one_line(exc)}")
            print(f"peak resident memory {peak_rss_mib():.1f} MiB (before the run {before:.1f} MiB)")
            raise SystemExit(1) from None
        wall = time.perf_counter() - start
        size_mib = output.stat().st_size / 2**20
        if args.keep:
            shutil.copy(output, args.keep)
    print(f"closed loop, FMI {args.fmi}, {args.hours:g} h at {STEP * 1e3:g} ms ({stats.steps} steps), "
          f"engine {stats.engine}, recorded every {args.output_interval:g} s")
    print(f"wall {wall:.1f} s (stepping {stats.stepping_s:.1f} s): {seconds / wall:.0f}x real time, "
          f"{stats.stepping_s / stats.steps * 1e6:.2f} us per step")
    print(f"rows {result.rows} x {len(result.columns)} columns, file {size_mib:.1f} MiB")
    print(f"peak resident memory {peak_rss_mib():.1f} MiB (before the run {before:.1f} MiB)")


if __name__ == "__main__":
    main()
