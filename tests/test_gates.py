"""The design gates on constructed cases: the paper's rule (a), the margins (b), and the
identification's mask, order criterion and degenerate-fit flag that feed them."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from sprayboom.controller.gates import MarginRule, margin_check
from sprayboom.controller.mixed_sensitivity import mixed_sensitivity
from sprayboom.controller.robustness import PaperRule, SpikeRule, check_paper, check_ratios, robustness_check
from sprayboom.identification.fit import fit_rational
from sprayboom.identification.order import choose_order, degenerate_poles, order_table
from sprayboom.identification.frf import FRF, average_frf

N_LINES = 200
F_LINES = np.arange(1, N_LINES + 1) * 0.05  # 0.05-10 Hz
TWO_PI = 2.0 * math.pi


def _ratios(base: float = 0.5, n_exc: int = 4) -> dict[str, np.ndarray]:
    return {f"e{i}": np.full(N_LINES, base) for i in range(n_exc)}


# ---------------------------------------------------------------------------------------------
# gate (a): the paper's rule
# ---------------------------------------------------------------------------------------------


def test_a_run_in_one_excitation_does_not_gate_but_the_conservative_rule_counts_it():
    r = _ratios()
    r["e2"][60:75] = 1.6  # fifteen adjacent lines, one excitation: "due to the excitation signal"
    paper = check_paper(r, PaperRule())
    assert paper.verdict != "crossed" and paper.coincident.size == 0
    assert np.nanmax(paper.trend) < 1.0  # the median over the four stays at 0.5
    assert check_ratios(r, SpikeRule()).verdict == "crossed"


def test_coincident_crossings_within_one_line_are_caught():
    r = _ratios()
    r["e0"][100] = r["e1"][101] = r["e3"][99] = 1.3  # three excitations at neighbouring lines
    paper = check_paper(r, PaperRule())
    assert paper.verdict == "crossed"
    assert 100 in paper.coincident.tolist()
    # two excitations are not enough, and lines three apart do not coincide
    r2 = _ratios()
    r2["e0"][100] = r2["e1"][101] = 1.3
    r2["e3"][104] = 1.3
    assert check_paper(r2, PaperRule()).verdict != "crossed"


def test_a_trend_of_the_median_above_one_is_caught():
    r = _ratios()
    for name, level in zip(r, (1.3, 1.2, 1.1, 0.6)):  # three of four above 1 over 20 lines
        r[name][40:60] = level
    paper = check_paper(r, PaperRule())
    assert paper.verdict == "crossed"
    assert np.nanmax(paper.trend) == pytest.approx(1.15, rel=1e-9)  # median of 1.3, 1.2, 1.1, 0.6
    # a single line of the median above 1 is not a trend (the 7-line running median ignores it)
    r3 = _ratios()
    for name in r3:
        r3[name][80] = 1.5
    assert np.nanmax(check_paper(r3, PaperRule()).trend) < 1.0


def test_masked_lines_take_no_part_in_the_trend():
    r = _ratios()
    for name in ("e0", "e1", "e2"):
        r[name][120:130] = np.nan  # lines those excitations hardly drive
    r["e3"][120:130] = 3.0
    trend = check_paper(r, PaperRule()).trend
    assert np.all(trend[122:128] == 3.0)  # only e3 is left there: its value is the median
    r["e3"][120:130] = 0.5
    assert np.nanmax(check_paper(r, PaperRule()).trend) == pytest.approx(0.5)


# ---------------------------------------------------------------------------------------------
# gate (b): margins
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def synthesis(translation_plant, weight4):
    return mixed_sensitivity(translation_plant, weight4, 1.0)


def _measured(synthesis, factor=1.0):
    pj = np.asarray(synthesis.P(2j * math.pi * F_LINES)).ravel()
    return {f"e{i}": pj * factor for i in range(4)}


def test_margins_pass_on_the_model_itself(synthesis):
    """Measurements equal to the model: the smoothing leaves them alone, and the measured modulus
    margin is the model loop's on the lines."""
    check = margin_check(synthesis, F_LINES, _measured(synthesis), 10.0, 500.0, MarginRule(max_T_unmeasured=10.0))
    assert check.passed, check.reason
    k = np.asarray(ct.frequency_response(synthesis.K, TWO_PI * F_LINES).complex).ravel()
    on_lines = np.min(np.abs(1.0 + k * np.asarray(synthesis.P(2j * math.pi * F_LINES)).ravel()))
    assert check.worst_measured_modulus == pytest.approx(on_lines, rel=1e-9)
    assert check.model_modulus <= on_lines  # the model's is over all frequencies


def test_margins_fail_where_a_measured_loop_passes_close_to_minus_one(synthesis):
    """A plant with a phase error that brings one measured loop within 0.5 of -1."""
    f = F_LINES
    k = np.asarray(ct.frequency_response(synthesis.K, TWO_PI * f).complex).ravel()
    pj = np.asarray(synthesis.P(2j * math.pi * f)).ravel()
    loop = k * pj
    i = int(np.argmin(np.abs(np.abs(loop) - 1.0)))  # where |L| = 1: rotate that loop onto -0.8
    bad = dict(_measured(synthesis))
    bad["e2"] = pj * (-0.8 / loop[i])
    check = margin_check(synthesis, f, bad, 10.0, 500.0, MarginRule(max_T_unmeasured=10.0))
    assert not check.passed
    assert "measured modulus margin" in check.reason and "e2" in check.reason
    assert check.measured_modulus["e2"] < 0.5 <= check.measured_modulus["e0"]


