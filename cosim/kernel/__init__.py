"""The stepping kernel: the master's fixed-step loop in C (``step_loop.c`` beside this file).

Python prepares everything (the FMUs, the signal vector, the calls of one step, the recording
buffer) and hands the kernel a table of :class:`Operation` structures; the kernel makes those
calls step after step through the function pointers of the libraries fmpy has loaded, so a
step costs the FMUs' own work and a few nanoseconds per call. :mod:`sprayboom.cosim.master` builds the
table and runs it in chunks.

The library is compiled with the system C compiler on first use into a cache folder named by
the hash of the source, the FMI headers and the flags (with ``$SPRAYBOOM_EXTRA_CFLAGS``, as the
FMU build: the sanitizer test builds it so) (``$SPRAYBOOM_CACHE``, else
``$XDG_CACHE_HOME/sprayboom``, else ``~/.cache/sprayboom``); a changed source compiles anew, an
unchanged one is loaded from the cache. :func:`load_kernel` raises :class:`KernelUnavailable`,
naming the reason, where there is no compiler or the compile fails.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

from sprayboom.common.ccompiler import EXTRA_CFLAGS_ENV, NO_COMPILER, extra_flags, find_c_compiler, fmi_headers_dir
from sprayboom.common.errors import FMUError

SOURCE = Path(__file__).with_name("step_loop.c")
#: -ffp-contract=off: the kernel's arithmetic must round as the Python loop's does (no FMA).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Werror"]
CACHE_ENV = "SPRAYBOOM_CACHE"

SET, GATHER, STEP, GET = 0, 1, 2, 3


class KernelUnavailable(FMUError):
    """The C stepping kernel cannot be built or loaded here (no compiler, or its error)."""


class Operation(ctypes.Structure):
    """One call of a communication step; mirrors ``sb_op`` in step_loop.c."""

    _fields_ = [("kind", ctypes.c_int32), ("fmi_version", ctypes.c_int32), ("function", ctypes.c_void_p),
                ("instance", ctypes.c_void_p), ("vrs", ctypes.c_void_p), ("n", ctypes.c_uint64),
                ("values", ctypes.c_void_p), ("index", ctypes.c_void_p), ("factor", ctypes.c_void_p),
                ("offset", ctypes.c_void_p)]


class Failure(ctypes.Structure):
    """Where a kernel run stopped: operation index, FMI status, step; mirrors ``sb_failure``."""

    _fields_ = [("op", ctypes.c_int64), ("status", ctypes.c_int32), ("step", ctypes.c_int64)]


def cache_dir() -> Path:
    """The folder compiled kernels are kept in (module docstring)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "sprayboom"


def _fingerprint(cc: str) -> str:
    digest = hashlib.sha256(SOURCE.read_bytes())
    for header in ("fmi2FunctionTypes.h", "fmi2TypesPlatform.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
        digest.update((fmi_headers_dir() / header).read_bytes())
    digest.update(" ".join([cc, *CFLAGS, *extra_flags()]).encode())
    return digest.hexdigest()[:20]


def build_kernel(folder: Path | None = None) -> Path:
    """Compile step_loop.c unless the cache has it; the path of the shared library.

    Raises
    ------
    KernelUnavailable
        without a C compiler, or with the compiler's message when the compile fails.
    """
    cc = find_c_compiler()
    if not cc:
        raise KernelUnavailable(f"the C stepping kernel cannot be built: {NO_COMPILER}; or run with "
                                "engine='python' (sprayboom simulate --engine python)")
    folder = (folder or cache_dir()) / "kernel" / _fingerprint(cc)
    library = folder / "step_loop.so"
    if library.is_file():
        return library
    try:
        folder.mkdir(parents=True, exist_ok=True)
        # compile beside the target and rename: a process that finds the file finds it complete
        fd, partial = tempfile.mkstemp(suffix=".so.part", dir=folder)
    except OSError as exc:
        raise KernelUnavailable(f"the C stepping kernel cannot be built: its cache folder {folder} cannot be "
                                f"written ({exc.strerror or exc}); set {CACHE_ENV} to a writable folder") from exc
    os.close(fd)
    try:
        result = subprocess.run([cc, *CFLAGS, *extra_flags(), f"-I{fmi_headers_dir()}", str(SOURCE), "-o", partial],
                                capture_output=True, text=True)
        if result.returncode != 0:
            raise KernelUnavailable(f"compiling the C stepping kernel {SOURCE} with {cc} failed:\n"
                                    f"{result.stderr.strip() or result.stdout.strip()}")
        os.replace(partial, library)
    finally:
        Path(partial).unlink(missing_ok=True)
    return library


@lru_cache(maxsize=None)
def _load(path: str) -> ctypes.CDLL:
    lib = ctypes.CDLL(path)  # CDLL: the GIL is released while a chunk runs (FMU loggers take it back)
    lib.sb_run.restype = ctypes.c_int
    lib.sb_run.argtypes = [ctypes.POINTER(Operation), ctypes.c_int64, ctypes.c_void_p, ctypes.c_double,
                           ctypes.c_double, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64,
                           ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p,
                           ctypes.c_void_p, ctypes.POINTER(Failure), ctypes.POINTER(ctypes.c_double)]
    lib.sb_timer_cost_ns.restype = ctypes.c_int64
    lib.sb_timer_cost_ns.argtypes = [ctypes.c_int64]
    return lib


def load_kernel() -> ctypes.CDLL:
    """The kernel library, built on first use (see :func:`build_kernel`)."""
    return _load(str(build_kernel()))


__all__ = ["SOURCE", "CFLAGS", "EXTRA_CFLAGS_ENV", "KernelUnavailable", "Operation", "Failure", "SET", "GATHER", "STEP", "GET",
           "cache_dir", "build_kernel", "load_kernel"]
