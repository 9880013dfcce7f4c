"""Compile a model's flat source folder into the FMU's shared library with the system C compiler."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import fmpy

# C99, all warnings as errors, and only the FMI functions exported (the FMI headers mark them).
CFLAGS = ["-std=c99", "-O2", "-fno-math-errno", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror"]


class BuildError(RuntimeError):
    """Compiling an FMU failed; the message carries the compiler's own output."""


def fmi_headers_dir() -> Path:
    """The FMI 2 and 3 headers that the installed fmpy ships."""
    return Path(fmpy.__file__).resolve().parent / "c-code"


def compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise BuildError("no C compiler found: install gcc (Debian: apt-get install gcc) or set CC")
    return cc


def compile_shared_library(source_dir: Path, sources: list[str], output: Path) -> None:
    """Compile ``sources`` (names in ``source_dir``) into ``output``; BuildError with the compiler's message."""
    output.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler(), *CFLAGS, f"-I{source_dir}", f"-I{fmi_headers_dir()}",
               *[str(source_dir / s) for s in sources], "-o", str(output), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(
            f"compiling {output.name} failed (exit {result.returncode}):\n{' '.join(command)}\n"
            f"{result.stderr.strip() or result.stdout.strip()}"
        )
