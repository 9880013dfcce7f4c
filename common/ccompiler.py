"""The system C compiler and the FMI headers, for the two packages that compile C: the FMU build
(``fmubuild``) and the master's stepping kernel (``sprayboom.cosim.kernel``)."""

from __future__ import annotations

import os
import shlex
import shutil
from pathlib import Path

#: How a missing compiler is put right, for the error messages.
NO_COMPILER = "no C compiler found: install gcc (Debian: apt-get install gcc) or set CC"
#: Extra compiler flags from the environment (e.g. "-fsanitize=address,undefined -g" for the
#: sanitizer tests); they go into both the compile and the link step, of the FMUs and the kernel.
EXTRA_CFLAGS_ENV = "SPRAYBOOM_EXTRA_CFLAGS"


def extra_flags() -> list[str]:
    return shlex.split(os.environ.get(EXTRA_CFLAGS_ENV, ""))


def find_c_compiler() -> str | None:
    """The compiler command: ``$CC``, else ``cc`` or ``gcc`` on the PATH; None if there is none."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def fmi_headers_dir() -> Path:
    """The FMI 2 and 3 headers that the installed fmpy ships."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"
