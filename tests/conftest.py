"""Shared fixtures: the FMUs are built once per test session into a temporary folder; the test
plants, weights and short identification settings several test modules use.

Tests that take more than a few seconds are marked ``slow``: ``pytest -m "not slow"`` is the
quick loop, CI runs everything.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import control as ct
import pytest

from sprayboom.controller.weights import sensitivity_weight
from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.platforms import default_platforms
from sprayboom.identification.identify import IdentificationSettings, identify
from tests.fmi_raw import MODELS

TWO_PI = 2 * math.pi
_s = ct.tf("s")


#: A folder of FMUs built beforehand (fmi2/, fmi3/) that the tests use instead of building their
#: own: tests/test_fmu_sanitizers.py runs the abuse tests on sanitizer builds this way.
PREBUILT_FMUS_ENV = "SPRAYBOOM_TEST_FMU_DIR"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """All FMUs of fmu_src/ (BoomController with the committed default design), FMI 2 and 3, with
    the binaries of every platform whose compiler is installed (as `python build_fmu.py` builds
    them), so that the checkers see the multi-platform FMUs."""
    if os.environ.get(PREBUILT_FMUS_ENV):
        return Path(os.environ[PREBUILT_FMUS_ENV])
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, platforms=default_platforms()[0])
    return out


@pytest.fixture(scope="session")
def fmu(fmu_dir):
    """Path of an FMU: fmu("Track", 3)."""
    return lambda model, version=2: fmu_dir / f"fmi{version}" / f"{model}.fmu"


@pytest.fixture(params=[(m, v) for m in MODELS for v in (2, 3)],
                ids=[f"{m}-fmi{v}" for m in MODELS for v in (2, 3)])
def target(request, raw_fmu):
    """The abuse tests' target: every model, FMI 2 and 3, loaded by the raw driver."""
    return raw_fmu(*request.param)


@pytest.fixture(scope="session")
def raw_fmu(fmu, tmp_path_factory):
    """The FMU loaded by the raw ctypes driver (tests/fmi_raw.py), once per session: raw_fmu("Track", 3)."""
    from tests.fmi_raw import Fmu

    loaded = {}
    folder = tmp_path_factory.mktemp("raw")

    def get(model: str, version: int = 2) -> Fmu:
        if (model, version) not in loaded:
            loaded[model, version] = Fmu(fmu(model, version), folder / f"{model}{version}")
        return loaded[model, version]

    return get


@pytest.fixture(scope="session")
def c_tools(tmp_path_factory) -> dict[str, Path]:
    """The C harness and fuzzer (fmubuild/c_tools), compiled once: c_tools["fmu_fuzz"]."""
    from sprayboom.fmubuild.harness import TOOLS, compile_tool

    out = tmp_path_factory.mktemp("tools")
    return {name: compile_tool(name, out) for name in TOOLS}


@pytest.fixture(scope="session")
def plant_fmu(fmu):
    """Path of BoomPlant.fmu for FMI version 2 or 3: plant_fmu(2)."""
    return lambda version: fmu("BoomPlant", version)


@pytest.fixture(scope="session")
def ssp_files(fmu_dir, tmp_path_factory):
    """BoomSuspension.ssp for FMI 2 and 3 (rough track, controller off), by version."""
    from sprayboom.cosim.ssp import write_ssp
    from sprayboom.models.suspension import boom_suspension

    out = tmp_path_factory.mktemp("ssp")
    return {v: write_ssp(boom_suspension(fmu_dir, v, controller_enabled=False, stop_time=20.0),
                         out / f"fmi{v}" / "BoomSuspension.ssp") for v in (2, 3)}


@pytest.fixture(scope="session")
def quick_settings() -> IdentificationSettings:
    """Short experiments (10 s periods, 4 steady periods) keep the tests fast; the pipeline is
    the same as at the default settings."""
    return IdentificationSettings(period_s=10.0, n_periods=4, n_extra_periods=2, workers=2)


@pytest.fixture(scope="session")
def quick_identification(plant_fmu, quick_settings):
    """The identification of the default plant (FMI 2) at the quick settings."""
    return identify(plant_fmu(2), quick_settings)


def _translation_plant() -> ct.TransferFunction:
    wb, zb = TWO_PI * 1.5, 0.05
    wz, zz = TWO_PI * 1.2, 0.08
    wv, zv = TWO_PI * 8.0, 0.7
    p3 = TWO_PI * 3.0
    P = (_s**2 * (_s**2 + 2 * zz * wz * _s + wz**2) * (_s / (TWO_PI * 20) + 1) * wv**2 * p3 / wz**2
         / ((_s**2 + 2 * zb * wb * _s + wb**2) * (_s**2 + 2 * zv * wv * _s + wv**2) * (_s + p3)))
    return ct.tf(P)


def _rotation_plant() -> ct.TransferFunction:
    wz, zz, wb, zb, wv, zv = TWO_PI * 0.9, 0.1, TWO_PI * 1.1, 0.06, TWO_PI * 6.0, 0.7
    return ct.tf(_s**2 * (_s**2 + 2 * zz * wz * _s + wz**2) * wv**2 / wz**2
                 / ((_s**2 + 2 * zb * wb * _s + wb**2) * (_s**2 + 2 * zv * wv * _s + wv**2)))


@pytest.fixture(scope="session")
def translation_plant() -> ct.TransferFunction:
    """5th-order biproper accelerometer plant with a double zero at s = 0.

    Set-point [m] -> acceleration [m/s^2]: s^2 times a position response with a lightly damped
    platform/boom mode (1.5 Hz, 5 %), an anti-resonance (1.2 Hz, 8 %), a valve pair (8 Hz,
    0.7), a 3 Hz lag and a 20 Hz lead; |P| -> ~6.7 m/s^2 per m at high frequency.
    """
    return _translation_plant()


@pytest.fixture(scope="session")
def rotation_plant() -> ct.TransferFunction:
    """4th-order biproper plant with a double zero at s = 0 (yaw channel)."""
    return _rotation_plant()


@pytest.fixture(scope="session")
def weight4():
    """The 4th-order band-stop S weight of the synthetic tests (0.4-3 Hz, depth 0.2, peak 2)."""
    return sensitivity_weight(0.4, 3.0, 0.2, 2.0, order=4)


@pytest.fixture(scope="session")
def foreign_tractor(fmu, tmp_path_factory):
    """The foreign tractor (tests/foreign_tractors.py) around our Tractor, built once per session and
    kind: foreign_tractor("mm", 3) (units "mm": mm, km/h, mrad, mrad/s; "m": SI)."""
    from tests.foreign_tractors import MILLI, SI, build_foreign_tractor

    out, built = tmp_path_factory.mktemp("foreign_tractors"), {}

    def get(units: str, version: int):
        if (units, version) not in built:
            built[units, version] = build_foreign_tractor(version, {"mm": MILLI, "m": SI}[units],
                                                          fmu("Tractor", version), out / f"{units}{version}")
        return built[units, version]
    return get
