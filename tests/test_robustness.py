"""Tests of sprayboom.controller.robustness: the spike rule, the beta iteration, and Fig. 4 (sprayboom.reporting.design)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from sprayboom.controller.mixed_sensitivity import mixed_sensitivity
from sprayboom.controller.beta_iteration import beta_iteration, fixed_beta, iteration_table_markdown
from sprayboom.controller.robustness import SpikeRule, check_ratios, longest_run, multiplicative_error, robustness_check
from sprayboom.reporting.design import robustness_figure

TWO_PI = 2 * math.pi
N_LINES = 400
F_LINES = np.arange(1, N_LINES + 1) * 0.05  # 0.05 ... 20 Hz


def synthetic_frfs(P: ct.TransferFunction, seed: int = 1) -> dict[str, np.ndarray]:
    """FRF_i = P (1 + delta_i): a structured band-pass bump at 6 Hz (peak 1.5-1.95, i.e. a
    systematic model error spanning ~20 lines), complex noise of rms 0.04 and three isolated
    +4 spikes per excitation at random lines."""
    rng = np.random.default_rng(seed)
    sj = 2j * math.pi * F_LINES
    wb, zb = TWO_PI * 6.0, 0.15
    bump = 1.5 * (2 * zb * wb * sj) / (sj**2 + 2 * zb * wb * sj + wb**2)
    Pj = np.asarray(P(sj)).ravel()
    out = {}
    for i, name in enumerate(["periodic random", "swept sine", "multisine 1", "multisine 2"]):
        d = bump * (1 + 0.1 * i) + 0.03 * (rng.standard_normal(N_LINES)
                                          + 1j * rng.standard_normal(N_LINES))
        d[rng.choice(N_LINES, 3, replace=False)] += 4.0
        out[name] = Pj * (1 + d)
    return out


# ---------------------------------------------------------------------------------------------
# spike rule
# ---------------------------------------------------------------------------------------------


def _ratios(n_exc: int = 4, base: float = 0.6) -> dict[str, np.ndarray]:
    return {f"e{i}": np.full(N_LINES, base) for i in range(n_exc)}


def test_longest_run():
    assert longest_run(np.array([0, 1, 1, 0, 1, 1, 1, 0], bool)) == 3
    assert longest_run(np.zeros(5, bool)) == 0
    assert longest_run(np.ones(4, bool)) == 4


def test_isolated_single_line_spike_does_not_count():
    r = _ratios()
    r["e0"][100] = 5.0
    r["e1"][250] = 3.0
    o = check_ratios(r)
    stats, coincident, max_ratio, verdict = o.stats, o.coincident, o.max_ratio, o.verdict
    assert verdict == "robust"
    assert stats[0].n_cross == 1 and stats[0].longest_run == 1
    assert max_ratio == 5.0 and coincident.size == 0


def test_two_adjacent_lines_tolerated_three_count():
    r = _ratios()
    r["e2"][200:202] = 1.2
    assert check_ratios(r).verdict == "robust"
    r["e2"][202] = 1.01
    o = check_ratios(r)
    stats, verdict = o.stats, o.verdict
    assert verdict == "crossed"
    assert stats[2].run_rule and stats[2].longest_run == 3


def test_scattered_share_above_a_stated_share_counts_when_asked_for():
    rule = SpikeRule(max_share=0.05)
    r = _ratios()
    lines = np.arange(0, N_LINES, 19)  # 22 isolated lines = 5.5 % of 400
    r["e3"][lines] = 2.0
    o = check_ratios(r, rule)
    stats, verdict = o.stats, o.verdict
    assert stats[3].longest_run == 1
    assert stats[3].share == pytest.approx(lines.size / N_LINES)
    assert stats[3].share_rule and verdict == "crossed"
    assert check_ratios(r).verdict == "robust"  # the default rule has no share cap: isolated spikes
    r["e3"][:] = 0.6
    r["e3"][lines[:20]] = 2.0  # exactly 5 %: not more than the share
    assert check_ratios(r, rule).verdict == "robust"


def test_trend_above_the_bound_counts_even_without_a_run():
    r = _ratios()
    r["e1"][200:242:3] = 1.5  # every third line: at most 3 of 7 neighbours cross
    o = check_ratios(r)
    stats, verdict = o.stats, o.verdict
    assert stats[1].longest_run == 1 and not stats[1].trend_rule and verdict == "robust"
    r = _ratios()
    r["e1"][200:242:2] = 1.5  # every other line: 4 of 7 cross, the running median crosses
    o = check_ratios(r)
    stats, verdict = o.stats, o.verdict
    assert stats[1].longest_run == 1 and not stats[1].run_rule
    assert stats[1].trend_rule and verdict == "crossed"


def test_coincident_single_lines_count():
    r = _ratios()
    for k in ("e0", "e1", "e2"):
        r[k][123] = 1.5  # the same line in three excitations: not random
    o = check_ratios(r)
    stats, coincident, verdict = o.stats, o.coincident, o.verdict
    assert list(coincident) == [123] and verdict == "crossed"
    assert check_ratios(r, SpikeRule(min_coincident=None)).verdict == "robust"


def test_far_below_detected():
    assert check_ratios(_ratios(base=0.3)).verdict == "far_below"
    r = _ratios(base=0.3)
    r["e1"][10] = 0.55  # one spike above the margin leaves the trend far below
    assert check_ratios(r).verdict == "far_below"
    r["e1"][10:20] = 0.55  # a band above the margin: merely robust
    assert check_ratios(r).verdict == "robust"


def test_nan_lines_are_ignored():
    r = _ratios()
    r["e0"][::2] = np.nan  # unexcited lines
    r["e0"][1] = 3.0
    o = check_ratios(r)
    stats, verdict = o.stats, o.verdict
    assert stats[0].n_lines == N_LINES // 2 and verdict == "robust"


def test_multiplicative_error_definition():
    P = np.array([2.0 + 1j, -1.0, 0.0])
    frf = np.array([(2.0 + 1j) * 1.1, -1.5, 1.0])
    d = multiplicative_error(frf, P)
    assert d[0] == pytest.approx(0.1)
    assert d[1] == pytest.approx(0.5)
    assert np.isnan(d[2])


# ---------------------------------------------------------------------------------------------
# beta iteration
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def iteration(translation_plant, weight4):
    P = translation_plant
    frfs = synthetic_frfs(P)
    return P, frfs, beta_iteration(P, weight4, F_LINES, frfs, beta_start=1.0)


def test_robustness_check_recovers_the_perturbation(translation_plant, weight4):
    P = translation_plant
    d = mixed_sensitivity(P, weight4, 1.0)
    delta = 0.2 * np.exp(1j * F_LINES)
    Pj = np.asarray(P(2j * math.pi * F_LINES)).ravel()
    chk = robustness_check(d, F_LINES, [Pj * (1 + delta)])
    assert np.allclose(chk.delta["excitation 1"], delta, rtol=1e-9, atol=1e-12)
    assert np.allclose(chk.bound, 1 / np.abs(d.T(F_LINES)))
    assert chk.verdict == "far_below"  # |T| < 1.1 everywhere here, so 0.2 |T| < 0.5


def test_beta_iteration_converges_to_smallest_robust_beta(iteration, weight4):
    P, frfs, res = iteration
    assert res.limited_by is None
    assert res.check.verdict == "robust"  # the smallest passing beta cannot be far below the bound
    assert res.beta_crossing is not None
    assert res.beta / res.beta_crossing <= 1.02 + 1e-12  # 2 % resolution
    # the returned design is robust, a 10 % smaller beta crosses
    again = robustness_check(mixed_sensitivity(P, weight4, res.beta), F_LINES, frfs)
    assert not again.crossed
    smaller = robustness_check(mixed_sensitivity(P, weight4, 0.9 * res.beta), F_LINES, frfs)
    assert smaller.crossed
    # the isolated +4 spikes and the run of the excitation with the largest bump cross the bound
    # but do not gate under the paper's rule (the median over the excitations stays below 1);
    # the conservative rule, reported beside it, counts them
    assert res.check.n_cross > 0 and res.check.max_median_trend < 1.0
    assert res.check.longest_run >= 3 and res.check.conservative_verdict == "crossed"
    # bracket then bisection, each row complete
    assert res.rows[0].phase == "start" and res.rows[0].verdict == "crossed"
    assert any(r.phase == "bisect" for r in res.rows)
    assert all(np.isfinite(r.gamma) for r in res.rows)
    assert 1.0 < res.beta < 4.0


def test_beta_iteration_from_above_lowers_beta(iteration, weight4):
    P, frfs, ref = iteration
    res = beta_iteration(P, weight4, F_LINES, frfs, beta_start=8.0)
    assert res.rows[0].verdict != "crossed"
    assert res.beta == pytest.approx(ref.beta, rel=0.03)


def test_fixed_beta_designs_at_that_beta_and_reports_the_check(iteration, weight4):
    P, frfs, ref = iteration
    low = fixed_beta(P, weight4, F_LINES, frfs, 0.5 * ref.beta)
    assert low.beta == 0.5 * ref.beta and low.synthesis.beta == low.beta and low.limited_by == "fixed"
    assert low.check.crossed  # below the iteration's result the check must cross ...
    assert len(low.rows) == 1 and low.rows[0].phase == "fixed" and low.rows[0].verdict == "crossed"
    high = fixed_beta(P, weight4, F_LINES, frfs, 2.0 * ref.beta)
    assert not high.check.crossed  # ... and above it not
    assert high.synthesis.gamma > low.synthesis.gamma


def test_iteration_table_markdown(iteration):
    _, _, res = iteration
    md = iteration_table_markdown(res.rows)
    lines = md.splitlines()
    assert lines[0].startswith("| # | phase | beta | gamma | crossing lines | longest run")
    assert len(lines) == 2 + len(res.rows)
    assert "crossed" in md and ("robust" in md or "far_below" in md)


def test_robustness_figure_shows_each_excitation_against_the_bound(iteration):
    _, _, res = iteration
    fig = robustness_figure(res.check, title="jolting")
    assert fig._suptitle.get_text() == "jolting"
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == len(res.check.delta) == 4
    for ax, name in zip(panels, res.check.delta):
        assert ax.get_title().startswith(f"{name}: ") and "lines above the bound, longest run" in ax.get_title()
        labels = [line.get_label() for line in ax.get_lines()]
        assert labels[:3] == [r"$|\Delta_{M}|$ of this excitation", r"bound $1/|T|$",
                              "trend of the median over excitations"]
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        trend = ax.get_lines()[2].get_ydata()
        assert np.allclose(trend, res.check.median_trend * res.check.bound, equal_nan=True)
    assert panels[2].get_xlabel() == "frequency [Hz]" and panels[0].get_ylabel() == r"$|\Delta_M|$, $1/|T|$ [-]"
    # the tolerated crossings of the synthetic FRFs are drawn as such
    assert any("crossing, tolerated" in line.get_label() for ax in panels for line in ax.get_lines())


def test_robustness_figure_marks_the_masked_lines(iteration):
    """Lines the low-power mask leaves out of an excitation's check (NaN) are drawn as left out."""
    P, frfs, res = iteration
    masked = dict(frfs)
    name = next(iter(masked))
    masked[name] = masked[name].copy()
    masked[name][10:20] = np.nan
    chk = robustness_check(res.synthesis, F_LINES, masked)
    fig = robustness_figure(chk)
    first = fig.axes[0]
    marks = [line for line in first.get_lines() if line.get_label().startswith("left out")]
    assert len(marks) == 1 and np.allclose(marks[0].get_xdata(), F_LINES[10:20])
    assert not any(line.get_label().startswith("left out") for line in fig.axes[1].get_lines())


def test_spike_rule_validation():
    with pytest.raises(ValueError):
        SpikeRule(min_run=0)
    with pytest.raises(ValueError):
        SpikeRule(max_share=1.5)
    with pytest.raises(ValueError):
        SpikeRule(far_margin=0.0)
