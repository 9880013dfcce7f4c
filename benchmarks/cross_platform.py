"""The FMUs' Windows and aarch64 binaries against the Linux ones, and what they cost.

    python benchmarks/cross_platform.py [--seconds 20]

Builds the FMUs twice (this machine's platform only, then every platform whose compiler is
installed) and prints: the build times, the FMU sizes before and after, the import list of
each Windows DLL (``objdump -p``) and the shared libraries each aarch64 library needs
(``readelf -d``); then runs the four-FMU closed loop (rough track, controller on, states
serialized and set every 5 s) with the C harness natively, as a Windows program under wine64
and as an aarch64 program under qemu-user, and prints the largest relative difference of each
against the native run (per output: the largest difference over the run / the native run's
largest magnitude) and the wall time of each run (under wine the first includes making its
prefix).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from sprayboom.common.errors import BuildError
from sprayboom.common.tables import markdown_table
from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.foreign import runner_for
from sprayboom.fmubuild.harness import compile_tool
from sprayboom.fmubuild.platforms import default_platforms, native_platform
from sprayboom.models.platform_runs import closed_loop, relative_differences

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")


def _build(out: Path, platforms) -> float:
    start = time.perf_counter()
    build_all(out, platforms=platforms)
    return time.perf_counter() - start


def _sizes(before: Path, after: Path) -> str:
    rows = []
    for v in (2, 3):
        for m in MODELS:
            a, b = (d / f"fmi{v}" / f"{m}.fmu" for d in (before, after))
            rows.append([f"{m} FMI {v}", f"{a.stat().st_size / 1024:.1f}", f"{b.stat().st_size / 1024:.1f}",
                         f"{b.stat().st_size / a.stat().st_size:.2f}"])
    return markdown_table(["FMU", "native only [kB]", "all platforms [kB]", "ratio"], rows)


def _tool(*names: str) -> str | None:
    return next((shutil.which(n) for n in names if shutil.which(n)), None)


def _dependencies(fmu_dir: Path, work: Path) -> list[str]:
    lines = []
    objdump, readelf = _tool("x86_64-w64-mingw32-objdump", "objdump"), _tool("aarch64-linux-gnu-readelf", "readelf")
    for v in (2, 3):
        for m in MODELS:
            with zipfile.ZipFile(fmu_dir / f"fmi{v}" / f"{m}.fmu") as z:
                for name in z.namelist():
                    if not name.startswith("binaries/") or "linux64" in name or "x86_64-linux" in name:
                        continue
                    path = z.extract(name, work / f"fmi{v}")
                    if name.endswith(".dll") and objdump:
                        text = subprocess.run([objdump, "-p", path], capture_output=True, text=True).stdout
                        imports = re.findall(r"DLL Name: (\S+)", text)
                        lines.append(f"{name} (FMI {v}) imports: {', '.join(imports)}")
                    elif readelf:
                        text = subprocess.run([readelf, "-d", path], capture_output=True, text=True).stdout
                        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[(\S+)\]", text)
                        lines.append(f"{name} (FMI {v}) needs: {', '.join(needed)}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time of the closed loop (default 20)")
    args = parser.parse_args(argv)
    platforms, skipped = default_platforms()
    print(f"platforms: {', '.join(p.name for p in platforms)}")
    for name, reason in skipped.items():
        print(f"skipped {name}: {reason}")
    with tempfile.TemporaryDirectory(prefix="xplat_") as tmp:
        work = Path(tmp)
        native_s = _build(work / "native", [native_platform()])
        all_s = _build(work / "all", platforms)
        print(f"\nbuild of the four FMUs, FMI 2 and 3: {native_s:.1f} s native only, {all_s:.1f} s all platforms\n")
        print(_sizes(work / "native", work / "all"))
        print()
        for line in _dependencies(work / "all", work / "deps"):
            print(line)
        native_tool = compile_tool("fmu_harness", work / "tools" / "native")
        rows = []
        for v in (2, 3):
            start = time.perf_counter()
            reference = closed_loop(work / "all", v, native_tool, work / f"ref{v}", stop_time_s=args.seconds)
            rows.append([native_platform().name, v, "native", f"{time.perf_counter() - start:.1f}", "(reference)", ""])
            for target in platforms:
                if target == native_platform() or target.binary_dir(v) is None:
                    continue
                try:
                    runner = runner_for(target, work / f"run_{target.name}")
                except BuildError as exc:
                    rows.append([target.name, v, "-", "-", f"not run: {exc}", ""])
                    continue
                try:
                    tool = compile_tool("fmu_harness", work / "tools" / target.name, target=target)
                    start = time.perf_counter()
                    run = closed_loop(work / "all", v, tool, work / f"{target.name}{v}", runner, stop_time_s=args.seconds)
                    wall = time.perf_counter() - start
                finally:
                    runner.close()
                differences = relative_differences(run, reference)
                worst = max(differences, key=differences.get)
                rows.append([target.name, v, " ".join(runner.prefix) or "native", f"{wall:.1f}",
                             f"{differences[worst]:.3g}" if differences[worst] else "0 (bit for bit equal)",
                             worst if differences[worst] else ""])
        print(f"\nclosed loop, {args.seconds:g} s at 1 ms, rough track, controller on, states round-tripped every 5 s:\n")
        print(markdown_table(["binaries", "FMI", "run by", "wall [s]", "largest relative difference", "in"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
