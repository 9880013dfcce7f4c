"""The design stage on an identification of the plant FMU: the beta iteration's result, the
assembled controller on the identified 2x2 model, the design file, and the committed default
design being what the pipeline produces."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from sprayboom.controller.design import DesignSettings, design_controller
from sprayboom.controller.weights import washout_filter
from sprayboom.fmubuild.build import model_inputs
from sprayboom.fmubuild.design_file import read_design_file, write_design_file
from sprayboom.identification.identify import IdentificationSettings, identify, identify_compensated
from sprayboom.reporting.design import design_table, iteration_tables, robustness_figure, sensitivity_figure


@pytest.fixture(scope="module")
def quick_design(quick_identification):
    return design_controller(quick_identification)


def test_channels_pass_their_robustness_check_and_are_stable(quick_design):
    for name in ("translation", "rotation"):
        res = quick_design.channel(name)
        assert not res.iteration.check.crossed, name
        assert res.iteration.beta_crossing is None or res.iteration.beta_crossing < res.iteration.beta
        assert res.synthesis.stable
        assert abs(res.synthesis.gamma_verified / res.synthesis.gamma - 1) < 0.02  # the norm is what was claimed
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
    path = write_design_file(tmp_path / "design.json", quick_design.design_file)
    back = read_design_file(path)
    assert back.n_states == quick_design.controller.order and back.Ts == 1e-3
    assert back.provenance["translation"]["beta"] == pytest.approx(quick_design.translation.iteration.beta)
    assert "| translation |" in design_table(quick_design) and "Beta iteration, rotation" in iteration_tables(quick_design)


def test_sensitivity_figure_shows_s_t_and_the_target_per_channel(quick_design):
    fig = sensitivity_figure(quick_design)
    assert len(fig.axes) == 2
    for ax, name in zip(fig.axes, ("translation", "rotation")):
        assert ax.get_title().startswith(f"{name} channel, beta = ")
        assert [line.get_label() for line in ax.get_lines()] == ["|S|", "|T|", "1/|W| (target for |S|)"]
        assert ax.get_xlabel() == "frequency [Hz]" and ax.get_xscale() == "log"
    assert fig.axes[0].get_ylabel() == "magnitude [-]"
    assert fig._suptitle.get_text().startswith("Sensitivity S and complementary sensitivity T")
    fig = robustness_figure(quick_design.translation.iteration.check, "Robustness check, translation")
    assert fig._suptitle.get_text() == "Robustness check, translation"
    assert sum(ax.get_visible() for ax in fig.axes) == 4  # one panel per excitation


@pytest.mark.slow
def test_committed_default_design_is_the_pipelines(plant_fmu, tmp_path):
    """Regression guard, not a golden file: fmu_src/BoomController/default_design.json is the
    main job's shipped design (regenerate it with `sprayboom run` and copy design.json). Its betas
    come from the three gates, the Monte Carlo's stepping included, which takes minutes; the
    guard re-runs the identification of its variant (with or without the friction compensation)
    at the default settings and designs at those betas. The state-space realisation may differ
    between BLAS builds, so it compares what the controller does: the frequency response of the
    discrete MIMO controller within 2 % over 0.05-50 Hz, and the compensation's dead bands."""
    committed = model_inputs("BoomController").design
    prov = committed.provenance
    assert prov.get("status") != "placeholder" and "acceptance" in prov and prov["variant"] in (
        "with_compensation", "without_compensation")
    if committed.friction_compensation is not None:  # as the main job: safe over gate (c)'s box
        from sprayboom.studies.acceptance import plant_parameter_box

        ident = identify_compensated(plant_fmu(2), tmp_path / "rig", IdentificationSettings(), box=plant_parameter_box())
        inverse = ident.compensation
        assert inverse.deadband_extend == pytest.approx(committed.friction_compensation.deadband_extend, rel=1e-6)
        assert inverse.deadband_retract == pytest.approx(committed.friction_compensation.deadband_retract, rel=1e-6)
    else:
        ident = identify(plant_fmu(2), IdentificationSettings())
    betas = tuple(prov[channel]["beta"] for channel in ("translation", "rotation"))  # the gates' betas
    fresh = design_controller(ident, DesignSettings(beta=betas)).design_file
    z = np.exp(2j * np.pi * np.geomspace(0.05, 50.0, 60) * committed.Ts)

    def response(d):
        return np.array([d.C @ np.linalg.solve(zk * np.eye(d.n_states) - d.A, d.B) + d.D for zk in z])

    a, b = response(fresh), response(committed)
    assert a.shape == b.shape
    assert np.max(np.abs(a - b)) <= 0.02 * np.max(np.abs(b))


def test_fixed_beta_setting_designs_both_channels_at_the_given_betas(quick_identification, quick_design):
    """Reported, not enforced: a fixed beta below the iteration's own fails a gate (the paper's
    check or the margins), one above it passes both (the iteration's monotonicity assumption,
    tested on fresh syntheses)."""
    iterated = {name: quick_design.channel(name).iteration.beta for name in ("translation", "rotation")}
    betas = (0.7 * iterated["translation"], 1.3 * iterated["rotation"])
    design = design_controller(quick_identification, DesignSettings(beta=betas))
    for name, beta in zip(("translation", "rotation"), betas):
        it = design.channel(name).iteration
        assert it.beta == beta and it.limited_by == "fixed" and len(it.rows) == 1
    assert design.translation.iteration.rows[0].failed_gate in ("a", "b")
    assert design.rotation.iteration.rows[0].accepted
    assert design.loop_check.stable
    assert design.design_file.provenance["settings"]["beta"] == list(betas)