def test_margins_fail_where_t_is_large_above_the_measured_band(synthesis):
    """|T| must stay below 0.5 beyond the highest excited frequency; moving that frequency down
    into the loop's bandwidth, where |T| is near 1, fails the gate."""
    check = margin_check(synthesis, F_LINES, _measured(synthesis), 0.2, 500.0, MarginRule())
    assert not check.passed and "unmeasured" in check.reason and check.T_unmeasured > 0.5


def test_a_model_error_of_three_fails_the_robustness_check(synthesis):
    """Gate (a) on a constructed bad design: every measurement three times the model where |T|
    is about 1."""
    chk = robustness_check(synthesis, F_LINES, _measured(synthesis, 3.0))
    assert chk.verdict == "crossed" and chk.max_median_trend > 1.0


# ---------------------------------------------------------------------------------------------
# identification: the low-power mask, the order criterion, degenerate fits
# ---------------------------------------------------------------------------------------------


def _member(name, values, x_power):
    lines = np.arange(1, 6)
    return FRF(name, lines, np.asarray(values, complex), np.zeros(5), n_periods=15, fs_hz=100.0, n_per_period=200,
               x_mean=np.sqrt(np.asarray(x_power, float)))


def test_frf_eva_leaves_a_members_low_power_line_out():
    """Line 3 of member c carries 3 % of its mean line power and a wild value: with the mask it
    takes no part in the mean there; without the mask it pulls the mean."""
    a = _member("a", [1, 1, 1, 1, 1], [1, 1, 1, 1, 1])
    b = _member("b", [1, 1, 1.2, 1, 1], [1, 1, 1, 1, 1])
    c = _member("c", [1, 1, 36.0, 1, 1], [1, 1, 0.03, 1, 1])
    d = _member("d", [1, 1, 0.8, 1, 1], [1, 1, 1, 1, 1])
    masked = average_frf([a, b, c, d], min_power=0.1)
    assert masked.frf.values[2] == pytest.approx(1.0)  # (1 + 1.2 + 0.8) / 3
    assert masked.n_members[2] == 3 and masked.n_members[0] == 4
    assert average_frf([a, b, c, d]).frf.values[2] == pytest.approx(39.0 / 4)


def _system(order: int):
    """Accelerometer-like FRF (two zeros at 0) of a known stable system of the given order."""
    pairs = {4: [(0.7, 0.05), (3.0, 0.2)], 6: [(0.7, 0.05), (1.5, 0.03), (4.0, 0.3)]}[order]
    poles = [p for f, z in pairs for p in (complex(-z * TWO_PI * f, TWO_PI * f * math.sqrt(1 - z * z)),
                                         complex(-z * TWO_PI * f, -TWO_PI * f * math.sqrt(1 - z * z)))]
    zeros = [-TWO_PI * 2.0] + ([] if order == 4 else [complex(-0.3 * TWO_PI, TWO_PI * 1.2),
                                                       complex(-0.3 * TWO_PI, -TWO_PI * 1.2)])
    num = np.concatenate([np.real(np.poly(zeros)), [0.0, 0.0]])
    den = np.real(np.poly(poles))
    s = 2j * math.pi * F_LINES
    return np.polyval(num, s) / np.polyval(den, s)


@pytest.mark.parametrize("order", [4, 6])
def test_mdl_picks_the_true_order_of_a_noisy_synthetic_system(order):
    rng = np.random.default_rng(7)
    g = _system(order)
    std = 0.03 * np.abs(g)
    noisy = g + std * (rng.standard_normal(g.size) + 1j * rng.standard_normal(g.size)) / math.sqrt(2)
    rows = order_table(F_LINES, noisy, orders=range(2, 9), excited_band_hz=(0.05, 10.0), weights=1.0 / std)
    assert choose_order(rows).order == order


def test_degenerate_poles_are_flagged():
    """A fit of a second-order system at order 4 on noise-free data has to put its spare poles
    somewhere; poles beyond 10x the top or below 0.1x the bottom of the band are flagged, and a
    fit with only in-band poles is not."""
    s = 2j * math.pi * F_LINES
    g = s**2 / (s**2 + 2 * 0.1 * TWO_PI * 1.0 * s + (TWO_PI * 1.0) ** 2)
    good = fit_rational(F_LINES, g, 2)
    assert degenerate_poles(good, (0.05, 10.0)).size == 0
    from dataclasses import replace
    far = replace(good, poles=np.concatenate([good.poles, [-TWO_PI * 5e3, -TWO_PI * 1e-4]]))
    flagged = degenerate_poles(far, (0.05, 10.0))
    assert sorted(np.abs(flagged) / TWO_PI) == pytest.approx([1e-4, 5e3])
