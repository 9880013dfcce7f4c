"""Nonparametric FRF estimation: EV estimator, its variance, steady state, FRF_EVa, MIMO, decoupling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps

from sprayboom.identification.excitation import (
    random_phase_multisine,
    repeat_periods,
    schroeder_multisine,
    standard_excitations,
)
from sprayboom.identification.decoupling import (U_PAPER, VT_PAPER, coupling_summary, decouple, frf_matrix,
                                                 measure_frf_matrix, to_modal)
from sprayboom.identification.frf import FRF, average_frf, distortion_summary, frf_ev, measure_frf
from sprayboom.identification.periods import (FRFError, NotSteadyError, SingularInputError, UnexcitedLineError,
                                              first_steady_period, split_periods, steadiness)

FS_HZ = 100.0
N = 512
BAND_HZ = (1.0, 30.0)


def resonant_filter(radii, angles, b):
    """Discrete-time filter with poles r exp(+-j theta) and numerator b."""
    poles = [r * np.exp(s * 1j * t) for r, t in zip(radii, angles) for s in (1, -1)]
    return np.asarray(b, float), np.poly(poles).real


B4, A4 = resonant_filter([0.95, 0.9], [0.3, 0.8], [0.2, 0.1, -0.05, 0.02, 0.01])
B4b, A4b = resonant_filter([0.93, 0.85], [0.5, 1.2], [0.1, -0.2, 0.05, 0.0, 0.03])


def exact(b, a, lines, n=N):
    return sps.freqz(b, a, worN=2 * np.pi * np.asarray(lines) / n)[1]


def simulate(b, a, x):
    return sps.lfilter(b, a, x, axis=0)


# --------------------------------------------------------------------------------------------
# periods and steady state


def test_split_periods_indexes_period_rows_and_keeps_channels():
    x = np.arange(12.0)
    p = split_periods(x, 4)
    assert p.shape == (3, 4) and p[1].tolist() == [4, 5, 6, 7]
    two = split_periods(np.stack([x, -x], axis=1), 3)
    assert two.shape == (4, 3, 2) and two[2, :, 1].tolist() == [-6, -7, -8]
    assert np.array_equal(split_periods([x, -x], 3), two)  # a list is stacked as channels
    with pytest.raises(FRFError, match="n_per_period=5"):
        split_periods(x, 5)


def lightly_damped_record(radius, n_periods, seed=0):
    b, a = resonant_filter([radius], [2 * np.pi * 40 / N], [0.01, 0.0, 0.0])  # mode on line 40
    exc = schroeder_multisine(BAND_HZ, N, FS_HZ, 1.0)
    y = simulate(b, a, repeat_periods(exc, n_periods))
    # The true steady-state period: the periodic response computed line by line.
    all_lines = np.arange(N // 2 + 1)
    y_ss = np.fft.irfft(exact(b, a, all_lines) * np.fft.rfft(exc.signal), N)
    return exc, y, y_ss


def test_steady_state_test_discards_the_transient_of_a_lightly_damped_system():
    tol = 1e-2
    exc, y, y_ss = lightly_damped_record(0.995, 12)  # decays by 0.077 per period
    periods = split_periods(y, N)
    first = first_steady_period(periods, tol=tol, name="a_left")
    true_error = np.sqrt(np.mean((periods - y_ss) ** 2, axis=1)) / np.sqrt(np.mean(y_ss**2))
    assert first >= 2
    assert np.all(true_error[first:] < 1.1 * tol)
    assert true_error[first - 1] > 0.9 * tol
    assert steadiness(periods)[-1] == 0.0


def test_steady_state_test_raises_when_no_period_is_steady():
    _, y, _ = lightly_damped_record(0.9995, 5)  # decays by 0.77 per period only
    with pytest.raises(NotSteadyError, match="a_left") as info:
        first_steady_period(split_periods(y, N), tol=1e-2, min_steady=2, name="a_left")
    assert info.value.n_steady == 1 and info.value.required == 2
    x = repeat_periods(schroeder_multisine(BAND_HZ, N, FS_HZ, 1.0), 5)
    with pytest.raises(NotSteadyError, match="output"):
        measure_frf(x, y, N, np.arange(10, 20), FS_HZ, name="slow")


def test_steady_state_needs_every_channel_to_settle():
    _, y_slow, _ = lightly_damped_record(0.9995, 5)
    steady = repeat_periods(np.sin(2 * np.pi * 5 * np.arange(N) / N), 5)
    assert first_steady_period(split_periods(steady, N)) == 0
    with pytest.raises(NotSteadyError):
        first_steady_period(split_periods(np.stack([steady, 1e-3 * y_slow], axis=1), N))


# --------------------------------------------------------------------------------------------
# errors-in-variables FRF


@pytest.mark.parametrize("index", range(4))
def test_frf_ev_equals_the_exact_response_on_the_lines(index):
    exc = standard_excitations(BAND_HZ, N, FS_HZ, 0.02, seed=11)[index]
    x = repeat_periods(exc, 8)
    y = simulate(B4, A4, x)
    frf = measure_frf(x, y, N, exc.lines, FS_HZ, max_periods=5, name=exc.name)
    g = exact(B4, A4, exc.lines)
    assert frf.first_period == 3 and frf.n_periods == 5
    assert np.max(np.abs(frf.values - g) / np.abs(g)) < 1e-10
    assert np.allclose(frf.frequencies_hz, exc.frequencies_hz, rtol=0, atol=1e-12)
    assert np.max(frf.variance / np.abs(g) ** 2) < 1e-20  # no noise, no variance


def test_frf_ev_with_several_outputs():
    exc = random_phase_multisine(BAND_HZ, N, FS_HZ, 0.02, seed=5)
    x = repeat_periods(exc, 6)
    y = np.stack([simulate(B4, A4, x), simulate(B4b, A4b, x)], axis=1)
    frf = measure_frf(x, y, N, exc.lines, FS_HZ, max_periods=3)
    assert frf.values.shape == frf.variance.shape == (exc.lines.size, 2)
    for o, (b, a) in enumerate([(B4, A4), (B4b, A4b)]):
        g = exact(b, a, exc.lines)
        assert np.max(np.abs(frf.values[:, o] - g) / np.abs(g)) < 1e-10
    same = measure_frf(x, [y[:, 0], y[:, 1]], N, exc.lines, FS_HZ, max_periods=3)
    assert np.array_equal(same.values, frf.values)


def test_variance_matches_the_true_variance_with_white_output_noise():
    n, m = 1024, 15
    exc = schroeder_multisine((1.0, 40.0), n, FS_HZ, 0.02)
    x = repeat_periods(exc, m + 3)
    y = simulate(B4, A4, x)
    sigma = 1e-3 * np.std(y)
    y = y + np.random.default_rng(1).normal(0.0, sigma, y.shape)
    xp, yp = split_periods(x, n)[3:], split_periods(y, n)[3:]
    frf = frf_ev(xp, yp, exc.lines, FS_HZ)
    g = exact(B4, A4, exc.lines, n)
    # Unnormalised FFT: white noise of variance sigma^2 has variance n sigma^2 on each line;
    # the mean over m periods divides it by m.
    true_var = n * sigma**2 / (m * np.abs(frf.x_mean) ** 2)
    L = exc.lines.size  # ~400 lines; relative std of the means below ~0.013 and ~0.05
    assert L > 350
    assert np.mean(frf.variance / true_var) == pytest.approx(1.0, abs=0.05)
    assert np.mean(np.abs(frf.values - g) ** 2 / true_var) == pytest.approx(1.0, abs=0.2)


def test_variance_with_input_and_output_noise():
    n, m = 1024, 15
    exc = random_phase_multisine((1.0, 40.0), n, FS_HZ, 0.02, seed=3)
    x = repeat_periods(exc, m)
    y = simulate(B4, A4, repeat_periods(exc, m + 3))[3 * n:]
    rng = np.random.default_rng(2)
    sx, sy = 1e-3 * np.std(x), 1e-3 * np.std(y)
    frf = frf_ev(split_periods(x + rng.normal(0, sx, x.shape), n),
                 split_periods(y + rng.normal(0, sy, y.shape), n), exc.lines, FS_HZ)
    g = exact(B4, A4, exc.lines, n)
    true_var = np.abs(g) ** 2 / m * (n * sy**2 / np.abs(frf.y_mean) ** 2 + n * sx**2 / np.abs(frf.x_mean) ** 2)
    assert np.mean(frf.variance / true_var) == pytest.approx(1.0, abs=0.05)
    assert np.mean(np.abs(frf.values - g) ** 2 / true_var) == pytest.approx(1.0, abs=0.2)


def test_covariance_term_cancels_noise_that_passes_through_the_plant():
    # Noise added before the plant and measured with the input: Y_i = G X_i up to the leakage of
    # the noise's transient, so the FRF barely scatters and the covariance term must cancel the
    # two variance terms (without it the ratio below would be about 1, with a wrong sign 4).
    n, m = 1024, 15
    exc = schroeder_multisine((1.0, 15.0), n, FS_HZ, 0.02)
    x = repeat_periods(exc, m + 3)
    x = x + np.random.default_rng(4).normal(0.0, 1e-3 * np.std(x), x.shape)
    for b, a, bound in [(B4, A4, 0.05), ([2.5], [1.0], 1e-12)]:  # dynamic, then a static gain
        y = simulate(b, a, x)
        xp, yp = split_periods(x, n)[3:], split_periods(y, n)[3:]
        frf = frf_ev(xp, yp, exc.lines, FS_HZ)
        X = np.fft.rfft(xp, axis=1)[:, exc.lines]
        var_without_cov = np.abs(frf.values) ** 2 * np.var(X, axis=0, ddof=1) / (m * np.abs(frf.x_mean) ** 2)
        assert np.median(frf.variance / var_without_cov) < bound
        g = exact(b, a, exc.lines, n)
        assert np.mean(np.abs(frf.values - g) ** 2) < 3 * np.mean(frf.variance) + 1e-30


def test_frf_ev_rejects_unexcited_lines_and_single_periods():
    exc = schroeder_multisine(BAND_HZ, N, FS_HZ, 0.02)
    xp = split_periods(repeat_periods(exc, 3), N)
    yp = simulate(B4, A4, xp.T).T
    outside = np.array([exc.lines[-1] + 5])
    with pytest.raises(UnexcitedLineError, match=str(outside[0])):
        frf_ev(xp, yp, np.concatenate([exc.lines, outside]), FS_HZ)
    with pytest.raises(FRFError, match="at least 2 periods"):
        frf_ev(xp[:1], yp[:1], exc.lines, FS_HZ)
    with pytest.raises(FRFError, match="fs_hz"):
        frf_ev(xp, yp, exc.lines, -1.0)
    with pytest.raises(FRFError, match="y_periods"):
        frf_ev(xp, yp[:, :-1], exc.lines, FS_HZ)


# --------------------------------------------------------------------------------------------
# FRF_EVa and the spread between excitations


def four_frfs(nonlinear: float):
    """FRF_EV of the four standard excitations through a Hammerstein system u + c u^3 -> G."""
    frfs = []
    for exc in standard_excitations(BAND_HZ, N, FS_HZ, 1.0, seed=21):
        x = repeat_periods(exc, 6)
        y = simulate(B4, A4, x + nonlinear * x**3)
        frfs.append(measure_frf(x, y, N, exc.lines, FS_HZ, max_periods=3, name=exc.name))
    return frfs


def test_average_of_a_linear_plant_has_no_spread():
    avg = average_frf(four_frfs(0.0))
    g = exact(B4, A4, avg.lines)
    assert np.max(np.abs(avg.frf.values - g) / np.abs(g)) < 1e-10
    assert np.max(avg.spread) < 1e-10
    assert len(avg.members) == 4 and avg.frf.name == "FRF_EVa"


def test_average_of_a_nonlinear_plant_shows_the_distortion():
    avg = average_frf(four_frfs(0.3))
    assert distortion_summary(avg) > 1e-2
    assert np.median(avg.spread) == pytest.approx(avg.distortion)
    # Noise-free data: the spread is distortion, not noise.
    assert np.max(avg.noise_spread) < 1e-6 * avg.distortion


def _frf(lines, values, variance, name):
    return FRF(name, np.asarray(lines), np.asarray(values, complex), np.asarray(variance, float),
               n_periods=15, fs_hz=FS_HZ, n_per_period=N)


def test_average_on_common_lines_by_hand():
    a = _frf([3, 4, 5], [9.0, 1.0, 2.0], [0.0, 0.0, 1e-4], "a")
    b = _frf([4, 5, 6], [1.1, 2.0, 7.0], [0.0, 2e-4, 0.0], "b")
    c = _frf([4, 5], [0.9, 2.0], [0.0, 3e-4], "c")
    d = _frf([2, 4, 5], [3.0, 1.0 + 0.2j, 2.0], [0.0, 0.0, 4e-4], "d")
    avg = average_frf([a, b, c, d])
    assert avg.lines.tolist() == [4, 5]
    mean = (1.0 + 1.1 + 0.9 + 1.0 + 0.2j) / 4
    assert avg.frf.values[0] == pytest.approx(mean)
    dev2 = [abs(v - mean) ** 2 for v in (1.0, 1.1, 0.9, 1.0 + 0.2j)]
    assert avg.spread[0] == pytest.approx(np.sqrt(np.mean(dev2)) / abs(mean), rel=1e-12)
    assert avg.spread[1] == 0.0
    assert avg.frf.variance[0] == 0.0 and avg.frf.variance[1] == pytest.approx(10e-4 / 16)
    assert avg.noise_spread[1] == pytest.approx(np.sqrt(0.75 * 2.5e-4) / 2.0)
    assert distortion_summary(avg, band_hz=(0.0, 4.5 * FS_HZ / N), statistic="max") == avg.spread[0]
    with pytest.raises(FRFError, match="equal"):
        average_frf([a, b], lines="equal")
    with pytest.raises(FRFError, match="no line in common"):
        average_frf([a, _frf([7, 8], [1, 1], [0, 0], "e")])
    with pytest.raises(FRFError, match="n_per_period"):
        average_frf([a, FRF("f", np.array([3]), np.ones(1), np.zeros(1), 15, FS_HZ, 2 * N)])


# --------------------------------------------------------------------------------------------
# MIMO and decoupling

# A 2x2 test plant: G[o][i] = (b, a) from input i to output o.
PLANT = [[(B4, A4), (0.3 * B4b, A4b)],
         [(0.5 * B4b, A4b), (0.8 * B4, A4)]]


def simulate_2x2(u):
    return np.stack([sum(simulate(*PLANT[o][i], u[:, i]) for i in range(2)) for o in range(2)], axis=1)


def mimo_experiments(n_periods, noise=0.0):
    s1 = schroeder_multisine(BAND_HZ, N, FS_HZ, 0.02)
    s2 = random_phase_multisine(BAND_HZ, N, FS_HZ, 0.02, seed=9)
    common = repeat_periods(np.stack([s1.signal, s1.signal], axis=1), n_periods)
    differential = repeat_periods(np.stack([-s2.signal, s2.signal], axis=1), n_periods)
    rng = np.random.default_rng(8)
    xs, ys = [common, differential], []
    for u in xs:
        y = simulate_2x2(u)
        ys.append(y + rng.normal(0.0, noise * np.std(y), y.shape))
    return xs, ys, s1.lines


def test_frf_matrix_recovers_a_known_2x2_system():
    xs, ys, lines = mimo_experiments(7)
    g = measure_frf_matrix(xs, ys, N, lines, FS_HZ, max_periods=4)
    assert g.values.shape == (lines.size, 2, 2) and g.n_periods == (4, 4)
    for o in range(2):
        for i in range(2):
            ge = exact(*PLANT[o][i], lines)
            assert np.max(np.abs(g.values[:, o, i] - ge)) < 1e-10 * np.max(np.abs(ge))
    assert np.allclose(g.input_condition, 1.0)  # common and differential mode are orthogonal


def test_frf_matrix_variance_with_output_noise():
    xs, ys, lines = mimo_experiments(18, noise=1e-3)
    m = 15
    xp = [split_periods(x, N)[3:] for x in xs]
    yp = [split_periods(y, N)[3:] for y in ys]
    g = frf_matrix(xp, yp, lines, FS_HZ)
    truth = np.stack([np.stack([exact(*PLANT[o][i], lines) for i in range(2)], -1) for o in range(2)], 1)
    assert xp[0].shape[0] == m
    assert np.mean(np.abs(g.values - truth) ** 2 / g.variance) == pytest.approx(1.0, abs=0.25)


def test_frf_matrix_rejects_dependent_experiments():
    xs, ys, lines = mimo_experiments(3)
    xp = [split_periods(xs[0], N)] * 2
    yp = [split_periods(ys[0], N)] * 2
    with pytest.raises(SingularInputError, match="independent"):
        frf_matrix(xp, yp, lines, FS_HZ)
    with pytest.raises(FRFError, match="one experiment per input"):
        frf_matrix(xp[:1], yp[:1], lines, FS_HZ)


def test_paper_rotations_and_modal_coordinates():
    assert np.allclose(U_PAPER @ U_PAPER.T, np.eye(2)) and np.allclose(VT_PAPER @ VT_PAPER.T, np.eye(2))
    assert np.allclose(to_modal(np.array([[1.0, 1.0], [-1.0, 1.0]])),
                       [[np.sqrt(2), 0.0], [0.0, np.sqrt(2)]])


def test_decoupling_a_symmetric_system_is_exact():
    rng = np.random.default_rng(0)
    st = rng.normal(size=20) + 1j * rng.normal(size=20)
    sr = rng.normal(size=20) + 1j * rng.normal(size=20)
    diag = np.zeros((20, 2, 2), complex)
    diag[:, 0, 0], diag[:, 1, 1] = st, sr
    g = U_PAPER @ diag @ VT_PAPER
    d = decouple(g)
    assert np.allclose(d.sigma_t, st, rtol=1e-13) and np.allclose(d.sigma_r, sr, rtol=1e-13)
    assert np.max(d.ratio) < 1e-14


def test_decoupling_ratio_of_asymmetric_systems_by_hand():
    # Two uncoupled cylinders of unequal gain g1, g2: U^T diag(g1, g2) V = 1/2 [[g1+g2, g2-g1],
    # [g2-g1, g1+g2]], so both row ratios are |g2 - g1| / |g1 + g2|.
    g1, g2 = 1.0 + 0.5j, 3.0 - 0.2j
    d = decouple(np.array([[g1, 0.0], [0.0, g2]]))
    assert d.row_ratio[0] == pytest.approx([abs(g2 - g1) / abs(g1 + g2)] * 2, rel=1e-12)
    # General: G = U [[a, b], [c, e]] V^T gives row ratios |b|/|a| and |c|/|e|.
    core = np.array([[[2.0, 0.2j], [-0.3, 1.0]], [[1.0, 0.5], [0.1, -4.0]]])
    d = decouple(U_PAPER @ core @ VT_PAPER)
    assert np.allclose(d.row_ratio, [[0.1, 0.3], [0.5, 0.025]], rtol=1e-12)
    assert np.allclose(d.ratio, [0.3, 0.5])
    assert coupling_summary(d, statistic="max") == pytest.approx(0.5)
    assert coupling_summary(d, statistic="median") == pytest.approx(0.4)


def test_decoupling_of_a_measured_matrix_over_a_band():
    xs, ys, lines = mimo_experiments(6)
    g = measure_frf_matrix(xs, ys, N, lines, FS_HZ, max_periods=3)
    d = decouple(g)
    assert np.array_equal(d.lines, lines)
    truth = np.stack([np.stack([exact(*PLANT[o][i], lines) for i in range(2)], -1) for o in range(2)], 1)
    dt = U_PAPER.T @ truth @ VT_PAPER.T
    expected = np.maximum(np.abs(dt[:, 0, 1]) / np.abs(dt[:, 0, 0]), np.abs(dt[:, 1, 0]) / np.abs(dt[:, 1, 1]))
    band = (5.0, 20.0)
    sel = (g.frequencies_hz >= 5.0) & (g.frequencies_hz <= 20.0)
    assert coupling_summary(d, band_hz=band) == pytest.approx(np.median(expected[sel]), rel=1e-8)
    with pytest.raises(FRFError, match="band_hz"):
        coupling_summary(d, band_hz=(45.0, 48.0))
