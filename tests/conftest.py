"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmubuild.build import build_model


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    for model in ("BoomPlant",):
        build_model(model, out)
    return out


@pytest.fixture(scope="session")
def plant_fmu(fmu_dir):
    """Path of BoomPlant.fmu for FMI version 2 or 3: plant_fmu(2)."""
    return lambda version: fmu_dir / f"fmi{version}" / "BoomPlant.fmu"
