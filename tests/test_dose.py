"""The spray deposit model against analytic results, and ``sprayboom dose`` (synthetic results,
no FMU).

Analytic references (derivations in studies/dose.py): a nozzle at ground position
``v t + A sin(w t)`` lays ``D / D0 = 1 / (1 + eps cos(w t))``, ``eps = w A / v``, at the ground it
passes at phase ``w t``; over whole periods its CV is ``sqrt((1 - eps^2)^(-1/2) - 1)``. A yaw
``Psi sin(w t)`` gives each nozzle ``eps(y) = w Psi |y| / v``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmpy.util import write_csv

from sprayboom.plant.arm_modes import mode_shape
from sprayboom.reporting.dose import HEADLINE, comparison_document, comparison_table, dose_figure, write_dose
from sprayboom import cli
from sprayboom.studies.dose import (DEFLECTION_COLUMNS, REQUIRED_COLUMNS, DoseError, DoseSettings, analyse_dose, compare_dose,
                                    nozzle_motion, static_pattern, transverse_weights)
from tests.test_cli import one_error_line

V = 5.0 / 3.6  # the rough track's speed [m/s]
R_TIP = 6.0  # y_hinge + L_arm of the default plant [m]


def synthetic(duration_s=40.0, dt=1e-3, x=None, psi=None, defl_left=None, defl_right=None, modes=None):
    """A result with the dose's columns from functions of time: frame surge ``x(t)`` [m], yaw
    ``psi(t)`` [rad], and the tips' deflection from the frame line (``defl_*``, [m]);
    ``modes`` = {"BoomPlant.defl1_left": f(t), ...} adds the modal columns."""
    t = np.arange(0.0, duration_s + dt / 2, dt)
    zero = np.zeros_like(t)
    xf = x(t) if x else zero
    ps = psi(t) if psi else zero
    dl = defl_left(t) if defl_left else zero
    dr = defl_right(t) if defl_right else zero
    names = list(REQUIRED_COLUMNS) + list(modes or {})
    out = np.zeros(t.size, dtype=[(n, float) for n in names])
    out["time"], out["BoomPlant.x_frame"], out["BoomPlant.psi_frame"] = t, xf, ps
    out["BoomPlant.tip_left"] = xf - R_TIP * ps + dl
    out["BoomPlant.tip_right"] = xf + R_TIP * ps + dr
    for name, f in (modes or {}).items():
        out[name] = f(t)
    return out


def sine(amplitude, f_hz, phase=0.0):
    return lambda t: amplitude * np.sin(2 * np.pi * f_hz * t + phase)


def analytic_cv(eps):
    return math.sqrt(1 / math.sqrt(1 - eps**2) - 1)


def cell_centres(dep):
    return 0.5 * (dep.x_edges[:-1] + dep.x_edges[1:])


NO_SETTLE = DoseSettings(settle_s=0.0)
LINE_FOOTPRINT = DoseSettings(settle_s=0.0, depth_angle_deg=0.0)


def test_the_default_boom_has_24_nozzles_and_a_110_degree_footprint():
    s = DoseSettings()
    assert s.n_nozzles == 24 and s.boom_width_m == pytest.approx(12.0)
    np.testing.assert_allclose(s.nozzle_positions()[[0, 11, 12, 23]], [-5.75, -0.25, 0.25, 5.75])
    assert s.footprint_width_m == pytest.approx(2 * 0.5 * math.tan(math.radians(55)))
    _, weights = transverse_weights(s)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=1e-12)  # every nozzle's flow lands on the boom width


def test_static_pattern_is_the_overlapped_triangles():
    """The static pattern against an independent sum of triangles of an endless row of nozzles
    (the folded tails equal the neighbouring pass's nozzles), averaged over the 2.5 cm cells."""
    s = DoseSettings()
    assert s.dy_m == pytest.approx(0.025)
    pattern = static_pattern(s)
    half = s.footprint_width_m / 2
    y = np.arange(-6.0, 6.0, 1e-4) + 5e-5  # 0.1 mm samples, 250 per cell
    row = np.arange(-40, 40) * 0.5 + 0.25
    density = sum(np.clip(1 - np.abs(y - yk) / half, 0, None) / half for yk in row)
    expected = density.reshape(-1, 250).mean(axis=1) * s.nozzle_spacing_m
    np.testing.assert_allclose(pattern.ratio, expected, atol=1e-6)
    assert pattern.cv == pytest.approx(np.std(expected) / np.mean(expected), rel=1e-5)
    assert 0.05 < pattern.cv < 0.08  # 1.43 m triangles at 0.5 m: 2.86 overlaps, not a whole number


def test_a_boom_at_rest_gives_no_longitudinal_variation_and_the_static_transverse_cv():
    m = analyse_dose(synthetic(20.0), V, NO_SETTLE).metrics
    static = static_pattern(NO_SETTLE)
    assert m.cv_longitudinal < 1e-9 and max(m.cv_lanes) < 1e-9
    assert m.cv_transverse == pytest.approx(static.cv, rel=1e-9)
    assert m.cv_overall == pytest.approx(static.cv, rel=1e-9)
    assert m.min_ratio == pytest.approx(static.ratio.min()) and m.max_ratio == pytest.approx(static.ratio.max())
    assert m.within_10 == pytest.approx(np.mean(np.abs(static.ratio - 1) <= 0.1))
    assert m.mean_ratio == pytest.approx(1.0, abs=1e-9)
    # the evaluated ground: the boom travels 20 s x v, less the footprint's depth at either end
    assert m.evaluated_m == pytest.approx(20.0 * V - NO_SETTLE.footprint_depth_m, abs=2 * NO_SETTLE.dx_m)


@pytest.mark.parametrize("amplitude_m, f_hz", [(0.02, 1.5), (0.05, 0.8)])
def test_a_rigid_fore_aft_sinusoid_gives_the_analytic_deposit(amplitude_m, f_hz):
    w = 2 * np.pi * f_hz
    eps = w * amplitude_m / V
    dep = analyse_dose(synthetic(40.0, x=sine(amplitude_m, f_hz)), V, LINE_FOOTPRINT).deposit
    x = cell_centres(dep)
    t = x / V
    for _ in range(30):  # Newton: the time at which the nozzles pass x (v t + A sin(w t) = x)
        t -= (V * t + amplitude_m * np.sin(w * t) - x) / (V + amplitude_m * w * np.cos(w * t))
    expected = 1 / (1 + eps * np.cos(w * t))
    for lane in dep.lanes():  # every lane sees the same motion
        np.testing.assert_allclose(lane, expected, atol=1e-3)
    m = analyse_dose(synthetic(40.0, x=sine(amplitude_m, f_hz)), V, LINE_FOOTPRINT).metrics
    assert m.cv_longitudinal == pytest.approx(analytic_cv(eps), rel=0.01)
    assert max(m.cv_lanes) - min(m.cv_lanes) < 1e-6
    static = static_pattern(LINE_FOOTPRINT).ratio  # the deposit is the static pattern times the profile
    assert m.min_ratio == pytest.approx(static.min() / (1 + eps), rel=2e-3)
    assert m.max_ratio == pytest.approx(static.max() / (1 - eps), rel=2e-3)


def test_the_footprint_depth_filters_the_deposit_as_a_box():
    """A box of depth D along the track scales the first harmonic of a wavelength lambda = v / f
    by sinc(D / lambda); the default 8.7 cm costs a 1.5 Hz motion at 5 km/h 1.5 % of its CV."""
    f_hz, amplitude_m = 1.5, 0.02
    eps = 2 * np.pi * f_hz * amplitude_m / V
    m = analyse_dose(synthetic(40.0, x=sine(amplitude_m, f_hz)), V, NO_SETTLE).metrics
    depth = NO_SETTLE.footprint_depth_m
    assert depth == pytest.approx(0.0875, abs=1e-4)
    assert m.cv_longitudinal == pytest.approx(analytic_cv(eps) * np.sinc(depth * f_hz / V), rel=0.01)
    assert m.cv_longitudinal < 0.99 * analytic_cv(eps)


def test_a_yaw_oscillation_gives_a_cv_growing_with_the_distance_from_the_centre():
    """Prediction: a nozzle at y moves by -y Psi sin(w t), eps(y) = w Psi |y| / v. A lane's
    deposit mixes its neighbours' (the static pattern's shares), which are in phase on one side
    of the centre and in antiphase across it, so a lane's CV is that of the share-weighted mean
    nozzle position: y_j itself for inner lanes (symmetric overlap), a little inboard for the
    tip lanes (their folded tails), ~0 where the sides cancel."""
    s = LINE_FOOTPRINT
    psi_amp, f_hz = 2e-3, 1.5
    m = analyse_dose(synthetic(40.0, psi=sine(psi_amp, f_hz)), V, s).metrics
    _, weights = transverse_weights(s)
    share = weights.reshape(s.n_nozzles, s.n_nozzles, s.cells_per_lane).sum(axis=2)  # (nozzle, lane)
    y_eff = (share * s.nozzle_positions()[:, None]).sum(axis=0) / share.sum(axis=0)
    predicted = [analytic_cv(2 * np.pi * f_hz * psi_amp * abs(y) / V) for y in y_eff]
    np.testing.assert_allclose(m.cv_lanes, predicted, rtol=0.01, atol=2e-5)
    lanes = np.array(m.cv_lanes)
    assert np.all(np.diff(lanes[12:]) > 0) and np.all(np.diff(lanes[:12]) < 0)  # grows outward, both sides
    assert lanes[-1] / lanes[13] == pytest.approx(y_eff[-1] / 0.75, rel=0.01)  # linear in |y|
    np.testing.assert_allclose(y_eff[2:-2], s.nozzle_positions()[2:-2], atol=1e-12)
    assert 5.6 < y_eff[-1] < 5.75


def rough_motion():
    """Frame surge, yaw and both arms' deflections at several frequencies (a tip amplitude of
    about 4 cm; eps up to about 0.45)."""
    return dict(x=lambda t: sine(0.006, 0.7)(t) + sine(0.003, 2.3, 1.0)(t),
                psi=lambda t: sine(1.5e-3, 0.45, 0.3)(t) + sine(0.5e-3, 1.6, 2.0)(t),
                defl_left=lambda t: sine(0.03, 1.5, 0.5)(t) + sine(0.006, 3.1)(t),
                defl_right=lambda t: sine(0.025, 1.45, 2.5)(t) + sine(0.005, 2.9, 1.0)(t))


def test_halving_the_grid_spacing_changes_the_cv_by_less_than_one_percent():
    result = synthetic(40.0, **rough_motion())
    coarse = analyse_dose(result, V, NO_SETTLE).metrics
    fine = analyse_dose(result, V, DoseSettings(settle_s=0.0, dx_m=0.01, cells_per_lane=40)).metrics
    assert coarse.cv_longitudinal > 0.05  # a real variation, not a trivial one
    assert fine.cv_longitudinal == pytest.approx(coarse.cv_longitudinal, rel=0.01)
    assert fine.cv_overall == pytest.approx(coarse.cv_overall, rel=0.01)
    np.testing.assert_allclose(fine.cv_lanes, coarse.cv_lanes, rtol=0.01)
    assert fine.cv_transverse_static == pytest.approx(coarse.cv_transverse_static, rel=0.01)


def test_backward_nozzle_motion_sprays_the_same_ground_again():
    """eps = w A / v = 1.9: the nozzles run backward for part of each period. The deposit of a cell
    is then the flow times the time the nozzle spends over it, summed over all passes: checked
    against that occupancy time counted on a 100x finer time grid. Dividing by the ground speed
    instead would give negative doses."""
    amplitude_m, f_hz, v = 0.3, 1.0, 1.0
    w = 2 * np.pi * f_hz
    result = synthetic(30.0, x=sine(amplitude_m, f_hz))
    assert np.min(v + np.gradient(result["BoomPlant.x_frame"], result["time"])) < -0.8
    a = analyse_dose(result, v, LINE_FOOTPRINT)
    lane = a.deposit.lanes()[5]
    t = np.arange(0.0, 30.0, 1e-5) + 5e-6
    ground = v * t + amplitude_m * np.sin(w * t)
    edges = a.deposit.x_edges
    occupancy = np.histogram(ground, bins=edges)[0] * 1e-5  # [s] per cell
    expected = occupancy * v / LINE_FOOTPRINT.dx_m  # Q occupancy / dx over D0 = Q / v (per metre of lane)
    np.testing.assert_allclose(lane, expected, rtol=0.01, atol=0.01)
    m = a.metrics
    assert m.min_ratio > 0.2 and m.max_ratio > 4  # the turning points pile up spray
    periods = int(lane.size * LINE_FOOTPRINT.dx_m * f_hz / v)  # whole wavelengths of v / f = 1 m, 50 cells each
    assert lane[:periods * 50].mean() == pytest.approx(1.0, abs=1e-3)  # the flow is conserved


def test_nozzle_positions_follow_surge_yaw_and_the_arm_mode_shapes():
    s = NO_SETTLE
    y = s.nozzle_positions()
    xi = np.clip((np.abs(y) - s.y_hinge_m) / s.arm_length_m, 0, None)
    on_arm = np.abs(y) > s.y_hinge_m
    # yaw counter-clockwise: the left (y > 0) side moves back
    _, x, modal = nozzle_motion(synthetic(1.0, x=lambda t: 0.01 + 0 * t, psi=lambda t: 1e-3 + 0 * t), s)
    assert not modal
    np.testing.assert_allclose(x[0], 0.01 - y * 1e-3, atol=1e-15)
    # without the modal columns: the tip's deflection along the first mode shape
    _, x, _ = nozzle_motion(synthetic(1.0, defl_left=lambda t: 0.02 + 0 * t), s)
    np.testing.assert_allclose(x[0], np.where(y > s.y_hinge_m, 0.02 * mode_shape(1, xi), 0.0), atol=1e-15)
    # with them: each mode with its own shape, the tip columns then unused for the arms
    modes = {n: (lambda t, n=n: (0.01 if n.endswith("defl2_right") else 0.0) + 0 * t) for n in DEFLECTION_COLUMNS}
    _, x, modal = nozzle_motion(synthetic(1.0, defl_right=lambda t: 0.01 + 0 * t, modes=modes), s)
    assert modal
    np.testing.assert_allclose(x[0], np.where(on_arm & (y < 0), 0.01 * mode_shape(2, xi), 0.0), atol=1e-15)


def test_compare_dose_gives_the_reduction_of_the_longitudinal_cv():
    off = synthetic(40.0, x=sine(0.02, 1.2))
    on = synthetic(40.0, x=sine(0.01, 1.2))
    c = compare_dose(off, on, V, LINE_FOOTPRINT)
    eps = 2 * np.pi * 1.2 * 0.02 / V
    assert c.off.cv_longitudinal == pytest.approx(analytic_cv(eps), rel=0.01)
    assert c.cv_reduction == pytest.approx(analytic_cv(eps) / analytic_cv(eps / 2), rel=0.01)
    doc = json.loads(json.dumps(comparison_document(c)))
    assert doc["cv_reduction"] == pytest.approx(c.cv_reduction) and set(HEADLINE) <= set(doc["off"])
    table = comparison_table([("rough", c)])
    assert table.splitlines()[0].startswith("| track | longitudinal CV off / on [%]")
    assert f"{c.cv_reduction:.2f}" in table


def test_missing_and_inconsistent_inputs_name_what_is_wrong():
    full = synthetic(2.0)
    with pytest.raises(DoseError, match="no column 'BoomPlant.psi_frame'"):
        analyse_dose(full[[n for n in full.dtype.names if n != "BoomPlant.psi_frame"]], V, NO_SETTLE)
    partial = synthetic(2.0, modes={"BoomPlant.defl1_left": lambda t: 0 * t})
    with pytest.raises(DoseError, match="no column 'BoomPlant.defl2_left'"):
        analyse_dose(partial, V, NO_SETTLE)
    with pytest.raises(DoseError, match=r"speed \[m/s\] must be a positive finite number"):
        analyse_dose(full, 0.0, NO_SETTLE)
    with pytest.raises(DoseError, match="too short"):
        analyse_dose(synthetic(0.05), V, NO_SETTLE)
    with pytest.raises(DoseError, match="nozzle_spacing_m must be a positive finite number"):
        DoseSettings(nozzle_spacing_m=-0.5)
    with pytest.raises(DoseError, match="fan_angle_deg"):
        DoseSettings(fan_angle_deg=180)


def write_result(path, result):
    write_csv(str(path), result)
    return path


def test_the_cli_names_a_missing_column_in_one_line(tmp_path, capsys):
    full = synthetic(2.0)
    path = write_result(tmp_path / "result.csv", full[[n for n in full.dtype.names if n != "BoomPlant.tip_right"]])
    out = tmp_path / "dose"
    assert cli.main(["dose", str(path), "--speed", "1.3889", "--out", str(out)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("sprayboom: error:") and str(path) in line and "'BoomPlant.tip_right'" in line
    assert not out.exists()  # refused before anything was written
    assert cli.main(["dose", str(tmp_path / "none.csv"), "--speed", "1.3889", "--out", str(out)]) == 1
    assert "does not exist" in one_error_line(capsys.readouterr().err)


def test_the_cli_refuses_a_speed_that_disagrees_with_the_track(tmp_path, capsys):
    base = synthetic(2.0)
    result = np.zeros(base.size, dtype=base.dtype.descr + [("Track.distance", float)])
    for n in base.dtype.names:
        result[n] = base[n]
    result["Track.distance"] = 12.0 / 3.6 * base["time"]
    path = write_result(tmp_path / "result.csv", result)
    assert cli.main(["dose", str(path), "--speed", "1.3889", "--out", str(tmp_path / "d"), "--settle", "0"]) == 1
    assert "Track.distance advances at 3.333 m/s" in one_error_line(capsys.readouterr().err)


def test_the_cli_help_lists_the_columns_and_the_approximation(capsys):
    with pytest.raises(SystemExit):
        cli.main(["dose", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in REQUIRED_COLUMNS + DEFLECTION_COLUMNS:
        assert name in text
    assert "first mode shape" in text and "Optional" in text


def test_the_cli_writes_dose_json_and_png(tmp_path, capsys):
    path = write_result(tmp_path / "result.csv", synthetic(20.0, x=sine(0.02, 1.5)))
    assert cli.main(["dose", str(path), "--speed", str(V), "--out", str(tmp_path / "d"), "--settle", "0",
                     "--height", "0.6", "--angle", "80"]) == 0
    assert "longitudinal CV" in capsys.readouterr().out
    doc = json.loads((tmp_path / "d" / "dose.json").read_text())
    assert set(HEADLINE) <= set(doc) and len(doc["cv_lanes"]) == 24
    assert 0 <= doc["within_10"] <= doc["within_20"] <= 1 and doc["min_ratio"] < 1 < doc["max_ratio"]
    assert doc["sprayer"]["footprint_width_m"] == pytest.approx(2 * 0.6 * math.tan(math.radians(40)))
    assert doc["cv_transverse_static"] == pytest.approx(static_pattern(DoseSettings(height_m=0.6,
                                                                                    fan_angle_deg=80)).cv)
    assert (tmp_path / "d" / "dose.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_figure_shows_the_deposit_map_and_a_tip_lane_profile(tmp_path):
    a = analyse_dose(synthetic(20.0, **rough_motion()), V, NO_SETTLE)
    fig = dose_figure(a)
    heat, profile, colorbar = fig.axes
    assert heat.get_title().startswith("Spray deposit / intended dose")
    assert f"longitudinal CV {100 * a.metrics.cv_longitudinal:.1f} %" in heat.get_title()
    assert heat.get_ylabel() == "across the boom y [m] (left +)"
    image = heat.get_images()[0]
    assert image.get_array().shape == a.deposit.ratio.shape
    assert colorbar.get_ylabel() == "dose / intended dose"
    assert profile.get_title().startswith("Longitudinal profile of the left tip lane (y = 5.50 to 6.00 m)")
    assert profile.get_xlabel() == "along the track x [m]" and profile.get_ylabel() == "dose / intended dose"
    tip_line = profile.get_lines()[0]
    np.testing.assert_allclose(tip_line.get_ydata(), a.deposit.lanes()[-1])
    labels = [t.get_text() for t in profile.get_legend().get_texts()]
    assert labels[0] == f"left tip lane, CV {100 * a.metrics.cv_lanes[-1]:.1f} %"
    assert [p.name for p in write_dose(a, tmp_path)] == ["dose.json", "dose.png"]
