"""The project's licence as the FMUs state it: the ``copyright`` and ``license`` attributes of
modelDescription.xml (FMI 2 and 3) and the licence text shipped in the FMU under
``documentation/licenses/`` (the FMI 3 place for it; FMI 2 FMUs carry it there too).

The one source is the ``LICENSE`` file at the top of the source tree: its first line names the
licence, its ``Copyright`` line the holder. In the source tree (an editable install) it is read
there; a wheel carries it where pyproject.toml's ``license-files`` puts it, in the
distribution's metadata (``sprayboom-<version>.dist-info/licenses/LICENSE``), and it is read
from there: so an installed sprayboom builds FMUs from any folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from sprayboom.common.errors import BuildError

DISTRIBUTION = "sprayboom"
#: Where the licence text goes inside an FMU.
LICENSE_IN_FMU = "documentation/licenses/license.txt"


@dataclass(frozen=True)
class ProjectLicense:
    name: str  # e.g. "MIT License"
    copyright: str  # e.g. "Copyright (c) 2026 the sprayboom developers"
    text: str  # the whole file

    @property
    def attribute(self) -> str:
        """The ``license`` attribute: the licence's name and where its text is."""
        return f"{self.name}; the full text is {LICENSE_IN_FMU} in the FMU"


def license_file() -> Path:
    """The ``LICENSE`` file: the source tree's, beside the packages (an editable install), else
    the installed distribution's copy in its metadata (BuildError if neither is there)."""
    source = Path(__file__).resolve().parents[1] / "LICENSE"
    if source.is_file():
        return source
    # by name, not the first found: a source tree's sprayboom.egg-info (no licence copy) may come first
    for dist in metadata.distributions(name=DISTRIBUTION):
        names = dist.metadata.get_all("License-File") or []
        for f in dist.files or ():
            if f.parent.name == "licenses" and f.name in names and Path(f.locate()).is_file():
                return Path(f.locate())
    raise BuildError(f"no LICENSE beside the packages ({source}) and no installed sprayboom whose metadata holds "
                     "it: install sprayboom (pip install .); every FMU states its licence")


@lru_cache(maxsize=1)
def project_license() -> ProjectLicense:
    """The licence of the ``LICENSE`` file (BuildError naming the file if it is missing or has no
    licence name or copyright line)."""
    path = license_file()
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BuildError(f"{path} cannot be read ({exc.strerror or exc}); the FMUs state its licence") from exc
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    holder = next((line for line in lines if line.lower().startswith("copyright")), None)
    if not lines or holder is None:
        raise BuildError(f"{path}: expected the licence's name on the first line and a 'Copyright' line")
    return ProjectLicense(lines[0], holder, text)
