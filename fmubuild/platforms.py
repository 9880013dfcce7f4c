"""The platforms an FMU carries binaries for, and the compilers that build them.

The host's own platform is built with the system C compiler (``$CC``, ``cc`` or ``gcc``); the
others with a cross compiler from Debian (mingw-w64 for Windows, gcc-aarch64-linux-gnu for 64-bit
ARM Linux), found on the PATH under its usual name. macOS is built on a Mac, natively with clang:
no cross compiler for it is packaged here.

FMI 3 names a platform by its tuple (``x86_64-windows``); FMI 2 by a folder name of its own
(``win64``) and has none for 64-bit ARM Linux, so FMI 2 FMUs leave that platform out.
"""

from __future__ import annotations

import functools
import platform as _host
import shutil
import subprocess
import sys
from dataclasses import dataclass
from typing import Iterable, Sequence

from sprayboom.common.ccompiler import NO_COMPILER, find_c_compiler
from sprayboom.common.errors import BuildError


@dataclass(frozen=True)
class Platform:
    """One target of the build.

    Attributes
    ----------
    name : the FMI 3 platform tuple, also the name ``--platforms`` takes
    fmi2_dir : the FMI 2 binaries folder, or None where FMI 2 defines no name
    cross_compiler : the compiler command that builds it on another host (None: only natively)
    debian_package : the Debian package of that cross compiler (None: none packaged)
    suffix : the shared library's file name extension
    cflags, ldflags : what this target adds to the common compile and link flags
    machine : what ``cc -dumpmachine`` must start with and contain, to tell a compiler for this
        platform (the CPU, the system)
    """

    name: str
    fmi2_dir: str | None
    cross_compiler: str | None
    debian_package: str | None
    suffix: str
    cflags: tuple[str, ...]
    ldflags: tuple[str, ...]
    machine: tuple[str, str]

    def binary_dir(self, fmi_version: int) -> str | None:
        """The folder under ``binaries/`` for FMI ``fmi_version``; None: not in that version."""
        return self.fmi2_dir if fmi_version == 2 else self.name

    def binary_path(self, fmi_version: int, model_identifier: str) -> str:
        """The library's path inside an FMU (BuildError where the version has no folder for it)."""
        folder = self.binary_dir(fmi_version)
        if folder is None:
            raise BuildError(f"{self.name}: {FMI2_MISSING}")
        return f"binaries/{folder}/{model_identifier}{self.suffix}"


#: why FMI 2 FMUs carry no aarch64 binary
FMI2_MISSING = "FMI 2.0 defines no platform name for 64-bit ARM (only win32/win64, linux32/linux64, darwin32/darwin64)"

_LINUX = (("-fPIC",), ("-lm",))
PLATFORMS: dict[str, Platform] = {p.name: p for p in (
    Platform("x86_64-linux", "linux64", "x86_64-linux-gnu-gcc", "gcc-x86-64-linux-gnu", ".so", *_LINUX,
             ("x86_64", "linux")),
    # mingw's C99 printf family (linked statically), so that %zu formats as on Linux (msvcrt's
    # printf is older than C99); libgcc linked in, so the DLL needs only Windows' own DLLs; no
    # time stamp in the DLL, so the same sources give the same bytes; without the debug sections
    # of mingw's static runtime (ours has none: no -g), 300 kB -> 130 kB.
    Platform("x86_64-windows", "win64", "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64", ".dll",
             ("-D__USE_MINGW_ANSI_STDIO=1",), ("-static-libgcc", "-Wl,--no-insert-timestamp", "-Wl,--strip-debug", "-lm"),
             ("x86_64", "mingw32")),
    Platform("aarch64-linux", None, "aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu libc6-dev-arm64-cross", ".so",
             *_LINUX, ("aarch64", "linux")),
    Platform("x86_64-darwin", "darwin64", None, None, ".dylib", ("-fPIC",), (), ("x86_64", "darwin")),
    Platform("aarch64-darwin", None, None, None, ".dylib", ("-fPIC",), (), ("arm64", "darwin")),
)}


def native_platform() -> Platform:
    """The platform of this machine (BuildError on one the build does not know)."""
    machine = _host.machine().lower()
    cpu = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine)
    system = {"linux": "linux", "win32": "windows", "darwin": "darwin"}.get(sys.platform)
    name = f"{cpu}-{system}"
    if name not in PLATFORMS:
        raise BuildError(f"this machine ({machine}, {sys.platform}) is no platform the build knows "
                         f"({', '.join(PLATFORMS)})")
    return PLATFORMS[name]


def is_native(target: Platform) -> bool:
    return target == native_platform()


def compiler_for(target: Platform) -> str:
    """The compiler command for ``target``: the system one natively, else its cross compiler;
    BuildError saying how to install it when it is missing, or when ``$CC`` builds for another
    platform."""
    if is_native(target):
        cc = find_c_compiler()
        if not cc:
            raise BuildError(NO_COMPILER)
    else:
        cc = shutil.which(target.cross_compiler) if target.cross_compiler else None
        if not cc:
            raise BuildError(f"{target.name}: {missing_reason(target)}")
    _check_machine(cc, target)
    return cc


def missing_reason(target: Platform) -> str:
    """Why ``target`` cannot be built on this machine, and what would put it right."""
    if target.cross_compiler is None:
        return ("no cross compiler for macOS is packaged here; on a Mac, `python build_fmu.py --out DIR` "
                "builds it with the system compiler (clang)")
    return (f"its compiler {target.cross_compiler} is not installed (Debian: apt-get install "
            f"{target.debian_package}; `make tools` installs it)")


@functools.lru_cache(maxsize=None)
def _dumpmachine(cc: str) -> str:
    try:
        result = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, timeout=60)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler {cc}: {exc}") from None
    return result.stdout.strip()


def _check_machine(cc: str, target: Platform) -> None:
    """Refuse a compiler that builds for another platform (e.g. CC=x86_64-w64-mingw32-gcc for a
    Linux build, whose DLL would be packed as a Linux library). A compiler that does not answer
    -dumpmachine is trusted."""
    machine = _dumpmachine(cc)
    cpu, system = target.machine
    if machine and not (machine.startswith(cpu) and system in machine):
        raise BuildError(f"the compiler {cc} builds for {machine}, not for {target.name}: "
                         f"set CC to a compiler for {target.name}, and choose the other platforms with --platforms")


def default_platforms() -> tuple[list[Platform], dict[str, str]]:
    """What a build makes by default: this machine's platform and every other whose compiler is
    installed; and the skipped ones, name -> why."""
    native = native_platform()
    chosen, skipped = [native], {}
    for target in PLATFORMS.values():
        if target == native:
            continue
        if target.cross_compiler and shutil.which(target.cross_compiler):
            chosen.append(target)
        else:
            skipped[target.name] = missing_reason(target)
    return chosen, skipped


def resolve_platforms(names: Iterable[str] | None) -> tuple[list[Platform], dict[str, str]]:
    """The platforms named (FMI 3 tuples), or :func:`default_platforms` for None; every one named
    must be buildable here (BuildError naming it and how to install its compiler)."""
    if names is None:
        return default_platforms()
    chosen: list[Platform] = []
    for name in names:
        if name not in PLATFORMS:
            raise BuildError(f"unknown platform {name!r} (platforms: {', '.join(PLATFORMS)})")
        if PLATFORMS[name] not in chosen:
            chosen.append(PLATFORMS[name])
    if not chosen:
        raise BuildError("no platform chosen")
    for target in chosen:
        compiler_for(target)
    return chosen, {}


def platforms_of_version(targets: Sequence[Platform], fmi_version: int) -> list[Platform]:
    """Those of ``targets`` that FMI ``fmi_version`` has a binaries folder for."""
    return [t for t in targets if t.binary_dir(fmi_version) is not None]
