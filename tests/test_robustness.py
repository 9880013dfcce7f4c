"""Tests of controller.robustness (spike rule, beta iteration, Fig. 4) and controller.assemble.

The assembly tests live here because they consume the iteration's designs.
"""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from controller.assemble import (
    MAX_ORDER,
    U,
    V,
    DesignFileError,
    assemble_mimo,
    channel_provenance,
    check_loop,
    controller_from_design,
    design_document,
    discretise_controller,
    plant_mimo,
    read_design,
    tustin,
    write_design,
)
from controller.hinf import mixed_sensitivity, sensitivity_weight
from controller.robustness import (
    SpikeRule,
    beta_iteration,
    check_ratios,
    iteration_table_markdown,
    longest_run,
    multiplicative_error,
    plot_robustness,
    robustness_check,
)

TWO_PI = 2 * math.pi
s = ct.tf("s")
N_LINES = 400
F_LINES = np.arange(1, N_LINES + 1) * 0.05  # 0.05 ... 20 Hz


def translation_plant() -> ct.TransferFunction:
    """Same 5th-order biproper plant as in test_hinf (double zero at s = 0)."""
    wb, zb, wz, zz = TWO_PI * 1.5, 0.05, TWO_PI * 1.2, 0.08
    wv, zv, p3 = TWO_PI * 8.0, 0.7, TWO_PI * 3.0
    return ct.tf(s**2 * (s**2 + 2 * zz * wz * s + wz**2) * (s / (TWO_PI * 20) + 1) * wv**2 * p3
                 / wz**2 / ((s**2 + 2 * zb * wb * s + wb**2) * (s**2 + 2 * zv * wv * s + wv**2)
                            * (s + p3)))


def rotation_plant() -> ct.TransferFunction:
    """4th-order biproper plant with a double zero at s = 0 (yaw channel)."""
    wz, zz, wb, zb, wv, zv = TWO_PI * 0.9, 0.1, TWO_PI * 1.1, 0.06, TWO_PI * 6.0, 0.7
    return ct.tf(s**2 * (s**2 + 2 * zz * wz * s + wz**2) * wv**2 / wz**2
                 / ((s**2 + 2 * zb * wb * s + wb**2) * (s**2 + 2 * zv * wv * s + wv**2)))


WEIGHT = sensitivity_weight(0.4, 3.0, 0.2, 2.0, order=4)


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
    stats, coincident, max_ratio, verdict = check_ratios(r)
    assert verdict == "robust"
    assert stats[0].n_cross == 1 and stats[0].longest_run == 1
    assert max_ratio == 5.0 and coincident.size == 0


def test_two_adjacent_lines_tolerated_three_count():
    r = _ratios()
    r["e2"][200:202] = 1.2
    assert check_ratios(r)[3] == "robust"
    r["e2"][202] = 1.01
    stats, _, _, verdict = check_ratios(r)
    assert verdict == "crossed"
    assert stats[2].run_rule and stats[2].longest_run == 3


def test_scattered_share_above_five_percent_counts():
    r = _ratios()
    lines = np.arange(0, N_LINES, 19)  # 22 isolated lines = 5.5 % of 400
    r["e3"][lines] = 2.0
    stats, _, _, verdict = check_ratios(r)
    assert stats[3].longest_run == 1
    assert stats[3].share == pytest.approx(lines.size / N_LINES)
    assert stats[3].share_rule and verdict == "crossed"
    r["e3"][:] = 0.6
    r["e3"][lines[:20]] = 2.0  # exactly 5 %: not more than the share
    assert check_ratios(r)[3] == "robust"


def test_coincident_single_lines_count():
    r = _ratios()
    for k in ("e0", "e1", "e2"):
        r[k][123] = 1.5  # the same line in three excitations: not random
    stats, coincident, _, verdict = check_ratios(r)
    assert list(coincident) == [123] and verdict == "crossed"
    assert check_ratios(r, SpikeRule(min_coincident=None))[3] == "robust"


def test_far_below_detected():
    assert check_ratios(_ratios(base=0.3))[3] == "far_below"
    r = _ratios(base=0.3)
    r["e1"][10] = 0.55  # one line above the margin: merely robust
    assert check_ratios(r)[3] == "robust"


def test_nan_lines_are_ignored():
    r = _ratios()
    r["e0"][::2] = np.nan  # unexcited lines
    r["e0"][1] = 3.0
    stats, _, _, verdict = check_ratios(r)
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
def iteration():
    P = translation_plant()
    frfs = synthetic_frfs(P)
    return P, frfs, beta_iteration(P, WEIGHT, F_LINES, frfs, beta_start=1.0)


