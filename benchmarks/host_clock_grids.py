"""How much the hosts' clocks move our FMUs' results: the FMU Compliance Checker and fmusim on
the FMI Cross-Check export, at a 1 ms step and at a step exact in binary (2^-10 s).

    python benchmarks/host_clock_grids.py --fmucheck PATH/fmuCheck.linux64 --fmusim PATH/fmusim

The two importers are built locally (they are not in the test suite, which cannot build them
without network). The FMUs sample on their own clock, but their mechanics' sub-steps start at the
host's time and a host interpolates ``_in.csv`` at its own times, so a host whose clock lands on
other floating-point times than our master's (``start + k h``) gets results a little different,
which the plant's stick-slip friction carries on. On a grid whose points are exact in binary
every clock lands on the same times.

Prints, per FMU, the largest difference relative to each output's largest magnitude (all its
outputs, every step, 10 s):

* the Compliance Checker (FMI 2; it adds up ``t += h``, and writes 17 significant digits) fed
  ``_in.csv``, against our master run from the same ``_in.csv`` at the same step;
* fmusim (FMI 3; ``start + k h`` from its own start) saving the FMU state at 5 s
  (``--final-fmu-state-file``) and a second run restarted from it at 5 s
  (``--initial-fmu-state-file``), against the uninterrupted run, from 5 to 10 s.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from sprayboom.common.tables import markdown_table
from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.platforms import native_platform
from sprayboom.models.cross_check import export_cross_check, simulate_from_inputs

STEPS = {"1 ms": 1e-3, "2^-10 s": 2.0 ** -10}
STOP_S, RESTART_S = 10.0, 5.0


def read(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")


def largest_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Over the common rows and the outputs of both: max |a - b| / max |b| (0 where b is 0)."""
    n = min(len(a), len(b))
    worst = 0.0
    for name in set(a.dtype.names[1:]) & set(b.dtype.names[1:]):
        scale = np.max(np.abs(b[name][:n]))
        if scale > 0:
            worst = max(worst, float(np.max(np.abs(a[name][:n] - b[name][:n])) / scale))
    return worst


def checker_run(fmucheck: str, folder: Path, h: float, out: Path) -> np.ndarray:
    model = folder.name
    inputs = ["-i", str(folder / f"{model}_in.csv")] if (folder / f"{model}_in.csv").is_file() else []
    subprocess.run([fmucheck, "-k", "cs", "-h", repr(h), "-s", repr(STOP_S), "-n", "0", *inputs, "-o", str(out),
                    "-e", str(out.with_suffix(".log")), str(folder / f"{model}.fmu")], check=True)
    log = out.with_suffix(".log").read_text()
    if "0 Warning(s)" not in log or "0 Error(s)" not in log:
        raise SystemExit(f"the Compliance Checker reported on {model}:\n{log[-2000:]}")
    return read(out)


def fmusim_run(fmusim: str, folder: Path, h: float, out: Path, *extra: str) -> np.ndarray:
    model = folder.name
    inputs = ["--input-file", str(folder / f"{model}_in.csv")] if (folder / f"{model}_in.csv").is_file() else []
    subprocess.run([fmusim, "--interface-type", "cs", "--output-interval", repr(h), *inputs, *extra,
                    "--output-file", str(out), str(folder / f"{model}.fmu")], check=True, capture_output=True)
    return read(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmucheck", required=True, help="the FMU Compliance Checker (fmuCheck.linux64)")
    parser.add_argument("--fmusim", required=True, help="the Reference-FMUs' fmusim")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        build_all(work / "fmus", platforms=[native_platform()])
        exported = export_cross_check(work / "xc", work / "fmus")
        rows = []
        for e in exported:
            for label, h in STEPS.items():
                out = work / f"{e.model}{e.fmi_version}_{h!r}"
                if e.fmi_version == 2:
                    theirs = checker_run(args.fmucheck, e.folder, h, out.with_suffix(".csv"))
                    ours = simulate_from_inputs(e.folder, step_size=h)
                    clock = float(np.max(np.abs(theirs["time"][:len(ours)] - ours["time"][:len(theirs)])))
                    rows.append([e.model, "2.0", "Compliance Checker vs our master", label, f"{clock:.1e}",
                                 f"{largest_difference(theirs, ours):.1e}"])
                else:
                    full = fmusim_run(args.fmusim, e.folder, h, out.with_suffix(".full.csv"), "--stop-time",
                                      repr(STOP_S))
                    state = out.with_suffix(".state")
                    fmusim_run(args.fmusim, e.folder, h, out.with_suffix(".first.csv"), "--stop-time",
                               repr(RESTART_S), "--final-fmu-state-file", str(state))
                    second = fmusim_run(args.fmusim, e.folder, h, out.with_suffix(".second.csv"), "--start-time",
                                        repr(RESTART_S), "--stop-time", repr(STOP_S), "--initial-fmu-state-file",
                                        str(state))
                    after = full[full["time"] >= RESTART_S - h / 2]
                    n = min(len(after), len(second))
                    clock = float(np.max(np.abs(after["time"][:n] - second["time"][:n])))
                    same = all(np.array_equal(after[c][:n], second[c][:n]) for c in full.dtype.names)
                    rows.append([e.model, "3.0", "fmusim restarted at 5 s vs uninterrupted", label, f"{clock:.1e}",
                                 "0 (bit for bit)" if same else f"{largest_difference(second, after):.1e}"])
    print(markdown_table(["FMU", "FMI", "runs compared", "step", "largest clock difference [s]",
                          "largest relative difference"], rows, "llllrr"))


if __name__ == "__main__":
    main()
