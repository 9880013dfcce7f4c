"""The design stage on an identification of the plant FMU: the beta iteration's result, the
assembled controller on the identified 2x2 model, the design file, and the committed default
design being what the pipeline produces."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from controller.design import DesignSettings, design_controller, design_table, iteration_tables, plot_design, \
    washout_filter
from controller.identify import IdentificationSettings, identify
from fmubuild.controller_design import default_design_path, read_design, write_design
from tests.test_identify import QUICK


@pytest.fixture(scope="module")
def quick_design(plant_fmu):
    return design_controller(identify(plant_fmu(2), QUICK))


def test_channels_pass_their_robustness_check_and_are_stable(quick_design):
    for name in ("translation", "rotation"):
        res = quick_design.channel(name)
        assert not res.iteration.check.crossed, name
        assert res.iteration.beta_crossing is None or res.iteration.beta_crossing < res.iteration.beta
        assert res.design.stable
        assert abs(res.design.gamma_verified / res.design.gamma - 1) < 0.02  # the norm is what was claimed
        assert np.all(np.real(ct.poles(res.controller)) < 0)  # a stable controller
        f = np.array([1e-5, 1.0])
        loop = res.loop(f)
        assert loop["S"][0] == pytest.approx(1.0, abs=0.05)  # slow manoeuvres followed
        assert loop["S"][1] < 0.9  # vibration in the band reduced
        assert res.loop(np.logspace(-3, 1.5, 400))["S"].max() < 1.05 * DesignSettings().peak  # waterbed bounded


def test_assembled_controller_stabilises_the_identified_2x2_model(quick_design):
    assert quick_design.loop_check.stable and quick_design.loop_check.well_posed
    assert quick_design.controller.order == (quick_design.translation.controller.nstates
                                             + quick_design.rotation.controller.nstates)


def test_washout_removes_the_controllers_static_gain(quick_design):
    H = washout_filter(0.03, 1)
    assert abs(complex(H(0j))) == 0.0 and abs(complex(H(2j * np.pi * 10))) == pytest.approx(1, abs=1e-4)
    for name in ("translation", "rotation"):
        k = quick_design.channel(name).controller
        assert abs(float(ct.dcgain(k))) < 1e-9 * abs(complex(k(2j * np.pi)))


def test_design_file_and_reports(quick_design, tmp_path):
    path = write_design(tmp_path / "design.json", quick_design.document)
    back = read_design(path)
    assert back.n_states == quick_design.controller.order and back.Ts == 1e-3
    assert back.provenance["translation"]["beta"] == pytest.approx(quick_design.translation.iteration.beta)
    assert "| translation |" in design_table(quick_design) and "Beta iteration, rotation" in iteration_tables(quick_design)
    for png in plot_design(quick_design, tmp_path):
        assert png.stat().st_size > 10_000


def test_committed_default_design_is_the_pipelines(plant_fmu):
    """fmu_src/BoomController/default_design.json is what identify + design give at the
    default settings (regenerate it with `sprayboom run` and copy design.json)."""
    committed = read_design(default_design_path())
    assert committed.provenance.get("status") != "placeholder"
    fresh = design_controller(identify(plant_fmu(2), IdentificationSettings()), DesignSettings()).document
    for key in "ABCD":
        a, b = getattr(fresh, key), getattr(committed, key)
        assert a.shape == b.shape, key
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9 * np.abs(b).max(), err_msg=key)


def test_fixed_beta_setting_designs_both_channels_at_the_given_betas(plant_fmu):
    ident = identify(plant_fmu(2), QUICK)
    design = design_controller(ident, DesignSettings(beta=(1.0, 1.5)))
    for name, beta in (("translation", 1.0), ("rotation", 1.5)):
        it = design.channel(name).iteration
        assert it.beta == beta and it.limited_by == "fixed" and len(it.rows) == 1
        assert it.check.verdict in ("crossed", "robust", "far_below")  # reported, not enforced
    assert design.loop_check.stable
    assert design.document.provenance["settings"]["beta"] == [1.0, 1.5]