def test_robustness_check_recovers_the_perturbation():
    P = translation_plant()
    d = mixed_sensitivity(P, WEIGHT, 1.0)
    delta = 0.2 * np.exp(1j * F_LINES)
    Pj = np.asarray(P(2j * math.pi * F_LINES)).ravel()
    chk = robustness_check(d, F_LINES, [Pj * (1 + delta)])
    assert np.allclose(chk.delta["excitation 1"], delta, rtol=1e-9, atol=1e-12)
    assert np.allclose(chk.bound, 1 / np.abs(d.T(F_LINES)))
    assert chk.verdict == "far_below"  # |T| < 1.1 everywhere here, so 0.2 |T| < 0.5


def test_beta_iteration_converges_to_smallest_robust_beta(iteration):
    P, frfs, res = iteration
    assert res.limited_by is None
    assert res.check.verdict in ("robust", "far_below")
    assert res.beta_crossing is not None
    assert res.beta / res.beta_crossing <= 1.02 + 1e-12  # 2 % resolution
    # the returned design is robust, a 10 % smaller beta crosses
    again = robustness_check(mixed_sensitivity(P, WEIGHT, res.beta), F_LINES, frfs)
    assert not again.crossed
    smaller = robustness_check(mixed_sensitivity(P, WEIGHT, 0.9 * res.beta), F_LINES, frfs)
    assert smaller.crossed
    # the isolated +4 spikes cross the bound but were tolerated
    assert res.check.n_cross > 0 and res.check.longest_run < 3
    # bracket then bisection, each row complete
    assert res.rows[0].phase == "start" and res.rows[0].verdict == "crossed"
    assert any(r.phase == "bisect" for r in res.rows)
    assert all(np.isfinite(r.gamma) for r in res.rows)
    assert 1.0 < res.beta < 4.0


def test_beta_iteration_from_above_lowers_beta(iteration):
    P, frfs, ref = iteration
    res = beta_iteration(P, WEIGHT, F_LINES, frfs, beta_start=8.0)
    assert res.rows[0].verdict != "crossed"
    assert res.beta == pytest.approx(ref.beta, rel=0.03)


def test_iteration_table_markdown(iteration):
    _, _, res = iteration
    md = iteration_table_markdown(res.rows)
    lines = md.splitlines()
    assert lines[0].startswith("| # | phase | beta | gamma | crossing lines | longest run")
    assert len(lines) == 2 + len(res.rows)
    assert "crossed" in md and ("robust" in md or "far_below" in md)


def test_plot_robustness_writes_png(iteration, tmp_path):
    _, _, res = iteration
    path = plot_robustness(res.check, tmp_path / "fig4.png", title="jolting")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_spike_rule_validation():
    with pytest.raises(ValueError):
        SpikeRule(min_run=0)
    with pytest.raises(ValueError):
        SpikeRule(max_share=1.5)
    with pytest.raises(ValueError):
        SpikeRule(far_margin=0.0)


# ---------------------------------------------------------------------------------------------
# assembly, discretisation, design file
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def channel_designs():
    return (mixed_sensitivity(translation_plant(), WEIGHT, 1.5),
            mixed_sensitivity(rotation_plant(), WEIGHT, 1.5))


def test_mimo_controller_matches_hand_formula(channel_designs):
    dt, dr = channel_designs
    K = assemble_mimo(dt.K, dr.K)
    assert K.nstates == dt.order + dr.order
    for f in (0.05, 0.7, 2.0, 15.0):
        sj = 2j * math.pi * f
        kt, kr = complex(dt.K(sj)), complex(dr.K(sj))
        # V diag(kt, kr) U^T worked out by hand: 1/2 [[kt + kr, kt - kr], [kt - kr, kt + kr]]
        hand = 0.5 * np.array([[kt + kr, kt - kr], [kt - kr, kt + kr]])
        assert np.allclose(np.asarray(K(sj)), hand, rtol=1e-10, atol=1e-12)
    assert np.allclose(V @ np.diag([1.0, 2.0]) @ U.T, 0.5 * np.array([[3, -1], [-1, 3]]))


def test_tustin_matches_python_control_and_prewarp(channel_designs):
    dt, _ = channel_designs
    Ts, fp = 0.01, 1.0
    ours = tustin(dt.K, Ts, prewarp_hz=fp)
    ref = ct.sample_system(dt.K, Ts, method="bilinear", prewarp_frequency=TWO_PI * fp)
    z = np.exp(2j * math.pi * np.array([0.1, 1.0, 10.0, 40.0]) * Ts)
    assert np.allclose(np.asarray(ours(z)).ravel(), np.asarray(ref(z)).ravel(), rtol=1e-9)
    assert complex(ours(np.exp(2j * math.pi * fp * Ts))) == pytest.approx(
        complex(dt.K(2j * math.pi * fp)), rel=1e-9)


