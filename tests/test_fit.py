"""Rational FRF fit (controller/fit.py) against models of the paper's structure with known answers.

Model structure: P(s) = (b_n s^n + ... + b_2 s^2) / (s^n + ... + a_0), s in rad/s.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from sprayboom.reporting.identification import order_table as order_table_markdown
from sprayboom.identification.fit import fit_rational
from sprayboom.identification.order import order_table
from sprayboom.identification.rational import RationalFit, UnstableFitError

TWO_PI = 2.0 * np.pi
F_HZ = np.logspace(np.log10(0.2), np.log10(20.0), 200)  # 200 log-spaced lines, 0.2-20 Hz


def _pair(f_hz: float, zeta: float) -> list[complex]:
    """Complex pole/zero pair of natural frequency f_hz [Hz] and damping ratio zeta [-]."""
    w = TWO_PI * f_hz
    wd = w * np.sqrt(1 - zeta**2)
    return [complex(-zeta * w, wd), complex(-zeta * w, -wd)]


def _model(poles, zeros, gain):
    """(numerator, denominator), highest power first, numerator = gain s^2 prod(s - z)."""
    den = np.real(np.poly(poles))
    num = np.concatenate([gain * np.real(np.poly(zeros)), [0.0, 0.0]])
    return num, den


# 5th order (translation-like): lightly damped pairs at 0.8 Hz and 3 Hz, real pole at 8 Hz.
POLES5 = _pair(0.8, 0.05) + _pair(3.0, 0.08) + [-TWO_PI * 8.0]
NUM5, DEN5 = _model(POLES5, _pair(1.5, 0.2) + [-TWO_PI * 5.0], 2.0)
# 4th order (rotation-like): pairs at 1.2 Hz (4 % damping) and 6 Hz (30 %).
POLES4 = _pair(1.2, 0.04) + _pair(6.0, 0.3)
NUM4, DEN4 = _model(POLES4, [-TWO_PI * 3.0, -TWO_PI * 12.0], 0.5)

MODELS = {
    "order5": (5, NUM5, DEN5, np.array(POLES5)),
    "order4": (4, NUM4, DEN4, np.array(POLES4)),
}


def _frf(num, den, f_hz=F_HZ):
    s = 1j * TWO_PI * f_hz
    return np.polyval(num, s) / np.polyval(den, s)


def _match(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Reorder b to pair each entry of a with its nearest (one-to-one) entry of b."""
    cost = np.abs(a[:, None] - b[None, :])
    _, col = linear_sum_assignment(cost)
    return b[col]


