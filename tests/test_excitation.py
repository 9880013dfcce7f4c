"""Periodic excitation signals: periodicity, level, lines, crest factor, argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.identification.excitation import (
    Excitation,
    ExcitationError,
    band_lines,
    periodic_random,
    random_phase_multisine,
    repeat_periods,
    schroeder_multisine,
    standard_excitations,
    swept_sine,
)

FS_HZ = 100.0
N = 1024
BAND_HZ = (0.5, 10.0)
RMS_M = 0.02


@pytest.fixture(scope="module")
def excitations() -> list[Excitation]:
    return standard_excitations(BAND_HZ, N, FS_HZ, RMS_M, seed=7)


def test_standard_set_has_the_four_kinds(excitations):
    assert [e.kind for e in excitations] == [
        "periodic_random", "swept_sine", "random_phase_multisine", "schroeder_multisine"]
    for e in excitations:
        assert e.n_samples == N and e.fs_hz == FS_HZ
        assert e.period_s == pytest.approx(N / FS_HZ, rel=1e-15)


def test_band_lines_are_the_bins_in_the_band():
    lines = band_lines(BAND_HZ, N, FS_HZ)
    df = FS_HZ / N
    assert lines[0] == int(np.ceil(0.5 / df)) and lines[-1] == int(np.floor(10.0 / df))
    assert np.all(np.diff(lines) == 1)
    # Edges exactly on a line are included; DC and Nyquist never are.
    assert band_lines((2 * df, 5 * df), N, FS_HZ).tolist() == [2, 3, 4, 5]
    assert band_lines((0.0, FS_HZ / 2), 8, FS_HZ).tolist() == [1, 2, 3]


@pytest.mark.parametrize("index", range(4))
def test_rms_is_the_requested_level(excitations, index):
    e = excitations[index]
    assert abs(np.sqrt(np.mean(e.signal**2)) - RMS_M) < 1e-12 * RMS_M
    assert e.rms == pytest.approx(RMS_M, rel=1e-12)


@pytest.mark.parametrize("index", range(4))
def test_excited_lines_lie_in_the_band(excitations, index):
    e = excitations[index]
    f = e.frequencies_hz
    assert f.min() >= BAND_HZ[0] and f.max() <= BAND_HZ[1]
    assert np.all(np.diff(e.lines) > 0)
    band = band_lines(BAND_HZ, N, FS_HZ)
    if e.kind == "swept_sine":
        assert np.isin(e.lines, band).all() and e.lines.size >= 0.9 * band.size
    else:
        assert np.array_equal(e.lines, band)


@pytest.mark.parametrize("index", range(4))
def test_repeated_periods_have_energy_only_on_multiples_of_the_repeat(excitations, index):
    e = excitations[index]
    x3 = repeat_periods(e, 3)
    assert x3.shape == (3 * N,)
    power = np.abs(np.fft.rfft(x3)) ** 2
    off = np.arange(power.size) % 3 != 0
    assert power[off].sum() < 1e-24 * power.sum()


@pytest.mark.parametrize("kind", ["periodic_random", "random_phase_multisine", "schroeder_multisine"])
def test_band_limited_signals_have_power_only_on_their_lines(excitations, kind):
    e = next(x for x in excitations if x.kind == kind)
    power = np.abs(e.spectrum) ** 2
    mask = np.zeros(power.size, bool)
    mask[e.lines] = True
    assert power[~mask].sum() < 1e-24 * power.sum()
    assert e.band_power_fraction == pytest.approx(1.0, abs=1e-12)


def test_swept_sine_is_continuous_over_the_period_boundary_and_sweeps_up(excitations):
    e = next(x for x in excitations if x.kind == "swept_sine")
    x = e.signal
    jump = abs(x[0] - x[-1])
    assert jump <= np.max(np.abs(np.diff(x))) * 1.1  # no larger step than inside the sweep
    assert e.band_power_fraction > 0.95
    # Zero crossings are denser at the end than at the start: the frequency rises.
    quarter = N // 4
    crossings = [np.count_nonzero(np.diff(np.sign(x[i:i + quarter])))
                 for i in (0, 3 * quarter)]
    assert crossings[1] > 3 * crossings[0]


def test_swept_sine_closes_its_phase_for_odd_line_sums():
    # The phase at the period end is a multiple of 2 pi, so the signal keeps rising through the
    # boundary as it does through every zero crossing: no reversal of the slope (a kink).
    df = FS_HZ / N
    for band in [(5 * df, 50 * df), (5 * df, 51 * df)]:  # k1 + k2 odd, then even
        x = swept_sine(band, N, FS_HZ, 1.0).signal
        assert abs(x[0] - x[-1]) <= np.max(np.abs(np.diff(x))) * 1.1
        assert (x[0] - x[-1]) > 0 and (x[1] - x[0]) > 0


def test_schroeder_crest_factor_is_low(excitations):
    by_kind = {e.kind: e for e in excitations}
    schroeder = by_kind["schroeder_multisine"].crest_factor
    random_phase = by_kind["random_phase_multisine"].crest_factor
    assert schroeder < 2.0
    assert schroeder < random_phase - 0.8


def test_seeds_give_reproducible_and_distinct_realisations():
    a = random_phase_multisine(BAND_HZ, N, FS_HZ, RMS_M, seed=1)
    b = random_phase_multisine(BAND_HZ, N, FS_HZ, RMS_M, seed=1)
    c = random_phase_multisine(BAND_HZ, N, FS_HZ, RMS_M, seed=2)
    assert np.array_equal(a.signal, b.signal)
    assert np.array_equal(a.lines, c.lines)
    assert np.max(np.abs(a.signal - c.signal)) > 0.1 * RMS_M
    # Equal amplitudes on the lines, whatever the phases.
    mags = np.abs(c.spectrum[c.lines])
    assert np.ptp(mags) < 1e-10 * mags.mean()
    # The periodic random sequence has random amplitudes.
    pr = periodic_random(BAND_HZ, N, FS_HZ, RMS_M, seed=1)
    pmags = np.abs(pr.spectrum[pr.lines])
    assert np.std(pmags) > 0.3 * np.mean(pmags)


def test_standard_set_uses_seed_and_seed_plus_one():
    std = standard_excitations(BAND_HZ, N, FS_HZ, RMS_M, seed=3)
    assert np.array_equal(std[0].signal, periodic_random(BAND_HZ, N, FS_HZ, RMS_M, seed=3).signal)
    assert np.array_equal(std[2].signal, random_phase_multisine(BAND_HZ, N, FS_HZ, RMS_M, seed=4).signal)


def test_excitation_arrays_are_read_only(excitations):
    with pytest.raises(ValueError):
        excitations[0].signal[0] = 1.0
    with pytest.raises(ValueError):
        excitations[0].lines[0] = 0


def test_repeat_periods_keeps_the_phase_and_channels():
    period = np.arange(5.0)
    assert repeat_periods(period, 2).tolist() == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4]
    two = repeat_periods(np.stack([period, -period], axis=1), 3)
    assert two.shape == (15, 2) and np.array_equal(two[5:10, 1], -period)


@pytest.mark.parametrize("call, argument", [
    (lambda: schroeder_multisine((0.5, 60.0), N, FS_HZ, RMS_M), "band_hz"),
    (lambda: schroeder_multisine((-1.0, 10.0), N, FS_HZ, RMS_M), "band_hz"),
    (lambda: schroeder_multisine((10.0, 5.0), N, FS_HZ, RMS_M), "band_hz"),
    (lambda: schroeder_multisine((0.5,), N, FS_HZ, RMS_M), "band_hz"),
    (lambda: schroeder_multisine((1.0, 1.1), 64, FS_HZ, RMS_M), "n_samples"),
    (lambda: schroeder_multisine(BAND_HZ, 10.5, FS_HZ, RMS_M), "n_samples"),
    (lambda: schroeder_multisine(BAND_HZ, N, 0.0, RMS_M), "fs_hz"),
    (lambda: periodic_random(BAND_HZ, N, FS_HZ, 0.0), "rms"),
    (lambda: random_phase_multisine(BAND_HZ, N, FS_HZ, float("nan")), "rms"),
    (lambda: random_phase_multisine(BAND_HZ, N, FS_HZ, RMS_M, seed=-1), "seed"),
    (lambda: swept_sine(BAND_HZ, N, FS_HZ, RMS_M, line_threshold=1.5), "line_threshold"),
    (lambda: swept_sine((1.0, 1.06), 2000, FS_HZ, RMS_M), "n_samples"),
    (lambda: repeat_periods(np.ones(4), 0), "n_periods"),
])
def test_invalid_arguments_are_named(call, argument):
    with pytest.raises(ExcitationError, match=argument):
        call()
    assert issubclass(ExcitationError, ValueError)
