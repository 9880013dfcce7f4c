"""24 h of simulated time at 1 ms for each FMU, through the C harness (no Python in the process).

    python benchmarks/fmu_24h.py [--hours 24] [--models BoomPlant ...] [--versions 2 3] [--jobs 2]

Each FMU (both FMI versions) runs alone for 86.4 million steps with sine inputs, once with a
host clock that multiplies (t = k h) and once with one that accumulates (t += h): the two
clocks part by up to 5e-5 s over a day, and the FMUs must follow both (issue 10 item 5: they
used to fail after 13.55 h). The sine inputs see the clocks' difference (2.6e-5 s at the end of
the day), and so do outputs indexed by absolute time (the plant's accelerometer noise takes the
neighbouring sample when the two clocks lie on either side of a noise-sample boundary), so the
final outputs of the two runs differ by that much, and the table names the output that differs
most. Every simulated minute the FMU state goes through get,
serialize, deserialize and set. Prints, per run, the CPU time, the real-time factor and the peak
memory (VmHWM of the harness process), and how far the final outputs of the two clocks differ.
``--hours 0.1`` is a quick try.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from sprayboom.common.tables import markdown_table
from sprayboom.cosim.parallel import run_parallel
from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.harness import FmuBinary, compile_tool, harness_config, run_harness, sine_inputs

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")


def run_one(tool: Path, binary: FmuBinary, model: str, clock: str, hours: float, step: float) -> dict:
    outputs = [n for n, v in binary.variables.items() if v.causality == "output" and v.kind == "real"]
    n_steps = round(hours * 3600.0 / step)
    config = harness_config({model: binary}, {}, [], sine_inputs(model, binary),
                            [f"{model}.{n}" for n in outputs], step, n_steps, clock=clock,
                            states_every=round(60.0 / step), progress_every=round(3600.0 / step))
    start = time.perf_counter()
    run = run_harness(tool, config)
    wall = time.perf_counter() - start
    if run.returncode != 0:
        return {"model": model, "version": binary.version, "clock": clock, "failed": run.stderr.strip()[-500:]}
    r = run.report
    finals = [float(x.split()[2]) for x in (r["output"] if isinstance(r["output"], list) else [r["output"]])]
    return {"model": model, "version": binary.version, "clock": clock, "steps": r["steps"], "time_s": r["time_s"],
            "cpu_s": r["cpu_s"], "wall_s": wall, "peak_rss_kb": r["peak_rss_kb"], "finals": dict(zip(outputs, finals))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hours", type=float, default=24.0, help="simulated hours per run (default 24)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1 ms)")
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--versions", nargs="+", type=int, choices=(2, 3), default=[2, 3])
    parser.add_argument("--jobs", type=int, default=2, help="runs at the same time: dask worker processes (default 2)")
    parser.add_argument("--fmu-dir", type=Path, help="folder with fmi2/, fmi3/ (default: build them)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fmu24h_") as tmp:
        work = Path(tmp)
        fmu_dir = args.fmu_dir or work / "fmus"
        if not args.fmu_dir:
            build_all(fmu_dir, tuple(args.versions), models=args.models)
        tool = compile_tool("fmu_harness", work / "tools")
        jobs = []
        for model in args.models:
            for version in args.versions:
                binary = FmuBinary.unpack(fmu_dir / f"fmi{version}" / f"{model}.fmu", work / f"{model}{version}")
                jobs += [(binary, model, clock) for clock in ("multiply", "accumulate")]
        print(f"{len(jobs)} runs of {args.hours:g} h at {args.step * 1e3:g} ms "
              f"({round(args.hours * 3600 / args.step):,} steps each), {args.jobs} at a time", file=sys.stderr)
        results = run_parallel(run_one, [(tool, *job, args.hours, args.step) for job in jobs], workers=args.jobs,
                               progress=None, unit="run")
    rows, failed = [], False
    by_key = {(r["model"], r["version"], r["clock"]): r for r in results}
    for r in results:
        if "failed" in r:
            failed = True
            rows.append([r["model"], r["version"], r["clock"], "FAILED", r["failed"], "", "", ""])
            continue
        other = by_key.get((r["model"], r["version"], "accumulate" if r["clock"] == "multiply" else "multiply"), {})
        diffs = {name: abs(a - other["finals"][name]) / max(abs(a), abs(other["finals"][name]), 1e-300)
                 for name, a in r["finals"].items() if "finals" in other}
        worst = max(diffs, key=diffs.get) if diffs else None
        rows.append([r["model"], r["version"], r["clock"], f"{r['steps']:,}", f"{r['time_s'] / 3600:.4f}",
                     f"{r['cpu_s']:.2f}", f"{r['time_s'] / r['cpu_s']:.0f}" if r["cpu_s"] else "-",
                     f"{r['peak_rss_kb'] / 1024:.1f}", f"{diffs[worst]:.2e} ({worst})" if worst else "-"])
    print(markdown_table(["FMU", "FMI", "host clock", "steps", "simulated h", "CPU s", "x real time",
                          "peak memory MiB", "largest final difference to the other clock (rel.)"], rows))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
