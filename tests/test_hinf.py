"""Tests of the H-infinity synthesis (sprayboom.controller.weights, sprayboom.controller.lft, sprayboom.controller.loop,
sprayboom.controller.mixed_sensitivity): weights, verified synthesis vs known optima, accelerometer plants."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from sprayboom.common.errors import SynthesisError
from sprayboom.controller.lft import hinf_lft
from sprayboom.controller.linear_systems import PlantStructureError, origin_zero_count
from sprayboom.controller.loop import loop_margins, verify
from sprayboom.controller.mixed_sensitivity import ChannelSynthesis, mixed_sensitivity
from sprayboom.controller.weights import sensitivity_weight

TWO_PI = 2 * math.pi
s = ct.tf("s")


def band_mag(d: ChannelSynthesis, f_lo: float, f_hi: float, n: int = 400) -> np.ndarray:
    return d.evaluate(np.geomspace(f_lo, f_hi, n))["S"]


# ---------------------------------------------------------------------------------------------
# weight
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("order", [2, 4])
def test_sensitivity_weight_meets_its_definition(order):
    f_lo, f_hi, depth, peak = 0.4, 3.0, 0.2, 2.0
    W = sensitivity_weight(f_lo, f_hi, depth, peak, order=order)
    mag = lambda f: abs(complex(W(2j * math.pi * f)))  # noqa: E731
    assert mag(f_lo) == pytest.approx(1.0, rel=1e-9)
    assert mag(f_hi) == pytest.approx(1.0, rel=1e-9)
    assert mag(math.sqrt(f_lo * f_hi)) == pytest.approx(1.0 / depth, rel=1e-9)
    assert mag(1e-6) == pytest.approx(1.0 / peak, rel=1e-6)
    assert mag(1e6) == pytest.approx(1.0 / peak, rel=1e-6)
    assert np.all(ct.poles(W).real < 0) and np.all(ct.zeros(W).real < 0)
    # target 1/|W| below one strictly inside the band, above one outside
    f = np.geomspace(0.01, 100, 2001)
    target = 1.0 / np.abs(np.asarray(W(2j * math.pi * f)).ravel())
    inside = (f > f_lo * 1.01) & (f < f_hi / 1.01)
    outside = (f < f_lo / 1.01) | (f > f_hi * 1.01)
    assert np.all(target[inside] < 1.0) and np.all(target[outside] > 1.0)


def test_sensitivity_weight_order4_is_flatter():
    w2 = sensitivity_weight(0.4, 3.0, 0.2, 2.0, order=2)
    w4 = sensitivity_weight(0.4, 3.0, 0.2, 2.0, order=4)
    f = np.geomspace(0.6, 2.0, 200)  # inner part of the band
    t2 = 1 / np.abs(np.asarray(w2(2j * math.pi * f)).ravel())
    t4 = 1 / np.abs(np.asarray(w4(2j * math.pi * f)).ravel())
    assert t4.max() < t2.max()


@pytest.mark.parametrize("args", [(3.0, 0.4, 0.2, 2.0), (0.4, 3.0, 1.2, 2.0),
                                  (0.4, 3.0, 0.2, 0.9), (0.4, 3.0, 0.2, 2.0, 3)])
def test_sensitivity_weight_rejects_bad_parameters(args):
    with pytest.raises(SynthesisError):
        sensitivity_weight(*args)


# ---------------------------------------------------------------------------------------------
# synthesis against known optima
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("a,b", [(1.0, 1.0), (-1.0, 2.0), (2.0, 0.5)])
def test_known_gamma_normalised_coprime_factor_problem(a, b):
    """Four-block problem ||[I; K](I - P K)^-1 [I, P]||_inf for P = b/(s - a).

    This is the H-infinity loop-shaping / normalised-coprime-factor robust stabilisation
    problem (McFarlane & Glover 1990; Skogestad & Postlethwaite, 2nd ed., section 9.4.1,
    Zhou-Doyle-Glover ch. 18): gamma_opt = sqrt(1 + rho(X Z)) with X, Z the stabilising
    solutions of the control and filter Riccati equations of (A, B, C) = (a, b, 1):
      2 a X - b^2 X^2 + 1 = 0  ->  X = (a + sqrt(a^2 + b^2)) / b^2,
      2 a Z - Z^2 + b^2 = 0    ->  Z =  a + sqrt(a^2 + b^2).
    (For a = b = 1: gamma_opt = sqrt(1 + (1 + sqrt 2)^2) = 2.6131.) Generalised plant:
    w = [w1, w2], z = [y, u], y = P (u + w2) + w1.
    """
    X = (a + math.sqrt(a * a + b * b)) / b**2
    Z = a + math.sqrt(a * a + b * b)
    gamma_opt = math.sqrt(1.0 + X * Z)
    G = ct.ss([[a]], [[0.0, b, b]], [[1.0], [0.0], [1.0]],
              [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    sol = hinf_lft(G, nmeas=1, ncon=1)
    assert sol.gamma == pytest.approx(gamma_opt, rel=1e-2)
    assert sol.norm == pytest.approx(gamma_opt, rel=1e-2)
    assert np.all(sol.closed_loop_poles.real < 0)


def test_known_gamma_additive_robust_stabilisation():
    """min ||K S||_inf for the unstable P = 1/(s - p) is 2 p.

    Internal stability forces T(p) = 1 and S(p) = 0, so K S = T / P = (s - p) R with R
    stable and R(p) = 1. Then ||K S|| = ||(s + p) R|| (the factor (s - p)/(s + p) is all-pass)
    >= |(s + p) R| at s = p = 2 p by the maximum modulus principle, and the static K = -2p
    (u = K y) achieves it: K S = -2p (s - p)/(s + p). (Glover 1986: the additive stability
    margin is the smallest Hankel singular value of the mirrored unstable part, 1/(2p).)
    Generalised plant: z = u, y = w + P u.
    """
    p = 2.0
    G = ct.ss([[p]], [[0.0, 1.0]], [[0.0], [1.0]], [[0.0, 1.0], [1.0, 0.0]])
    sol = hinf_lft(G, nmeas=1, ncon=1)
    assert sol.gamma == pytest.approx(2 * p, rel=1e-2)
    assert sol.norm == pytest.approx(2 * p, rel=1e-2)
    # sub-optimal on request: a level 5 % above, still verified
    sub = hinf_lft(G, nmeas=1, ncon=1, backoff=0.05)
    assert sub.gamma == pytest.approx(1.05 * sol.gamma_opt, rel=1e-9)
    assert sub.norm <= sub.gamma * (1 + 1e-3)


def test_known_gamma_mixed_sensitivity_constant_weights():
    """||[w S; beta T]||_inf with constant weights on a stable, minimum-phase, biproper P.

    S + T = 1 at every frequency, and min_S w^2 |S|^2 + beta^2 |1 - S|^2 = w^2 beta^2 /
    (w^2 + beta^2), so gamma >= w beta / sqrt(w^2 + beta^2); the controller k = (w/beta)^2 / P
    (proper and stable because P is biproper, stable and minimum phase) makes S constant at
    beta^2/(w^2 + beta^2) and reaches the bound at all frequencies. For w = 2, beta = 1:
    gamma_opt = 2/sqrt(5) = 0.894427. This runs the full mixed_sensitivity path (plant without
    zeros at 0, no T-weight corner).
    """
    w, beta = 2.0, 1.0
    P = ct.tf([1.0, 3.0], [1.0, 1.0])
    d = mixed_sensitivity(P, ct.tf([w], [1.0]), beta, backoff=0.0)
    gamma_opt = w * beta / math.hypot(w, beta)
    assert d.origin_zeros == 0 and d.ks_weight == 0.0
    assert d.gamma_opt == pytest.approx(gamma_opt, rel=1e-2)
    assert d.gamma_verified == pytest.approx(gamma_opt, rel=1e-2)
    f = np.geomspace(0.01, 100, 50)
    assert np.allclose(d.evaluate(f)["S"], beta**2 / (w**2 + beta**2), rtol=1e-3)


# ---------------------------------------------------------------------------------------------
# accelerometer plants (double zero at s = 0)
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def translation_design(translation_plant, weight4) -> tuple[ct.TransferFunction, ct.TransferFunction,
                                                             ChannelSynthesis]:
    return translation_plant, weight4, mixed_sensitivity(translation_plant, weight4, 1.0)


def test_origin_zero_count(translation_plant):
    assert origin_zero_count(np.array([1.0, 2.0, 3.0, 0.0, 0.0]), 10.0) == 2
    assert origin_zero_count(np.array([1.0, 2.0, 3.0, 1e-14, 0.0]), 10.0) == 2
    assert origin_zero_count(np.array([1.0, 2.0, 3.0]), 10.0) == 0
    assert origin_zero_count(ct.tf(translation_plant).num[0][0], 10.0) == 2


def test_design_on_biproper_accelerometer_plant(translation_design):
    P, W, d = translation_design
    assert d.origin_zeros == 2 and d.ks_weight == 0.0  # biproper: D12 has full rank
    assert d.t_corner == pytest.approx(0.1 * TWO_PI * 0.4, rel=1e-2)  # a decade below f_low
    # the closed loop with the EXACT plant is stable and the synthesised bound holds
    assert d.stable and np.all(d.closed_loop_poles.real < 0)
    independent = verify(P, d.K, W, d.beta, gamma=d.gamma, t_corner=d.t_corner)
    assert independent.ok, independent.reason
    assert d.gamma_verified <= d.gamma * (1 + 1e-3)
    assert d.gamma_verified >= d.gamma_opt * (1 - 1e-2)
    assert d.paper_norm <= d.gamma_verified * (1 + 1e-9)
    # disturbance rejection in the band, S -> 1 outside
    assert band_mag(d, 0.4, 3.0).max() < 0.5
    assert abs(d.S(np.array([1e-3]))[0]) == pytest.approx(1.0, abs=1e-3)
    assert d.margins.modulus_margin > 0.5
    assert d.margins.phase_margin > 45.0
    assert d.order == 9  # 5 plant + 4 weight states


def test_design_on_strictly_proper_accelerometer_plant():
    """P = s^2/(s^2 + 2 0.2 w s + w^2) / (1 + s/50): D12 = 0, so a KS weight is added."""
    w = TWO_PI * 1.5
    P = ct.tf(s**2 / (s**2 + 2 * 0.2 * w * s + w**2) / (1 + s / 50))
    W = sensitivity_weight(0.5, 3.0, 0.2, 2.0, order=4)
    d = mixed_sensitivity(P, W, 1.0)
    assert d.origin_zeros == 2
    assert d.ks_weight > 0.0
    assert d.stable
    v = verify(P, d.K, W, d.beta, gamma=d.gamma, t_corner=d.t_corner)
    assert v.ok, v.reason
    r = math.sqrt(3.0 / 0.5) ** 0.5  # central half of the band (log scale)
    assert band_mag(d, 0.5 * r, 3.0 / r).max() < 0.5


def test_verified_optimum_does_not_depend_on_sb10ad_start(translation_design):
    """sb10ad's own bisection (job=1) only tests closed-loop stability; started from a high
    level with its default tolerance it returned 1.07 for this problem (beta = 3) while its
    controller's norm was 5.66 (slycot 0.7.1, DESIGN.md section 6). Whatever sb10ad reports,
    the design must satisfy the bound it returns and find the same verified optimum as with
    the default start."""
    P, W, _ = translation_design
    ref = mixed_sensitivity(P, W, 3.0)
    d = mixed_sensitivity(P, W, 3.0, gamma_max=3000.0, gtol=0.0)
    for x in (ref, d):
        v = verify(P, x.K, W, x.beta, gamma=x.gamma, t_corner=x.t_corner, rtol=1e-3)
        assert v.ok, v.reason
        assert x.gamma_verified <= x.gamma * (1 + 1e-3)
        assert x.gamma_verified >= x.gamma_opt * (1 - 1e-2)
    assert d.gamma_opt == pytest.approx(ref.gamma_opt, rel=2e-3)


@pytest.mark.parametrize("wrong", ["sign", "x100", "x0.01"])
def test_verify_catches_a_wrong_controller(translation_design, wrong):
    P, W, d = translation_design
    K = {"sign": -d.K, "x100": 100.0 * d.K, "x0.01": 0.01 * d.K}[wrong]
    v = verify(P, K, W, d.beta, gamma=d.gamma, t_corner=d.t_corner)
    assert not v.ok
    if wrong == "sign":
        assert not v.stable
    else:
        assert v.weighted_norm > 2 * d.gamma
    with pytest.raises(SynthesisError, match="verification failed"):
        verify(P, K, W, d.beta, gamma=d.gamma, t_corner=d.t_corner, raise_on_failure=True)


def test_margins_of_a_textbook_loop():
    """L = 2/(s+1)^3: phase crossover at w = sqrt 3, |L| = 2/8 -> gain margin 4."""
    m = loop_margins(ct.tf([2.0], [1.0]), ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]),
                     w=np.geomspace(1e-2, 1e2, 20001))
    assert m.gain_margin == pytest.approx(4.0, rel=1e-4)
    wc = math.sqrt(2 ** (2 / 3) - 1)  # |L(j wc)| = 1
    assert m.crossover_hz[0] == pytest.approx(wc / TWO_PI, rel=1e-4)
    assert m.phase_margin == pytest.approx(180 - 3 * math.degrees(math.atan(wc)), abs=1e-2)


def test_plant_structure_errors(translation_plant):
    W = sensitivity_weight(0.4, 3.0, 0.2, 2.0)
    with pytest.raises(PlantStructureError, match="imaginary axis"):
        mixed_sensitivity(ct.tf([1.0, 0.0, 0.0], [1.0, 0.0, 4.0]), W, 1.0)
    with pytest.raises(PlantStructureError, match="improper"):
        mixed_sensitivity(ct.tf([1.0, 0.0, 0.0], [1.0, 1.0]), W, 1.0)
    with pytest.raises(SynthesisError, match="beta"):
        mixed_sensitivity(translation_plant, W, -1.0)
