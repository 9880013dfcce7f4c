"""Running the C tools built for another platform on this machine: Windows programs under
wine64, aarch64 Linux programs under qemu-user. The tests and benchmarks/cross_platform.py hold
the FMUs' Windows and aarch64 binaries to the native ones this way.

A :class:`Runner` knows the command prefix, the environment and how the program sees a path of
this machine (wine maps ``/`` to the drive ``Z:``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence
from urllib.parse import quote

from sprayboom.common.errors import BuildError
from sprayboom.fmubuild.platforms import PLATFORMS, Platform, is_native

#: Debian installs wine64's loader outside the PATH
WINE_LOADERS = ("wine64", "/usr/lib/wine/wine64", "wine")
#: seconds wine's server outlives the last program run through a runner
WINESERVER_LINGER_S = 30
#: the aarch64 C library and loader of Debian's cross toolchain (libc6-dev-arm64-cross)
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")


@dataclass(frozen=True)
class Runner:
    """How to run a program built for ``target`` here.

    Attributes
    ----------
    target : the platform the program is built for
    prefix : the command before the program (empty natively)
    env : variables added to the environment
    """

    target: Platform
    prefix: tuple[str, ...] = ()
    env: Mapping[str, str] = field(default_factory=dict)

    @property
    def windows(self) -> bool:
        return self.target.name.endswith("-windows")

    def path(self, path: str | Path) -> str:
        """``path`` (absolute, of this machine) as the program sees it."""
        text = str(Path(path).resolve())
        return "Z:" + text.replace("/", "\\") if self.windows else text

    def resource_location(self, folder: str | Path, fmi_version: int) -> str:
        """What a host on the target gives an FMU unpacked in ``folder`` as its resources: FMI 2 a
        file URI (``file:///Z:/...`` on Windows), FMI 3 a native path ending in a separator."""
        resources = Path(folder).resolve() / "resources"
        if fmi_version == 2:
            if self.windows:
                return "file:///" + quote(self.path(resources).replace("\\", "/"), safe="/:")
            return resources.as_uri()
        return self.path(resources) + ("\\" if self.windows else "/")

    def run(self, command: Sequence[str], timeout: float | None = None) -> subprocess.CompletedProcess:
        """Run ``command`` (the program, then its arguments as it sees them), output captured.

        The output goes through files, not pipes: wine's services inherit the program's output
        and live on for a few seconds after it, and a pipe would wait for them."""
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            result = subprocess.run([*self.prefix, *command], stdout=out, stderr=err, timeout=timeout,
                                    env={**os.environ, **self.env})
            out.seek(0)
            err.seek(0)
            return subprocess.CompletedProcess(result.args, result.returncode, out.read().decode(errors="replace"),
                                               err.read().decode(errors="replace"))

    def close(self) -> None:
        """Stop what the runner left behind (wine's server of its prefix)."""
        if self.windows:
            _wineserver(self.env, "-k")


def _wineserver(env: Mapping[str, str], option: str) -> None:
    server = shutil.which("wineserver") or "/usr/lib/wine/wineserver"
    if Path(server).exists():
        subprocess.run([server, option], env={**os.environ, **env}, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)


def _wine() -> str | None:
    for name in WINE_LOADERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def runner_for(target: Platform, work_dir: str | Path) -> Runner:
    """A :class:`Runner` for ``target``; ``work_dir`` keeps what it needs (wine's prefix). Natively
    no prefix; BuildError saying how to install the emulator where it is missing."""
    if is_native(target):
        return Runner(target)
    if target == PLATFORMS["x86_64-windows"]:
        wine = _wine()
        if wine is None:
            raise BuildError("wine64 is not installed (Debian: apt-get install wine64; `make tools` installs it); "
                             "its loader is /usr/lib/wine/wine64")
        # a prefix of its own, no Mono or Gecko installer, no debug chatter, no display needed
        prefix = Path(work_dir).resolve() / "wineprefix"
        prefix.mkdir(parents=True, exist_ok=True)  # wine fills it on the first run
        env = {"WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=", "DISPLAY": ""}
        # the server (and wine's services) kept up between the runs, which then start in
        # milliseconds instead of seconds; it ends 30 s after the last run, or at close()
        _wineserver(env, f"-p{WINESERVER_LINGER_S}")
        return Runner(target, (wine,), env)
    if target == PLATFORMS["aarch64-linux"]:
        qemu = shutil.which("qemu-aarch64") or shutil.which("qemu-aarch64-static")
        if qemu is None:
            raise BuildError("qemu-user is not installed (Debian: apt-get install qemu-user; `make tools` installs it)")
        if not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
            raise BuildError(f"the aarch64 C library is not in {AARCH64_SYSROOT} (Debian: apt-get install "
                             "libc6-dev-arm64-cross; `make tools` installs it)")
        return Runner(target, (qemu, "-L", str(AARCH64_SYSROOT)))
    raise BuildError(f"{target.name}: no way to run its programs on this machine")
