"""Compile a model's flat source folder for one platform (:mod:`sprayboom.fmubuild.platforms`): objects
once, then one shared library per FMI version (the shared layer and the model are compiled once
for both)."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Sequence

from sprayboom.common.ccompiler import EXTRA_CFLAGS_ENV, extra_flags, fmi_headers_dir
from sprayboom.common.errors import BuildError
from sprayboom.fmubuild.platforms import Platform, compiler_for, is_native, native_platform

# C99, all warnings as errors, and only the FMI functions exported (the FMI headers mark them:
# visibility on ELF, dllexport on Windows, where a DLL then exports nothing else).
CFLAGS = ["-std=c99", "-O2", "-fno-math-errno", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror"]


__all__ = ["CFLAGS", "EXTRA_CFLAGS_ENV", "fmi_headers_dir", "compiler", "extra_flags", "compile_objects",
           "link_shared_library"]


def compiler(target: Platform | None = None) -> str:
    """The compiler command for ``target`` (default: this machine's platform)."""
    return compiler_for(target or native_platform())


def _extra(target: Platform) -> list[str]:
    """$SPRAYBOOM_EXTRA_CFLAGS (the sanitizer builds) applies to the native build only."""
    return extra_flags() if is_native(target) else []


def _run(command: list[str], what: str) -> None:
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"{what} failed (exit {result.returncode}):\n{' '.join(command)}\n"
                         f"{result.stderr.strip() or result.stdout.strip()}")


def compile_objects(source_dir: Path, sources: Sequence[str], object_dir: Path,
                    target: Platform | None = None) -> dict[str, Path]:
    """Compile each of ``sources`` (names in ``source_dir``) to an object file for ``target``
    (default: this machine); name -> object path."""
    target = target or native_platform()
    object_dir.mkdir(parents=True, exist_ok=True)
    objects = {}
    for name in sources:
        obj = object_dir / (Path(name).stem + ".o")
        _run([compiler(target), *CFLAGS, *target.cflags, *_extra(target), f"-I{source_dir}",
              f"-I{fmi_headers_dir()}", "-c", str(source_dir / name), "-o", str(obj)],
             f"compiling {name} for {target.name}")
        objects[name] = obj
    return objects


def link_shared_library(objects: Sequence[Path], output: Path, target: Platform | None = None) -> None:
    """Link ``objects`` into the shared library ``output`` for ``target``; BuildError with the
    linker's message."""
    target = target or native_platform()
    output.parent.mkdir(parents=True, exist_ok=True)
    _run([compiler(target), "-shared", *_extra(target), *[str(o) for o in objects], "-o", str(output),
          *target.ldflags], f"linking {output.name} for {target.name}")
