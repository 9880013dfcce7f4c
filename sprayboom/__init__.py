"""sprayboom: the active spray-boom suspension of Anthonis & Ramon (2003) as FMI 2.0 / 3.0 FMUs,
with the paper's identification and H-infinity design pipeline and a co-simulation master.

The one import namespace of the project. Its root (this folder) is the top layer: the Python
API (:mod:`sprayboom.api`: :func:`build_fmus`, :func:`simulate`, :func:`identify`,
:func:`design`, :func:`run_campaign`, :func:`dose`, :func:`run`), the command line
(``sprayboom``, ``python build_fmu.py``) and the main job; a user's mistake is one line on
stderr and exit status 1. The layers below are ``sprayboom.common``, ``sprayboom.fmubuild``,
``sprayboom.cosim``, ``sprayboom.models``, ``sprayboom.plant``, ``sprayboom.identification``,
``sprayboom.controller``, ``sprayboom.studies`` and ``sprayboom.reporting``.

Nothing is imported here until it is used: importing a lower layer (``sprayboom.common``) runs
this file first, and it must bring in nothing above that layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sprayboom.api import build_fmus, design, dose, identify, run, run_campaign, simulate

__all__ = ["__version__", "build_fmus", "simulate", "identify", "design", "run_campaign", "dose", "run"]


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from sprayboom.common.provenance import sprayboom_version

        return sprayboom_version()
    if name in __all__:
        from sprayboom import api

        return getattr(api, name)
    raise AttributeError(f"module 'sprayboom' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
