"""How much a host's clock changes the FMUs' results: each FMU alone in the C harness over 10^5 steps
of 1 ms with a multiplying (t = k h) and an accumulating (t += h) host clock, the same inputs, and
the closed loop in our master over 100 s with both clocks. Prints, per output, the largest
difference over the run and that relative to the output's largest magnitude."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from sprayboom.fmubuild.build import build_all
from sprayboom.cosim.master import simulate_system
from sprayboom.fmubuild.harness import FmuBinary, compile_tool, host_clock_runs
from sprayboom.models.suspension import boom_suspension

STEPS = 100_000
CLOSED_LOOP = ["BoomPlant.a_left", "BoomPlant.a_right", "BoomPlant.tip_left", "BoomPlant.tip_right",
               "BoomPlant.rod_left", "BoomPlant.rod_right", "BoomController.u_left", "BoomController.u_right"]


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        build_all(out / "fmus", platforms=None)
        harness = compile_tool("fmu_harness", out / "tools")
        print(f"| FMU | FMI | largest difference, multiply vs accumulate, over {STEPS} steps (relative) |")
        print("| --- | --- | --- |")
        for model in ("Track", "Tractor", "BoomPlant", "BoomController"):
            for version in (2, 3):
                binary = FmuBinary.unpack(out / "fmus" / f"fmi{version}" / f"{model}.fmu", out / f"{model}{version}")
                runs = host_clock_runs(harness, binary, model, STEPS, 1)
                scale = np.abs(runs["multiply"][:, 1:]).max(axis=0)
                diff = np.abs(runs["multiply"][:, 1:] - runs["accumulate"][:, 1:]).max(axis=0)
                cells = ", ".join(f"{n} {d:.2g} ({d / s if s else 0:.2g})" for n, d, s in zip(runs["outputs"], diff, scale))
                print(f"| {model} | {version} | {cells} |")
        for version in (2, 3):
            system = boom_suspension(out / "fmus", version)
            runs = {c: simulate_system(system, 100.0, 1e-3, outputs=CLOSED_LOOP, clock=c, progress=False)
                    for c in ("multiply", "accumulate")}
            cells = ", ".join(f"{n} {np.abs(runs['multiply'][n] - runs['accumulate'][n]).max():.2g}"
                              for n in CLOSED_LOOP)
            print(f"closed loop, our master, 100 s, FMI {version}: {cells}")


if __name__ == "__main__":
    main()