@pytest.mark.parametrize("Ts", [1e-3, 1e-2])
def test_discrete_mimo_controller_stabilises_the_2x2_plant(channel_designs, Ts):
    dt, dr = channel_designs
    ctrl = discretise_controller(dt.K, dr.K, Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    # FMU convention: u = C x + D y realises -K
    Kd = tustin(-assemble_mimo(dt.K, dr.K), Ts, prewarp_hz=math.sqrt(0.4 * 3.0))
    assert np.allclose(ctrl.D, np.asarray(Kd.D))
    G = plant_mimo(translation_plant(), rotation_plant())
    Gd = ct.sample_system(G, Ts, method="zoh")
    for plant in (G, Gd):  # continuous (ZOH inside) and already discrete
        chk = check_loop(ctrl, plant)
        assert chk.well_posed and chk.stable, chk.spectral_radius
        assert chk.eigenvalues.size == ctrl.order + G.nstates
    assert check_loop(ctrl, G, delay_steps=1).stable
    # the check can fail: the same controller with the sign not folded in destabilises
    wrong = ct.ss(ctrl.A, ctrl.B, -ctrl.C, -ctrl.D, Ts)
    assert not check_loop(wrong, G).stable


def test_design_file_round_trip(channel_designs, tmp_path):
    dt, dr = channel_designs
    ctrl = discretise_controller(dt.K, dr.K, 0.005)
    doc = design_document(ctrl, {"translation": channel_provenance(dt),
                                 "rotation": channel_provenance(dr)})
    path = write_design(tmp_path / "controller.json", doc)
    back = read_design(path)
    for key in "ABCD":
        assert np.array_equal(back["matrices"][key], getattr(ctrl, key))
    assert back["Ts"] == 0.005 and back["inputs"] == ["a_left", "a_right"]
    assert back["provenance"]["translation"]["beta"] == pytest.approx(1.5)
    assert "control" in back["provenance"]["software"]
    Kd = controller_from_design(back)
    z = np.exp(2j * math.pi * 0.01 * 0.005)
    assert np.allclose(np.asarray(Kd(z)), np.asarray(ctrl.as_statespace()(z)))


def _good_doc() -> dict:
    n = 3
    return {"format": "sprayboom-controller-design", "version": 1, "Ts": 0.01,
            "inputs": ["a_left", "a_right"], "outputs": ["u_left", "u_right"],
            "A": (0.5 * np.eye(n)).tolist(), "B": np.ones((n, 2)).tolist(),
            "C": np.ones((2, n)).tolist(), "D": np.zeros((2, 2)).tolist(), "provenance": {}}


@pytest.mark.parametrize("field,mutate", [
    ("Ts", lambda d: d.pop("Ts")),
    ("Ts", lambda d: d.__setitem__("Ts", 0.0)),
    ("Ts", lambda d: d.__setitem__("Ts", -1e-3)),
    ("A", lambda d: d["A"][1].__setitem__(1, float("nan"))),
    ("B", lambda d: d.__setitem__("B", np.ones((3, 3)).tolist())),
    ("C", lambda d: d.__setitem__("C", np.ones((1, 3)).tolist())),
    ("D", lambda d: d["D"][0].__setitem__(0, float("inf"))),
    ("A", lambda d: d.update(A=np.eye(MAX_ORDER + 1).tolist(),
                             B=np.ones((MAX_ORDER + 1, 2)).tolist(),
                             C=np.ones((2, MAX_ORDER + 1)).tolist())),
    ("A", lambda d: d.__setitem__("A", [[1.0, 2.0], [3.0]])),
    ("format", lambda d: d.__setitem__("format", "something-else")),
    ("version", lambda d: d.__setitem__("version", 2)),
    ("inputs", lambda d: d.__setitem__("inputs", ["a_right", "a_left"])),
    ("provenance", lambda d: d.pop("provenance")),
])
def test_malformed_design_file_names_the_field(tmp_path, field, mutate):
    doc = _good_doc()
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))  # json writes NaN/Infinity literals; the reader rejects
    with pytest.raises(DesignFileError) as info:
        read_design(path)
    assert info.value.field == field
    assert repr(field) in str(info.value)


def test_good_design_file_reads(tmp_path):
    path = tmp_path / "good.json"
    path.write_text(json.dumps(_good_doc()))
    assert read_design(path)["matrices"]["A"].shape == (3, 3)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(DesignFileError) as info:
        read_design(tmp_path / "broken.json")
    assert info.value.field == "<file>"
