"""The identification pipeline on the plant FMU: exact on a linear configuration, distortion
that grows with friction, the decoupling measure, the model file and the command line."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from sprayboom.identification.identify import identify
from sprayboom.plant.parameters import linear_configuration
from sprayboom.plant.simulate import simulate_plant
from sprayboom.reporting.files import write_json
from sprayboom.reporting.identification import identification_figure, model_document
from sprayboom.cli import main as cli_main


@pytest.fixture(scope="module")
def linear_identification(plant_fmu, quick_settings):
    return identify(plant_fmu(2), quick_settings, linear_configuration())


@pytest.fixture(scope="module")
def default_identification(quick_identification):
    return quick_identification


def single_sine_frf(fmu, f_hz: float, mode: str, parameters) -> complex:
    """sigma/v of the FMU measured with one small sine, on integer periods in steady state."""
    fs, periods, settle = 1000.0, 10, 20.0
    t = np.arange(0.0, settle + periods / f_hz, 1.0 / fs)
    e = 1e-3 * np.sin(2 * np.pi * f_hz * t)
    u = {"u_left": e, "u_right": e} if mode == "common" else {"u_left": -e, "u_right": e}
    r = simulate_plant(fmu, t, u, parameters, outputs=["a_left", "a_right"])
    steady = t >= settle
    n = int(round(periods * fs / f_hz))
    basis = np.exp(-2j * np.pi * f_hz * t[steady][:n])
    if mode == "common":
        sigma, v = (r["a_left"] + r["a_right"]) / np.sqrt(2), np.sqrt(2) * e
    else:
        sigma, v = (r["a_right"] - r["a_left"]) / np.sqrt(2), np.sqrt(2) * e
    return np.sum(sigma[steady][:n] * basis) / np.sum(v[steady][:n] * basis)


@pytest.mark.parametrize("channel, mode", [("translation", "common"), ("rotation", "differential")])
def test_frf_eva_of_the_linear_configuration_matches_single_sines(linear_identification, plant_fmu, channel, mode):
    average = linear_identification.channel(channel).average
    for f_hz in (0.5, 2.0, 5.0):  # lines of the 10 s period
        k = int(np.argmin(np.abs(average.frequencies_hz - f_hz)))
        assert average.frequencies_hz[k] == pytest.approx(f_hz)
        measured = single_sine_frf(plant_fmu(2), f_hz, mode, linear_configuration())
        assert abs(average.frf.values[k] / measured - 1) < 0.01, (channel, f_hz)
    # a linear plant: the four excitations agree but for what is left of the transients
    assert linear_identification.channel(channel).spread_median() < 1e-3


@pytest.mark.slow
def test_more_coulomb_friction_widens_the_spread_of_the_four_frfs(default_identification, plant_fmu, quick_settings):
    # 300 N (the upper half of DESIGN's 150-400 N): at 400 N the seals stick and slip so much that
    # the periods of these short experiments no longer repeat within the steady test's 5 %
    rough = identify(plant_fmu(2), replace(quick_settings, n_extra_periods=4), {"F_coulomb": 300.0})
    band = (0.3, 5.0)
    for channel in ("translation", "rotation"):
        nominal = default_identification.channel(channel).spread_median(band)
        more = rough.channel(channel).spread_median(band)
        print(f"\n{channel}: FRF_EV spread (median {band[0]}-{band[1]} Hz) {nominal:.3f} at 200 N, "
              f"{more:.3f} at 300 N")
        assert more > nominal
    assert rough.translation.spread_median(band) > 1.1 * default_identification.translation.spread_median(band)


@pytest.mark.slow
def test_decoupling_measure(default_identification, linear_identification, plant_fmu, quick_settings):
    """The plant is mirror-symmetric, so U^T G V is diagonal for its linear part: what the
    off-diagonal terms show is the nonlinear distortion (the area asymmetry's rectification
    makes a differential command push the frame on average), smaller than the distortion
    spread of the diagonal channels themselves. A real asymmetry (the frame's centre of mass
    off-centre) shows as a larger, systematic ratio."""
    band = (0.3, 5.0)
    assert linear_identification.decoupling_ratio(band) < 1e-6
    ratio = default_identification.decoupling_ratio(band)
    spread = min(default_identification.translation.spread_median(band),
                 default_identification.rotation.spread_median(band))
    print(f"\ndecoupling ratio (median {band[0]}-{band[1]} Hz): {ratio:.3f}; diagonal spread {spread:.3f}")
    assert ratio < spread
    offset = identify(plant_fmu(2), quick_settings, {**linear_configuration(), "y_cg_frame": 0.3, "m_frame": 60.0})
    assert offset.decoupling_ratio(band) > 0.02


def test_fits_are_stable_and_follow_frf_eva_of_the_linear_configuration(linear_identification):
    for channel, paper in (("translation", 5), ("rotation", 4)):
        ch = linear_identification.channel(channel)
        assert ch.paper_order == paper and ch.fit.stable
        chosen = next(r for r in ch.orders if r.order == ch.fit.order)
        assert not chosen.degenerate and chosen.mdl == min(r.mdl for r in ch.orders if r.stable and not r.degenerate)
        assert np.all(ch.fit.numerator[-2:] == 0.0)  # acceleration: s^2 times position
        errors = {row.order: row.fit_error for row in ch.orders}
        print(f"\n{channel} order table (linear configuration): "
              + ", ".join(f"{k}: {v:.3f}" for k, v in errors.items()))
        assert min(errors.values()) < 0.05  # with enough order the fit reaches the exact FRF
    assert linear_identification.translation.fit.fit_error < 0.05


def test_model_file_and_figure(default_identification, tmp_path):
    path = write_json(tmp_path / "model.json", model_document(default_identification))
    doc = json.loads(path.read_text())
    assert doc["format"] == "sprayboom-identified-model"
    for channel in ("translation", "rotation"):
        entry = doc["channels"][channel]
        assert len(entry["denominator"]) == entry["order"] + 1 and entry["stable"]
        assert len(entry["frf_ev"]) == 4 and len(entry["frf_eva"]) == len(entry["frequencies_hz"])
    assert doc["plant_parameters"]["F_coulomb"] == 200.0 and "fmpy" in doc["software"]
    assert doc["settings"]["period_s"] == 10.0
    fig = identification_figure(default_identification)
    assert "Identification on the plant FMU" in fig._suptitle.get_text()
    magnitude = [fig.axes[0], fig.axes[1]]
    assert "sigma = U^T a over v = V^T u" in fig._suptitle.get_text()
    for ax, channel in zip(magnitude, ("translation", "rotation")):
        assert ax.get_title().startswith(f"{channel} (") and "relative fit error" in ax.get_title()
        assert ax.get_ylabel() == "acceleration per setpoint [m/s2 per m]"
        labels = [line.get_label() for line in ax.get_lines()]
        order = default_identification.channel(channel).fit.order
        assert labels == ["FRF_EV, periodic random", "FRF_EV, swept sine", "FRF_EV, random-phase multisine",
                          "FRF_EV, Schroeder multisine", "FRF_EVa (their mean)", f"fitted model, order {order}"]
        band = default_identification.settings.fit_band_hz
        spans = [p for p in ax.patches if p.get_label().startswith("fitted band")]
        assert len(spans) == 1 and spans[0].get_label() == f"fitted band {band[0]:g}-{band[1]:g} Hz"
    phase = fig.axes[2]
    assert phase.get_ylabel() == "phase, unwrapped [deg]" and phase.get_xlabel() == "frequency [Hz]"
    drawn = phase.get_lines()[4].get_ydata()  # FRF_EVa's phase: unwrapped, no jumps of 360 degrees
    steps = np.abs(np.diff(drawn[np.isfinite(drawn)]))
    assert steps.max() < 180.0


def test_identify_command_line(plant_fmu, tmp_path, capsys):
    assert cli_main(["identify", "--out", str(tmp_path), "--fmu", str(plant_fmu(2)), "--period-s", "10",
                     "--periods", "3", "--band", "0.2", "10", "--set", "F_coulomb=150"]) == 0
    out = capsys.readouterr().out
    assert "| translation | " in out and "| rotation | " in out and "Decoupling ratio" in out
    for name in ("identified_model.json", "identification.png", "identification.md"):
        assert (tmp_path / name).is_file()
    assert json.loads((tmp_path / "identified_model.json").read_text())["plant_parameters"]["F_coulomb"] == 150.0
