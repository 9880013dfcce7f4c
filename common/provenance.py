"""What produced a result: the versions of the software involved."""

from __future__ import annotations

import platform
from importlib import metadata

#: What the pipeline's results depend on besides sprayboom itself.
DEPENDENCIES = ("numpy", "scipy", "fmpy", "control", "slycot")


def sprayboom_version() -> str:
    """The installed sprayboom's version: the one of pyproject.toml, the only place it is set.

    The wheel carries it, ``sprayboom --version`` prints it, and every FMU states it (its
    ``version`` and ``generationTool``); "0+unknown" where the package metadata is missing (the
    modules imported from files that were never installed).
    """
    try:
        return metadata.version("sprayboom")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def software_versions() -> dict[str, str]:
    """Python and the versions of the packages the pipeline depends on."""
    versions = {"python": platform.python_version(), "sprayboom": sprayboom_version()}
    for package in DEPENDENCIES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions
