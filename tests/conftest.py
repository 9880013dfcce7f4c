"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmubuild.build import build_model
from fmubuild.variables import MODELS


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """All four FMUs (BoomController with the committed default design), FMI 2 and 3."""
    out = tmp_path_factory.mktemp("fmus")
    for model in MODELS:
        build_model(model, out)
    return out


@pytest.fixture(scope="session")
def fmu(fmu_dir):
    """Path of an FMU: fmu("Track", 3)."""
    return lambda model, version=2: fmu_dir / f"fmi{version}" / f"{model}.fmu"


@pytest.fixture(scope="session")
def plant_fmu(fmu):
    """Path of BoomPlant.fmu for FMI version 2 or 3: plant_fmu(2)."""
    return lambda version: fmu("BoomPlant", version)


@pytest.fixture(scope="session")
def ssp_files(fmu_dir, tmp_path_factory):
    """BoomSuspension.ssp for FMI 2 and 3 (rough track, controller off), by version."""
    from cosim.boom import boom_suspension
    from cosim.ssp import write_ssp

    out = tmp_path_factory.mktemp("ssp")
    return {v: write_ssp(boom_suspension(fmu_dir, v, controller_enabled=False, stop_time=20.0),
                         out / f"fmi{v}" / "BoomSuspension.ssp") for v in (2, 3)}
