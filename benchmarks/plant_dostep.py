"""Benchmark of the BoomPlant FMU: CPU cost of one 1 ms doStep, and a 100 s run through fmpy.

    python benchmarks/plant_dostep.py [--fmu-dir DIR]

The doStep cost is measured by a small C program (dostep_harness.c) that loads the FMU binary
directly, so no Python call overhead is counted; target: under 5 microseconds. The 100 s runs
go through fmpy: sprayboom.plant.simulate.simulate_plant (fmpy's FMU2Slave with raw ctypes calls) and
fmpy.simulate_fmu (fmpy's own loop), both at a 1 ms communication step.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

from sprayboom.fmubuild.build import build_model
from sprayboom.plant.parameters import default_parameters
from sprayboom.plant.simulate import simulate_plant
from c_harness import prepare  # benchmarks/c_harness.py, beside this script

HERE = Path(__file__).resolve().parent


def dostep_cost_us(fmu: Path, work: Path, step_s: float = 1e-3, n_steps: int = 20000, repeats: int = 5) -> float:
    md, unzipped, harness, library = prepare(fmu, work, "dostep_harness")
    vr = next(v.valueReference for v in md.modelVariables if v.name == "u_left")
    costs = []
    for _ in range(repeats):
        out = subprocess.run([str(harness), str(library), md.guid, (unzipped / "resources").as_uri(), str(step_s),
                              str(n_steps), str(vr)], capture_output=True, text=True, check=True)
        costs.append(float(out.stdout))
    return min(costs)  # least disturbed by the other processes on the machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu-dir", type=Path, help="folder with fmi2/BoomPlant.fmu (default: build one)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        fmu_dir = args.fmu_dir or work / "fmus"
        if not args.fmu_dir:
            build_model("BoomPlant", fmu_dir, (2,))
        fmu2 = fmu_dir / "fmi2" / "BoomPlant.fmu"
        cost = dostep_cost_us(fmu2, work)
        solver_step = default_parameters()["solver_step"]
        print(f"BoomPlant doStep of 1 ms (solver_step {solver_step * 1e3:g} ms, {round(1e-3 / solver_step)} RK4 "
              f"sub-steps): {cost:.2f} us CPU (target < 5 us)")

        t = np.arange(0.0, 100.0 + 1e-9, 1e-3)
        u = 0.02 * np.sin(2 * np.pi * 0.7 * t)
        start = time.perf_counter()
        simulate_plant(fmu2, t, {"u_left": u, "u_right": -u})
        wall = time.perf_counter() - start
        print(f"100 s run at 1 ms through fmpy (simulate_plant): {wall:.2f} s wall "
              f"({100.0 / wall:.0f}x real time)")
        signal = np.zeros(t.size, dtype=[("time", float), ("u_left", float), ("u_right", float)])
        signal["time"], signal["u_left"], signal["u_right"] = t, u, -u
        start = time.perf_counter()
        fmpy.simulate_fmu(str(fmu2), stop_time=100.0, output_interval=1e-3, input=signal)
        wall = time.perf_counter() - start
        print(f"100 s run at 1 ms through fmpy.simulate_fmu: {wall:.2f} s wall ({100.0 / wall:.0f}x real time)")


if __name__ == "__main__":
    main()
