"""Real-time factor of the four-FMU closed loop at a 1 ms step in every master we have, same SSPs, one run.

    python benchmarks/cosim_rtf.py [--fmu-dir DIR] [--seconds 30] [--repeat 5]

Masters: ours with the C kernel (Gauss-Seidel and Jacobi) and with the Python loop (the old
path), FMI 2 and FMI 3; ecos through ecospy (FMI 2 and FMI 3); libcosim through libcosimpy (FMI 2
only: it crashes on FMI 3 FMUs); fmpy's SSP simulator (FMI 2 only, and slow: it runs at most
10 s). All load BoomSuspension.ssp (controller on, rough track). Each master runs ``--repeat``
times, interleaved; the table gives the median and the best run. "total" counts everything
from reading the SSP and loading the FMUs to the end (what a user waits for); "stepping" only the steps, where a
master lets the two be timed apart (ours: after initialization; ecos: after ``init()``;
libcosim: after loading, so its initialization is in).

The FMUs' own compute is measured by timing the raw calls: the C kernel in profile mode reads
a monotonic clock before and after every FMI call of the step (set, doStep, get), sums per call,
and the timer's own cost, measured by timing empty intervals, is taken off each call. The
overhead fraction of a master is (its stepping time - the FMUs' compute) / the FMUs' compute,
per step: from the medians over the runs, and from the best runs (each the least disturbed by
other load on a shared machine). The cost split per component tells what is left to gain.

Targets (issue 16): ours at least 1.5x ecos's FMI 3 real-time factor and at least 250x real
time; overhead of the new path at most 10 % of the FMUs' compute.

ecospy needs Debian's libtbb12 (``apt-get install -y libtbb12``; ``make test`` and ``make bench-setup`` do it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from sprayboom.common.tables import markdown_table
from sprayboom.cosim.master import RunStats, simulate_system
from sprayboom.cosim.ssp import PARAMETER_SET, read_ssp, write_ssp
from sprayboom.fmubuild.build import build_all
from sprayboom.models.suspension import boom_suspension

STEP = 1e-3
RECORD = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


def ours(path: Path, seconds: float, scheme: str, engine: str) -> tuple[float, float]:
    stats = RunStats()
    start = time.perf_counter()  # reading the SSP counts, as it does for the other masters
    system = read_ssp(path)
    simulate_system(system, seconds, STEP, scheme=scheme, outputs=RECORD, progress=False, engine=engine, stats=stats)
    return time.perf_counter() - start, stats.stepping_s


def ecos(path: Path, seconds: float) -> tuple[float, float]:
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    start = time.perf_counter()
    sim = EcosSimulation(STEP, ssp_path=str(path))
    sim.init(0, PARAMETER_SET)  # ecos applies the SSP's parameter sets by name
    initialized = time.perf_counter()
    sim.step(int(round(seconds / STEP)))  # step_until stops a step short: ecos sums its time steps
    end = time.perf_counter()
    if abs(sim.get_time() - seconds) > STEP / 2:
        raise RuntimeError(f"ecos stopped at t = {sim.get_time()} s, not {seconds} s")
    sim.terminate()
    sim.free()
    return end - start, end - initialized


def libcosim(path: Path, seconds: float) -> tuple[float, float]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    start = time.perf_counter()
    execution = CosimExecution.from_ssp_file(str(path), step_size=int(round(STEP * 1e9)))
    loaded = time.perf_counter()
    if not execution.simulate_until(int(round(seconds * 1e9))):
        raise RuntimeError("libcosim's simulate_until failed")
    end = time.perf_counter()
    return end - start, end - loaded


def fmpy_ssp(path: Path, seconds: float) -> tuple[float, float]:
    from fmpy.ssp.simulation import simulate_ssp

    start = time.perf_counter()
    simulate_ssp(str(path), stop_time=seconds, step_size=STEP)
    wall = time.perf_counter() - start
    return wall, float("nan")


def profile(path: Path, seconds: float) -> tuple[list[tuple[str, str]], np.ndarray]:
    """(component, kind) of each call of the step and its cost per step [s], the timer's cost taken off."""
    stats = RunStats(profile=True)
    simulate_system(read_ssp(path), seconds, STEP, outputs=RECORD, progress=False, engine="c", stats=stats)
    return ([(owner, kind) for owner, kind, _ in stats.calls],
            np.maximum(stats.profile_ns / stats.steps - stats.timer_ns, 0.0) * 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu-dir", type=Path, help="folder with fmi2/ and fmi3/ FMUs (default: build them)")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=5, help="runs per master")
    parser.add_argument("--skip", action="append", default=[], choices=("ecos", "libcosim", "fmpy"),
                        help="leave a foreign master out")
    args = parser.parse_args()
    try:
        import ecospy  # noqa: F401  (loads libecosc, which needs libtbb12)
    except (ImportError, OSError) as exc:
        print(f"ecos left out: {exc} (make bench-setup: apt-get install -y libtbb12, pip install '.[test]')")
        args.skip.append("ecos")
    fmpy_seconds = min(args.seconds, 10.0)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TMPDIR"] = tmp  # ecos unpacks each SSP under TMPDIR and never removes it
        fmu_dir = args.fmu_dir or Path(tmp) / "fmus"
        if not args.fmu_dir:
            build_all(fmu_dir)
        ssp = {v: write_ssp(boom_suspension(fmu_dir, v, controller_enabled=True), Path(tmp) / f"fmi{v}" / "B.ssp")
               for v in (2, 3)}
        masters: list[tuple[str, int, float, Callable[[], tuple[float, float]]]] = []
        for v in (2, 3):
            masters += [(f"ours, C kernel, Gauss-Seidel, FMI {v}", v, args.seconds,
                         lambda v=v: ours(ssp[v], args.seconds, "gauss-seidel", "c")),
                        (f"ours, C kernel, Jacobi, FMI {v}", v, args.seconds,
                         lambda v=v: ours(ssp[v], args.seconds, "jacobi", "c")),
                        (f"ours, Python loop (old path), Gauss-Seidel, FMI {v}", v, args.seconds,
                         lambda v=v: ours(ssp[v], args.seconds, "gauss-seidel", "python"))]
        if "ecos" not in args.skip:
            masters += [(f"ecos (ecospy), FMI {v}", v, args.seconds, lambda v=v: ecos(ssp[v], args.seconds))
                        for v in (2, 3)]
        if "libcosim" not in args.skip:
            masters.append(("libcosim (libcosimpy), FMI 2", 2, args.seconds, lambda: libcosim(ssp[2], args.seconds)))
        if "fmpy" not in args.skip:
            masters.append(("fmpy simulate_ssp, FMI 2", 2, fmpy_seconds, lambda: fmpy_ssp(ssp[2], fmpy_seconds)))
        walls: dict[str, list[tuple[float, float]]] = {m[0]: [] for m in masters}
        costs: dict[int, list[np.ndarray]] = {2: [], 3: []}
        for _ in range(args.repeat):  # interleaved, so that a busy spell of the machine hits all alike
            for name, _, _, run in masters:
                walls[name].append(run())
            for v in (2, 3):
                calls, cost = profile(ssp[v], args.seconds)
                costs[v].append(cost)
        profiles = {v: (calls, np.median(costs[v], axis=0)) for v in (2, 3)}
        fmu_calls = [kind != "gather" for _, kind in calls]
        least = {v: min(float(c[fmu_calls].sum()) for c in costs[v]) for v in (2, 3)}  # the least disturbed run

    compute = {v: float(sum(cost for (_, kind), cost in zip(*profiles[v]) if kind != "gather")) for v in (2, 3)}
    print(f"four-FMU closed loop (controller on, rough track), 1 ms step, {args.seconds:g} s simulated "
          f"(fmpy: {fmpy_seconds:g} s), median and best of {args.repeat} runs\n")
    rows, rtf = [], {}
    for name, version, simulated, _ in masters:
        total = [w for w, _ in walls[name]]
        stepping = [s for _, s in walls[name]]
        n = simulated / STEP
        med_total, med_step = statistics.median(total), statistics.median(stepping)
        rtf[name] = simulated / med_total
        overhead = (med_step / n - compute[version]) / compute[version]
        best_overhead = (min(stepping) / n - least[version]) / least[version]
        timed = np.isfinite(med_step)
        rows.append([name, f"{simulated / med_total:.0f}x", f"{simulated / min(total):.0f}x",
                     f"{med_total / n * 1e6:.2f}",
                     f"{simulated / med_step:.0f}x" if timed else "-",
                     f"{med_step / n * 1e6:.2f}" if timed else "-",
                     f"{overhead * 100:.0f} % / {best_overhead * 100:.0f} %" if timed else "-"])
    print(markdown_table(["master", "RTF total, median", "best", "us/step total", "RTF stepping, median",
                          "us/step stepping", "overhead over the FMUs' compute, median / best"], rows, "lrrrrrr"))

    for v in (2, 3):
        calls, cost = profiles[v]
        print(f"\nFMI {v}: the FMUs' own compute per step (raw calls timed in the C kernel, timer cost taken off): "
              f"{compute[v] * 1e6:.2f} us, a bound of {STEP / compute[v]:.0f}x real time for any master")
        split = []
        for owner in dict.fromkeys(o for o, _ in calls):
            parts = {k: sum(c for (o, kk), c in zip(calls, cost) if o == owner and kk == k)
                     for k in ("set", "doStep", "get", "gather")}
            share = (parts["set"] + parts["doStep"] + parts["get"]) / compute[v]
            split.append([owner, f"{parts['set'] * 1e6:.3f}", f"{parts['doStep'] * 1e6:.3f}", f"{parts['get'] * 1e6:.3f}",
                          f"{share * 100:.0f} %", f"{parts['gather'] * 1e6:.3f}"])
        print(markdown_table(["component", "set [us]", "doStep [us]", "get [us]", "share of the FMUs' compute",
                              "master's gather [us]"], split, "lrrrrr"))

    print()
    for v in (2, 3):
        ours_gs = rtf[f"ours, C kernel, Gauss-Seidel, FMI {v}"]
        line = f"FMI {v}: ours (C kernel, Gauss-Seidel) {ours_gs:.0f}x real time, total (target 250x)"
        if f"ecos (ecospy), FMI {v}" in rtf:
            line += f"; {ours_gs / rtf[f'ecos (ecospy), FMI {v}']:.2f}x ecos's FMI {v} real-time factor"
        print(line + (" (target: 1.5x ecos's FMI 3)" if v == 3 else ""))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