def _complex_noise(rng, std, n):
    """Circular complex Gaussian noise with E|e|^2 = std^2."""
    return std * (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / np.sqrt(2.0)


def _linearised_pole_std(num, den, f_hz, noise_var):
    """Std [rad/s] of each pole of the LS estimate, to first order, for noise E|e|^2 = noise_var.

    Independent of controller.fit: cov(theta) = (var/2) (J^T J)^-1 with J the Jacobian of the
    stacked real/imaginary model response, theta = (b_n..b_2, a_{n-1}..a_0) in scaled frequency,
    then dq/da_i = -q^i / A'(q) for each pole q.
    """
    n = len(den) - 1
    wn = np.exp(np.mean(np.log(TWO_PI * f_hz)))
    p = 1j * TWO_PI * f_hz / wn
    b = num * wn ** (np.arange(n, -1, -1) - n)  # scaled, monic-denominator coefficients
    a = den * wn ** (np.arange(n, -1, -1) - n)
    A, B = np.polyval(a, p), np.polyval(b, p)
    cols = [p**i / A for i in range(n, 1, -1)] + [-B / A**2 * p**i for i in range(n - 1, -1, -1)]
    J = np.array(cols).T
    Jr = np.concatenate([J.real, J.imag])
    cov = 0.5 * noise_var * np.linalg.inv(Jr.T @ Jr)
    q = np.roots(a)
    dA = np.polyval(np.polyder(a), q)
    std = []
    for qk, dk in zip(q, dA):
        g = np.concatenate([np.zeros(n - 1), [-(qk**i) / dk for i in range(n - 1, -1, -1)]])
        std.append(np.sqrt(np.real(g @ cov @ g.conj())))
    return q * wn, np.array(std) * wn


# ----------------------------------------------------------------------------- exact data


@pytest.mark.parametrize("name", MODELS)
def test_exact_data_recovers_coefficients(name):
    n, num, den, poles = MODELS[name]
    sigma = _frf(num, den)
    fit = fit_rational(F_HZ, sigma, n)
    assert isinstance(fit, RationalFit)
    assert fit.order == n and fit.n_parameters == 2 * n - 1 and fit.n_lines == F_HZ.size
    # Conventions: highest power first, monic denominator, two lowest numerator terms exactly 0.
    assert fit.numerator.shape == fit.denominator.shape == (n + 1,)
    assert fit.denominator[0] == 1.0
    assert fit.numerator[-1] == 0.0 and fit.numerator[-2] == 0.0
    rel_num = np.abs(fit.numerator[:-2] - num[:-2]) / np.abs(num[:-2])
    rel_den = np.abs(fit.denominator - den) / np.abs(den)
    assert rel_num.max() < 1e-6, rel_num
    assert rel_den.max() < 1e-6, rel_den
    assert fit.fit_error < 1e-8
    assert fit.max_error < 1e-8
    assert fit.stable and not fit.stabilised and fit.converged
    assert fit.band_hz == (F_HZ[0], F_HZ[-1])
    np.testing.assert_allclose(_match(poles, fit.poles), poles, rtol=1e-7)
    assert np.sum(np.abs(fit.zeros) < 1e-9) == 2  # the double zero at s = 0
    # response() in Hz agrees with the true model, also off the fitted lines.
    f_test = np.array([0.05, 0.8, 3.3, 50.0])
    np.testing.assert_allclose(fit.response(f_test), _frf(num, den, f_test), rtol=1e-7)
    assert np.isfinite(fit.condition) and fit.condition > 1.0
    assert fit.lm_iterations >= 1 and fit.lm_nfev >= 1


@pytest.mark.parametrize("name", MODELS)
def test_statespace_realisation(name):
    n, num, den, poles = MODELS[name]
    fit = fit_rational(F_HZ, _frf(num, den), n)
    sys = fit.to_statespace()
    assert sys.nstates == n
    np.testing.assert_allclose(_match(poles, np.linalg.eigvals(sys.A)), poles, rtol=1e-8)
    f_test = np.array([0.3, 1.0, 7.0])
    resp = np.array([sys(1j * TWO_PI * f).item() for f in f_test])
    np.testing.assert_allclose(resp, _frf(num, den, f_test), rtol=1e-8)
    np.testing.assert_allclose(sys.D.item(), num[0], rtol=1e-8)  # equal degree: D = b_n


def test_exact_data_with_weights_trf_and_no_sk():
    sigma = _frf(NUM5, DEN5)
    for kwargs in ({"weights": 1.0 / np.abs(sigma)}, {"method": "trf"}, {"sk_iterations": 0}):
        fit = fit_rational(F_HZ, sigma, 5, **kwargs)
        assert fit.fit_error < 1e-8, kwargs
        np.testing.assert_allclose(fit.denominator, DEN5, rtol=1e-6, err_msg=str(kwargs))


def test_weights_and_band_exclude_corrupted_lines():
    """A biased band hurts the plain fit; a tiny weight or band_hz removes its influence."""
    sigma = _frf(NUM5, DEN5)
    bad = F_HZ > 15.0
    corrupted = sigma * np.where(bad, 1.3, 1.0)
    plain = fit_rational(F_HZ, corrupted, 5)
    assert np.max(np.abs(plain.denominator - DEN5) / np.abs(DEN5)) > 1e-2
    weighted = fit_rational(F_HZ, corrupted, 5, weights=np.where(bad, 1e-9, 1.0))
    np.testing.assert_allclose(weighted.denominator, DEN5, rtol=1e-6)
    banded = fit_rational(F_HZ, corrupted, 5, band_hz=(0.0, 15.0))
    np.testing.assert_allclose(banded.denominator, DEN5, rtol=1e-6)
    assert banded.n_lines == np.count_nonzero(~bad) and banded.band_hz[1] <= 15.0


def test_frequency_scaling_conditions_levy():
    """Scaling s -> s / w_n (w_n: geometric mean of 2 pi f) keeps the Levy matrix conditioned."""
    sigma = _frf(NUM5, DEN5)
    fit = fit_rational(F_HZ, sigma, 5)
    np.testing.assert_allclose(fit.scale_rad_s, TWO_PI * 2.0, rtol=1e-12)  # sqrt(0.2 * 20) Hz
    assert fit.levy_condition < 1e6
    unscaled = fit_rational(F_HZ, sigma, 5, scale_rad_s=1.0)
    assert unscaled.levy_condition > 1e3 * fit.levy_condition
    assert unscaled.condition > 1e3 * fit.condition


# ----------------------------------------------------------------------------- noisy data


@pytest.mark.parametrize("name", MODELS)
def test_noisy_data_fit_error_at_noise_level(name):
    n, num, den, poles = MODELS[name]
    sigma0 = _frf(num, den)
    rng = np.random.default_rng(20030573)
    std = 0.01 * np.sqrt(np.mean(np.abs(sigma0) ** 2))  # 1 % of the RMS response, all lines
    noise = _complex_noise(rng, std, F_HZ.size)
    sigma = sigma0 + noise
    noise_rms = np.sqrt(np.sum(np.abs(noise) ** 2) / np.sum(np.abs(sigma) ** 2))
    fit = fit_rational(F_HZ, sigma, n)
    assert fit.stable
    # The true model has relative error noise_rms on these data; the LS optimum can only be
    # lower, by about sqrt(1 - n_par / 2N) ~ 0.98 in expectation.
    ratio = fit.fit_error / noise_rms
    assert 0.9 < ratio <= 1.0, ratio
    # Poles within 4 linearised standard deviations of the truth.
    q_true, q_std = _linearised_pole_std(num, den, F_HZ, std**2)
    np.testing.assert_allclose(_match(q_true, poles), q_true, rtol=1e-9)
    dev = np.abs(_match(q_true, fit.poles) - q_true)
    assert np.all(dev < 4.0 * q_std), (dev, q_std)
    # ... and the tolerance is meaningful: a few percent of the pole at most.
    assert np.all(q_std < 0.05 * np.abs(q_true))


def test_noisy_order5_beats_sk_start():
    """The nonlinear step lowers the paper's cost below the SK-only result."""
    sigma0 = _frf(NUM5, DEN5)
    rng = np.random.default_rng(7)
    sigma = sigma0 + _complex_noise(rng, 0.03 * np.sqrt(np.mean(np.abs(sigma0) ** 2)), F_HZ.size)
    fit = fit_rational(F_HZ, sigma, 5)
    sk_only = fit_rational(F_HZ, sigma, 5, max_nfev=1)  # one evaluation: stays at the SK start
    assert fit.weighted_cost < sk_only.weighted_cost
    assert fit.sk_iterations >= 1


def test_weighted_fit_minimises_weighted_cost():
    """Relative noise, weights 1 / |sigma|: the nonlinear step minimises the weighted cost."""
    sigma0 = _frf(NUM5, DEN5)
    rng = np.random.default_rng(3)
    sigma = sigma0 * (1.0 + _complex_noise(rng, 0.03, F_HZ.size))  # 3 % relative noise
    w = 1.0 / np.abs(sigma0)

    def cost(fit_or_response):
        return np.sum(np.abs(w * (sigma - fit_or_response)) ** 2)

    weighted = fit_rational(F_HZ, sigma, 5, weights=w)
    unweighted = fit_rational(F_HZ, sigma, 5)
    np.testing.assert_allclose(weighted.weighted_cost, cost(weighted.response(F_HZ)), rtol=1e-9)
    assert cost(weighted.response(F_HZ)) <= cost(sigma0)  # at least as good as the truth
    assert cost(weighted.response(F_HZ)) < 0.95 * cost(unweighted.response(F_HZ))
    # Without weights the reported cost is the paper's eq. (2).
    paper_cost = np.sum(np.abs(sigma - unweighted.response(F_HZ)) ** 2)
    np.testing.assert_allclose(unweighted.weighted_cost, paper_cost, rtol=1e-9)


# ----------------------------------------------------------------------------- stability


UNSTABLE_PAIR = [complex(0.3, TWO_PI * 2.0), complex(0.3, -TWO_PI * 2.0)]  # RHP pair near 2 Hz
POLES_U = _pair(0.8, 0.05) + UNSTABLE_PAIR + [-TWO_PI * 8.0]
NUM_U, DEN_U = NUM5, np.real(np.poly(POLES_U))


def test_unstable_model_raises_naming_the_pole():
    sigma = _frf(NUM_U, DEN_U)
    with pytest.raises(UnstableFitError) as info:
        fit_rational(F_HZ, sigma, 5, require_stable=True)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.order == 5 and "order-5" in str(err)
    np.testing.assert_allclose(
        np.sort_complex(err.poles), np.sort_complex(UNSTABLE_PAIR), rtol=1e-7
    )
    f_pole = abs(UNSTABLE_PAIR[0]) / TWO_PI  # 2.0006 Hz
    assert f"{f_pole:.4g} Hz" in str(err)
    assert "+0.3+12.57j rad/s" in str(err)
    assert not err.fit.stable


def test_unstable_model_returned_when_allowed():
    sigma = _frf(NUM_U, DEN_U)
    fit = fit_rational(F_HZ, sigma, 5, require_stable=False)
    assert not fit.stable and not fit.stabilised
    assert fit.fit_error < 1e-8  # the unstable model is the right answer for these data
    np.testing.assert_allclose(
        np.sort_complex(fit.unstable_poles), np.sort_complex(UNSTABLE_PAIR), rtol=1e-7
    )
    # The stable restart was tried and rejected because it fits far worse.
    assert any("not accepted" in note for note in fit.notes)


def test_spurious_unstable_pole_is_stabilised():
    """Over-ordered fit on noisy data: LM lands on a spurious RHP pole; the restart removes it."""
    sigma0 = _frf(NUM5, DEN5)
    rng = np.random.default_rng(0)
    sigma = sigma0 + _complex_noise(rng, 0.01 * np.sqrt(np.mean(np.abs(sigma0) ** 2)), F_HZ.size)
    raw = fit_rational(F_HZ, sigma, 6, require_stable=False, stabilise=False)
    assert not raw.stable  # precondition for this test (fixed seed)
    with pytest.raises(UnstableFitError):
        fit_rational(F_HZ, sigma, 6, stabilise=False)
    fit = fit_rational(F_HZ, sigma, 6)
    assert fit.stable and fit.stabilised
    assert np.all(fit.poles.real < 0)
    assert fit.fit_error <= 1.1 * raw.fit_error
    assert any("replaced" in note for note in fit.notes)


# ----------------------------------------------------------------------------- order table


def test_order_table_exact_order5():
    sigma = _frf(NUM5, DEN5)
    rows = order_table(F_HZ, sigma, orders=range(2, 9))
    assert [r.order for r in rows] == list(range(2, 9))
    assert [r.n_parameters for r in rows] == [2 * n - 1 for n in range(2, 9)]
    err = {r.order: r.fit_error for r in rows}
    for n in (2, 3, 4):
        assert err[n] > 1e-2, (n, err[n])
    for n in (5, 6, 7, 8):
        assert err[n] < 1e-8, (n, err[n])
    assert rows[3].stable and rows[3].fit.order == 5
    text = order_table_markdown(rows)
    lines = text.splitlines()
    assert len(lines) == 2 + 7
    assert "fit error" in lines[0] and "stable" in lines[0] and set(lines[1]) <= set("|-:")
    assert lines[5].split("|")[1].strip() == "5"


def test_order_table_keeps_unstable_rows():
    rows = order_table(F_HZ, _frf(NUM_U, DEN_U), orders=[5])
    assert not rows[0].stable and "NO" in order_table_markdown(rows)


# ----------------------------------------------------------------------------- bad arguments

SIG = _frf(NUM5, DEN5)


@pytest.mark.parametrize(
    "args, kwargs, word",
    [
        ((F_HZ, SIG[:-1], 5), {}, "sigma"),
        ((F_HZ[:, None], SIG[:, None], 5), {}, "f_hz"),
        ((F_HZ, SIG, 5), {"weights": np.ones(3)}, "weights"),
        ((F_HZ, SIG, 5), {"weights": -np.ones(F_HZ.size)}, "weights"),
        ((F_HZ, SIG, 5), {"weights": np.full(F_HZ.size, np.inf)}, "weights"),
        ((F_HZ[:4], SIG[:4], 5), {}, "lines"),
        ((F_HZ, np.where(F_HZ > 5, np.nan, SIG), 5), {}, "sigma"),
        ((np.where(F_HZ > 5, np.inf, F_HZ), SIG, 5), {}, "f_hz"),
        ((-F_HZ, SIG, 5), {}, "f_hz"),
        ((F_HZ, SIG, 1), {}, "order"),
        ((F_HZ, SIG, 2.5), {}, "order"),
        ((F_HZ, SIG, 5), {"band_hz": (10.0, 1.0)}, "band_hz"),
        ((F_HZ, SIG, 5), {"band_hz": (30.0, 40.0)}, "lines"),
        ((F_HZ, SIG, 5), {"method": "nelder"}, "method"),
        ((F_HZ, SIG, 5), {"sk_iterations": -1}, "sk_iterations"),
        ((F_HZ, SIG, 5), {"scale_rad_s": 0.0}, "scale_rad_s"),
    ],
)
def test_bad_arguments_name_the_argument(args, kwargs, word):
    with pytest.raises(ValueError, match=word):
        fit_rational(*args, **kwargs)


def test_order_table_bad_orders():
    with pytest.raises(ValueError, match="order"):
        order_table(F_HZ, SIG, orders=[5, 1])
    with pytest.raises(ValueError, match="orders"):
        order_table(F_HZ, SIG, orders=[])
    with pytest.raises(ValueError, match="lines"):
        order_table(F_HZ[:5], SIG[:5], orders=[2, 5, 6])  # 10 equations < 11
