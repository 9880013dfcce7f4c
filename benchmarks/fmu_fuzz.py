"""10^6 seeded random call sequences against each FMU (fmubuild/c_tools/fmu_fuzz.c).

    python benchmarks/fmu_fuzz.py [--sequences 1000000] [--seed 20261215] [--models ...] [--sanitize]

The same fuzzer as tests/test_fmu_fuzz.py (10^4 per FMU in CI), a hundred times longer: no
crash, no hang (10 s per sequence), every refusal with a message, no non-finite value with
status OK, an Enumeration only within its items and never truncated (FMI 3: its Int32 access
refused). ``--sanitize`` builds the FMUs and the fuzzer with AddressSanitizer (with leak
checking) and UndefinedBehaviorSanitizer. Prints a table per FMU (calls, refusals, successful
steps, restored and deserialized states, Enumeration values set and read back, Int32 calls
on an Enumeration refused, CPU time, peak memory) and exits 1 on any violation;
a failing sequence is rerun alone with fmu_fuzz ... SEED 1 INDEX.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from sprayboom.common.tables import markdown_table
from sprayboom.cosim.parallel import run_parallel
from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.compiler import EXTRA_CFLAGS_ENV
from sprayboom.fmubuild.harness import SANITIZE_FLAGS, FmuBinary, ToolRun, compile_tool, run_fuzzer

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
SANITIZER_FINDING = re.compile(r"runtime error:|ERROR: AddressSanitizer|ERROR: LeakSanitizer")


def fuzz_one(fuzzer: Path, binary: FmuBinary, target: tuple[str, int], seed: int, sequences: int,
             env: dict[str, str]) -> tuple[tuple[str, int], ToolRun, float]:
    """One FMU's fuzz run (a dask task): its target, the fuzzer's run and the wall time [s]."""
    start = time.perf_counter()
    run = run_fuzzer(fuzzer, binary, seed, sequences, env=env)
    return target, run, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sequences", type=int, default=1_000_000, help="per FMU (default 10^6)")
    parser.add_argument("--seed", type=int, default=20261215)
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--versions", nargs="+", type=int, choices=(2, 3), default=[2, 3])
    parser.add_argument("--jobs", type=int, default=2, help="FMUs fuzzed at the same time: dask worker processes (default 2)")
    parser.add_argument("--sanitize", action="store_true", help="ASan (leak checking on) and UBSan builds")
    args = parser.parse_args(argv)
    flags = SANITIZE_FLAGS if args.sanitize else ()
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
    with tempfile.TemporaryDirectory(prefix="fmufuzz_") as tmp:
        work = Path(tmp)
        if flags:  # the FMU build reads its extra compiler flags from the environment
            os.environ[EXTRA_CFLAGS_ENV] = " ".join(flags)
        build_all(work / "fmus", tuple(args.versions), models=args.models)
        fuzzer = compile_tool("fmu_fuzz", work / "tools", flags)
        targets = [(m, v) for m in args.models for v in args.versions]
        binaries = {t: FmuBinary.unpack(work / "fmus" / f"fmi{t[1]}" / f"{t[0]}.fmu", work / f"{t[0]}{t[1]}")
                    for t in targets}

        print(f"{args.sequences:,} sequences per FMU, seed {args.seed}{', sanitized' if args.sanitize else ''}",
              file=sys.stderr)
        results = run_parallel(fuzz_one, [(fuzzer, binaries[t], t, args.seed, args.sequences, env) for t in targets],
                               workers=args.jobs, progress=None, unit="FMU")
    rows, bad = [], False
    for (model, version), run, wall in results:
        r = run.report
        findings = [line for line in run.stderr.splitlines() if SANITIZER_FINDING.search(line)]
        failed = run.returncode != 0 or r.get("violations", 1) != 0 or bool(findings)
        bad |= failed
        if failed:
            print(f"{model} FMI {version}: exit {run.returncode}\n{run.stderr[-3000:]}", file=sys.stderr)
        rows.append([model, version, f"{r.get('sequences', 0):,}", f"{r.get('calls', 0):,}", f"{r.get('error', 0):,}",
                     f"{r.get('steps_ok', 0):,}", f"{r.get('restores_ok', 0):,}", f"{r.get('deserialized_ok', 0):,}",
                     f"{r.get('enum_round_trips', 0):,}", f"{r.get('enum_int32_refused', 0):,}",
                     r.get("violations", "?"), len(findings), f"{r.get('cpu_s', 0):.1f}", f"{r.get('peak_rss_kb', 0) / 1024:.1f}",
                     "FAILED" if failed else "ok"])
    print(markdown_table(["FMU", "FMI", "sequences", "calls", "refused (Error)", "steps OK", "states set",
                          "states deserialized", "Enumeration read back",
                          "Int32 on Enumeration refused", "violations", "sanitizer findings", "CPU s", "peak memory MiB", "result"], rows))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
