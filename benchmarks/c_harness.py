"""What the benchmarks that time an FMU binary in C share: unzip the FMU, compile the harness
(``benchmarks/<name>.c`` with bench_host.h), and find the FMI 2 library."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import fmpy

from sprayboom.fmubuild.compiler import compiler, fmi_headers_dir

HERE = Path(__file__).resolve().parent


def prepare(fmu: Path, work: Path, name: str):
    """(model description, unzipped folder, compiled harness, FMI 2 library) for ``fmu``."""
    md = fmpy.read_model_description(str(fmu))
    unzipped = work / "unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipped)
    harness = work / name
    subprocess.run([compiler(), "-O2", "-std=c99", f"-I{fmi_headers_dir()}", str(HERE / f"{name}.c"),
                    "-o", str(harness), "-ldl", "-lm"], check=True)
    identifier = (md.coSimulation or md.modelExchange).modelIdentifier
    return md, unzipped, harness, unzipped / "binaries" / "linux64" / f"{identifier}.so"
