"""Real-time factor of the four-FMU closed loop at a 1 ms step in three masters, same SSP, same run.

    python benchmarks/cosim_rtf.py [--fmu-dir DIR] [--seconds 30]

Our master (Gauss-Seidel and Jacobi), libcosim through libcosimpy (its fixed-step algorithm),
and fmpy's SSP simulator (fmpy.ssp.simulation.simulate_ssp), each on BoomSuspension.ssp (FMI 2
variant: libcosim and fmpy's SSP simulator take FMI 2 only). Wall time includes loading and
initialising the FMUs. Target: ours at least 100x real time and faster than libcosim.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cosim.boom import boom_suspension
from cosim.master import simulate_system
from cosim.ssp import read_ssp, write_ssp
from fmubuild.build import build_model
from fmubuild.variables import MODELS

STEP = 1e-3


def ours(path: Path, seconds: float, scheme: str) -> float:
    system = read_ssp(path)
    start = time.perf_counter()
    simulate_system(system, seconds, STEP, scheme=scheme, outputs=["BoomPlant.tip_left", "BoomPlant.tip_right"],
                    progress=False)
    return time.perf_counter() - start


def libcosim(path: Path, seconds: float) -> float:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    start = time.perf_counter()
    execution = CosimExecution.from_ssp_file(str(path), step_size=int(round(STEP * 1e9)))
    assert execution.simulate_until(int(round(seconds * 1e9)))
    return time.perf_counter() - start


def fmpy_ssp(path: Path, seconds: float) -> float:
    from fmpy.ssp.simulation import simulate_ssp

    start = time.perf_counter()
    simulate_ssp(str(path), stop_time=seconds, step_size=STEP)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu-dir", type=Path, help="folder with fmi2/<Model>.fmu (default: build them)")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time per run [s]")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu_dir = args.fmu_dir or Path(tmp) / "fmus"
        if not args.fmu_dir:
            for model in MODELS:
                build_model(model, fmu_dir, (2,))
        ssp = write_ssp(boom_suspension(fmu_dir, 2, controller_enabled=True), Path(tmp) / "BoomSuspension.ssp")
        rows = [("ours, Gauss-Seidel", ours(ssp, args.seconds, "gauss-seidel")),
                ("ours, Jacobi", ours(ssp, args.seconds, "jacobi")),
                ("libcosim (libcosimpy)", libcosim(ssp, args.seconds)),
                ("fmpy simulate_ssp", fmpy_ssp(ssp, min(args.seconds, 10.0)))]
    print(f"four-FMU closed loop, 1 ms step, {args.seconds:g} s simulated (fmpy: {min(args.seconds, 10.0):g} s)")
    print("| master | wall [s] | real-time factor | us per step |")
    print("|---|---|---|---|")
    for name, wall in rows:
        simulated = min(args.seconds, 10.0) if name.startswith("fmpy") else args.seconds
        print(f"| {name} | {wall:.2f} | {simulated / wall:.0f}x | {wall / (simulated / STEP) * 1e6:.1f} |")


if __name__ == "__main__":
    main()
