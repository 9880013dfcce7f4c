"""Tests of cosim.tracks: the synthetic ISO 5008-like tracks and the profile CSV format."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from scipy import integrate

from sprayboom.models import profiles as profile_module, tracks
from sprayboom.models.profiles import ProfileError, TrackProfile, read_profile_csv, write_profile_csv
from sprayboom.models.tracks import (BUILTIN_TRACKS, ROUGH, SMOOTH, coherence_rho, displacement_psd, fit_slope,
                                     generate_track, iso8608_class, left_right_coherence, profile_rms, spectral_lines)

SPECS = [SMOOTH, ROUGH]
IDS = [s.name for s in SPECS]


@pytest.fixture(scope="module")
def profiles() -> dict[str, TrackProfile]:
    return {spec.name: generate_track(spec) for spec in SPECS}


def band_lines(spec) -> np.ndarray:
    """Indices k of the FFT lines k / L inside [n_min, n_max], worked out here, not by the module.

    n_min = 0.1 cycles/m need not be a line: on the 35 m track 0.1 * L = 3.5, the first line is
    k = 4 (0.114 cycles/m)."""
    k = np.arange(1, spec.n_samples // 2)
    n = k / spec.length_m
    return k[(n >= spec.n_min - 1e-12) & (n <= spec.n_max + 1e-12)]


def from_one_over_l(spec):
    """The spec with the band starting at the first line, n_min = 1/L (long waves included):
    the high-coherence end that the built-in tracks (n_min = 0.1 cycles/m) leave out."""
    return dataclasses.replace(spec, n_min=1.0 / spec.length_m)


# --- the built-in specs ----------------------------------------------------------------------

def test_builtin_tracks_match_the_fmu_parameter():
    assert BUILTIN_TRACKS == {1: SMOOTH, 2: ROUGH}
    assert (SMOOTH.length_m, ROUGH.length_m) == (100.0, 35.0)
    assert (SMOOTH.road_class, ROUGH.road_class) == ("B", "D")
    assert SMOOTH.speed_m_s * 3.6 == pytest.approx(12.0)
    assert ROUGH.speed_m_s * 3.6 == pytest.approx(5.0)
    assert SMOOTH.waviness == ROUGH.waviness == 2.0
    # Artificial tracks on level ground: no wavelengths beyond 10 m (module docstring).
    assert SMOOTH.n_min == ROUGH.n_min == tracks.ARTIFICIAL_TRACK_N_MIN == 0.1
    assert SMOOTH.n_max == ROUGH.n_max == 5.0
    assert SMOOTH.seed != ROUGH.seed


def test_iso8608_class_geometric_means_and_boundaries():
    for k, letter in enumerate("ABCDEFGH"):
        lower, mean, upper = tracks.ISO8608_CLASSES[letter]
        assert mean == pytest.approx(16e-6 * 4**k)
        assert iso8608_class(mean) == letter
        if k > 0:
            assert lower == pytest.approx(mean / 2)
            assert iso8608_class(lower * 0.999) == "ABCDEFGH"[k - 1]
        if k < 7:
            assert upper == pytest.approx(mean * 2)
    assert iso8608_class(32e-6) == "B"  # a boundary belongs to the rougher class
    with pytest.raises(ValueError):
        iso8608_class(0.0)


def test_docstring_rms_numbers_are_the_computed_ones():
    # The module docstring quotes these; this keeps the text and the code together.
    assert round(SMOOTH.rms_m * 1e3, 2) == 2.57
    assert round(ROUGH.rms_m * 1e3, 2) == 10.02
    # Every column of the "Built-in tracks" table is the spec's.
    rows = {m["name"]: m for m in re.finditer(
        r"^(?P<name>smooth|rough)\s+(?P<length>\S+) m\s+(?P<spacing>\S+) m\s+(?P<cls>[A-H])\s+"
        r"(?P<gd>\S+)\s+(?P<n_lo>\S+) - (?P<n_hi>\S+)\s+(?P<rms>\S+)\s+(?P<speed>\S+) km/h$",
        tracks.__doc__, re.MULTILINE)}
    assert sorted(rows) == ["rough", "smooth"]
    for spec in SPECS:
        row = rows[spec.name]
        assert float(row["length"]) == spec.length_m
        assert float(row["spacing"]) == spec.spacing_m
        assert row["cls"] == spec.road_class
        assert float(row["gd"]) == pytest.approx(spec.gd_n0, rel=1e-12)
        assert (float(row["n_lo"]), float(row["n_hi"])) == (spec.n_min, spec.n_max)
        assert row["rms"] == f"{spec.rms_m * 1e3:.2f}"
        assert float(row["speed"]) == pytest.approx(spec.speed_m_s * 3.6, rel=1e-12)
    prose = " ".join(tracks.__doc__.split())
    assert (f"The RMS is then {SMOOTH.rms_m * 1e3:.1f} mm (smooth) and "
            f"{ROUGH.rms_m * 1e3:.1f} mm (rough)") in prose
    # The RMS of the n_min = 1/L era must not survive anywhere in the text.
    assert "11.31" not in tracks.__doc__ and "26.73" not in tracks.__doc__
    # Nearly all of the variance is inside 0.1 - 5 cycles/m: nothing longer than 10 m waves
    # (with n_min = 1/L the smooth track had 11.31 mm in all against 2.50 mm in this band).
    for spec in SPECS:
        in_band = math.sqrt(spec.psd_integral(0.1, 5.0))
        assert spec.rms_m == pytest.approx(in_band, rel=0.05)


def test_spec_validation():
    with pytest.raises(ValueError, match="class D, not road_class 'B'"):
        dataclasses.replace(SMOOTH, gd_n0=1024e-6)
    with pytest.raises(ValueError, match="Nyquist"):
        dataclasses.replace(SMOOTH, n_max=10.0)  # 1 / (2 * 0.05 m) = 10 cycles/m
    with pytest.raises(ValueError, match="integer"):
        dataclasses.replace(SMOOTH, length_m=100.02)
    with pytest.raises(ValueError, match="spacing_m"):
        dataclasses.replace(SMOOTH, spacing_m=-0.05)
    with pytest.raises(ValueError, match="road_class"):
        dataclasses.replace(SMOOTH, road_class="Z")


# --- the generated profiles ------------------------------------------------------------------

@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_length_and_spacing(spec, profiles):
    p = profiles[spec.name]
    assert p.spec is spec
    assert p.n_samples == round(spec.length_m / spec.spacing_m) + 1
    assert p.distance_m[0] == 0.0
    assert p.distance_m[-1] == spec.length_m
    assert p.length_m == spec.length_m
    np.testing.assert_allclose(np.diff(p.distance_m), spec.spacing_m, rtol=1e-9)
    assert p.uniform_spacing_m() == pytest.approx(spec.spacing_m, rel=1e-12)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_psd_slope_is_minus_two_and_level_is_the_class(spec, profiles):
    for side in ("left", "right"):
        n, g = displacement_psd(profiles[spec.name], side)
        fit = fit_slope(n, g, (spec.n_min, spec.n_max))  # the synthesised band
        assert fit.n_lines == band_lines(spec).size  # all its lines: 491 smooth, 172 rough
        assert abs(fit.slope + 2.0) < 0.15, fit
        assert fit.gd_n0 == pytest.approx(spec.gd_n0, rel=0.1)
        assert iso8608_class(fit.gd_n0) == spec.road_class


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_periodogram_lines_carry_the_psd_cell_integrals(spec, profiles):
    # Deterministic amplitudes: every line's estimate is the cell average of G_d, nothing random.
    n, g = displacement_psd(profiles[spec.name], "left", method="periodogram")
    dn = 1.0 / spec.length_m
    inside = np.isin(np.rint(n * spec.length_m), band_lines(spec))
    assert np.count_nonzero(inside) == band_lines(spec).size
    expected = spec.psd_integral(n[inside] - dn / 2, n[inside] + dn / 2) / dn
    np.testing.assert_allclose(g[inside], expected, rtol=1e-9)
    assert np.all(g[~inside] < 1e-20 * g[inside].max())  # nothing outside the band


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_rms_equals_the_psd_integral(spec, profiles):
    lo, hi = spec.band_edges_cyc_m
    # The outer edges of the first and the last line's cell (0.095 - 5.005 cycles/m smooth,
    # 0.1 - 5.014 rough, whose first line is 4 / 35 m).
    k = band_lines(spec)
    assert (lo, hi) == pytest.approx(((k[0] - 0.5) / spec.length_m,
                                      (k[-1] + 0.5) / spec.length_m), rel=1e-12)
    # Integrated numerically here, independently of the module's closed form.
    model = lambda n: spec.gd_n0 * (n / 0.1) ** -2.0  # noqa: E731
    variance, _ = integrate.quad(model, lo, hi, points=[lo * 4, lo * 16], limit=200)
    rms_left = profile_rms(profiles[spec.name], "left")
    rms_right = profile_rms(profiles[spec.name], "right")
    assert rms_left == pytest.approx(math.sqrt(variance), rel=1e-6)
    assert rms_left == pytest.approx(spec.rms_m, rel=1e-12)
    assert rms_right == pytest.approx(rms_left, rel=1e-12)


def test_rms_is_of_a_plausible_order(profiles):
    for side in ("left", "right"):
        assert 0.002 < profile_rms(profiles["smooth"], side) < 0.005  # a few mm
        assert 0.007 < profile_rms(profiles["rough"], side) < 0.015  # about 1 cm
    # Class D has 16 times the PSD of class B: about 4 times the RMS over the same band.
    ratio = profile_rms(profiles["rough"], "left") / profile_rms(profiles["smooth"], "left")
    assert ratio == pytest.approx(4.0, rel=0.05)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_zero_mean_and_closed(spec, profiles):
    p = profiles[spec.name]
    assert p.is_closed
    for z in (p.z_left_m, p.z_right_m):
        assert z[-1] == z[0]
        assert abs(z[:-1].mean()) < 1e-15


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_profile_is_the_periodic_sum_of_its_lines(spec, profiles):
    p = profiles[spec.name]
    lines = spectral_lines(spec)
    step = spec.spacing_m
    for side in ("left", "right"):
        z = p.elevation(side)
        np.testing.assert_allclose(lines.elevation_m(p.distance_m, side), z, rtol=0, atol=1e-12)
        # One spacing past the end is the second sample, the end is the first: no seam.
        past_end = lines.elevation_m(np.array([spec.length_m, spec.length_m + step]), side)
        np.testing.assert_allclose(past_end, z[:2], rtol=0, atol=1e-12)
        # Across the seam, z(L + dx) - z(L - dx) is no bigger than two ordinary steps.
        assert abs(z[1] - z[-2]) <= 2 * np.abs(np.diff(z)).max()


def test_same_seed_reproduces_and_other_seed_differs(profiles):
    again = generate_track(SMOOTH)
    assert np.array_equal(again.z_left_m, profiles["smooth"].z_left_m)
    assert np.array_equal(again.z_right_m, profiles["smooth"].z_right_m)
    other = generate_track(dataclasses.replace(SMOOTH, seed=SMOOTH.seed + 1))
    assert np.max(np.abs(other.z_left_m - again.z_left_m)) > 0.5 * SMOOTH.rms_m
    assert profile_rms(other, "left") == pytest.approx(SMOOTH.rms_m, rel=1e-12)


def test_profile_arrays_are_read_only(profiles):
    with pytest.raises(ValueError):
        profiles["smooth"].z_left_m[0] = 1.0


# --- left / right coherence ------------------------------------------------------------------

def test_coherence_model_is_the_isotropic_surface():
    # rho = cross / auto spectrum of line sections B apart through S(kappa) ~ kappa^-3.
    width_m = 1.8
    for n in (0.02, 0.1, 0.3):
        section = lambda m: (n * n + m * m) ** -1.5  # noqa: E731
        auto = integrate.quad(section, 0, np.inf)[0]
        cross = integrate.quad(section, 0, np.inf, weight="cos", wvar=2 * np.pi * width_m)[0]
        assert coherence_rho(n, width_m) == pytest.approx(cross / auto, rel=1e-6)
    assert coherence_rho(0.0, width_m) == 1.0
    assert np.all(coherence_rho(np.array([0.1, 5.0]), 0.0) == 1.0)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_coherence_high_at_low_n_and_low_at_high_n(spec):
    # The built-in tracks have no lines below 0.1 cycles/m (model rho <= 0.55 there), so the
    # high-coherence end is tested on the same track with its band extended down to 1/L.
    wide = from_one_over_l(spec)
    edges = [0.5 / spec.length_m, 0.06, 1.0, 5.01]
    _, coh = left_right_coherence(generate_track(wide), edges)
    assert coh[0] > 0.8, coh  # wavelengths > 17 m: both wheels alike (model rho^2 >= 0.6)
    assert coh[2] < 0.02, coh  # wavelengths < 1 m: independent (model ~ 0, estimate ~ 1/M)
    assert coh[0] > coh[1] > coh[2]


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_builtin_coherence_is_partial_at_low_n_and_low_at_high_n(spec, profiles):
    lines = spectral_lines(spec)
    length = spec.length_m
    # The longest wave is the first line at or above 0.1 cycles/m (10 m).
    assert lines.n_cyc_m[0] == pytest.approx(band_lines(spec)[0] / length, rel=1e-12)
    assert lines.n_cyc_m[0] >= tracks.ARTIFICIAL_TRACK_N_MIN > lines.n_cyc_m[0] - 1 / length
    # There the model gives rho = 0.55 (the module docstring's value at 0.1 cycles/m), and
    # no line of the track is more coherent than that.
    rho = coherence_rho(lines.n_cyc_m, spec.track_width_m)
    assert coherence_rho(0.1, spec.track_width_m) == pytest.approx(0.55, abs=0.005)
    assert rho.max() == rho[0] <= coherence_rho(0.1, spec.track_width_m)
    assert rho[0] > 0.45  # 0.55 smooth (0.1 cycles/m), 0.49 rough (0.114 cycles/m)
    # Wavelengths < 1 m are independent on the generated track itself: model rho ~ 0, so the
    # estimate is only the floor of independent lines, sum a^4 / (sum a^2)^2 (1/M for M equal
    # lines): 0.005 smooth, 0.015 rough (far fewer lines on 35 m).
    _, coh = left_right_coherence(profiles[spec.name], [1.0, spec.n_max + 0.01])
    power = lines.amplitude_m[lines.n_cyc_m >= 1.0] ** 2
    floor = np.sum(power**2) / np.sum(power) ** 2
    assert floor < 0.02
    assert coh[0] < 3 * floor, (coh, floor)


@pytest.mark.parametrize("wide", [False, True], ids=["builtin", "n_min_1_over_L"])
def test_coherence_ensemble_equals_the_model(wide):
    # Over many seeds, E[cos(phase_R - phase_L)] per line is rho(n): the designed coherence.
    spec = from_one_over_l(ROUGH) if wide else ROUGH
    seeds = 400
    draws = [spectral_lines(dataclasses.replace(spec, seed=s)) for s in range(seeds)]
    cosines = np.mean([np.cos(d.phase_right_rad - d.phase_left_rad) for d in draws], axis=0)
    rho = coherence_rho(spectral_lines(spec).n_cyc_m, spec.track_width_m)
    # cos(offset) has a standard deviation <= 1/sqrt(2): 5 sigma over 400 seeds.
    np.testing.assert_allclose(cosines, rho, rtol=0, atol=5 / math.sqrt(2 * seeds))
    assert rho[-1] < 1e-6  # the test reaches independent lines ...
    if wide:
        assert rho[0] > 0.9  # ... and, from n = 1/L, nearly identical ones: the whole range
    else:
        assert 0.45 < rho[0] < 0.55  # ... and the built-in's first line, 4 / 35 m: rho = 0.49


def test_identical_tracks_when_width_is_zero():
    p = generate_track(dataclasses.replace(ROUGH, track_width_m=0.0))
    np.testing.assert_allclose(p.z_right_m, p.z_left_m, rtol=0, atol=1e-15)


# --- estimators on a non-periodic record -----------------------------------------------------

def test_welch_on_a_non_periodic_record(profiles):
    p = profiles["smooth"]
    cut = TrackProfile(p.distance_m[:1500], p.z_left_m[:1500], p.z_right_m[:1500])
    assert not cut.is_closed
    n, g = displacement_psd(cut, "left")  # auto -> Welch
    fit = fit_slope(n, g, (0.1, 4.0))
    assert abs(fit.slope + 2.0) < 0.15, fit
    with pytest.raises(ValueError, match="side"):
        displacement_psd(cut, "middle")


def test_non_uniform_spacing_is_refused():
    p = TrackProfile(np.array([0.0, 0.1, 0.3, 0.4]), np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match="uniformly spaced"):
        displacement_psd(p, "left")


# --- CSV -------------------------------------------------------------------------------------

@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_csv_round_trip_is_exact(spec, profiles, tmp_path):
    path = tmp_path / f"{spec.name}.csv"
    write_profile_csv(path, profiles[spec.name])
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == "distance,z_left,z_right"
    assert text.splitlines()[2].startswith("0.05,")  # distances print as short decimals
    back = read_profile_csv(path)
    assert back.spec is None
    for attr in ("distance_m", "z_left_m", "z_right_m"):
        assert np.array_equal(getattr(back, attr), getattr(profiles[spec.name], attr))
    assert back.is_closed


def test_csv_accepts_crlf_and_trailing_blank_lines(tmp_path):
    path = tmp_path / "crlf.csv"
    path.write_bytes(b"distance,z_left,z_right\r\n0,0.001,-2e-3\r\n0.5,+.5,1E-3\r\n\r\n  \n")
    p = read_profile_csv(path)
    np.testing.assert_array_equal(p.distance_m, [0.0, 0.5])
    np.testing.assert_array_equal(p.z_left_m, [0.001, 0.5])
    np.testing.assert_array_equal(p.z_right_m, [-0.002, 0.001])


HEADER = "distance,z_left,z_right\n"
MALFORMED = {
    # name: (file content, line named, words in the message)
    "empty": ("", 1, "empty file"),
    "wrong_header": ("distance,left,right\n0,0,0\n1,0,0\n", 1, "header"),
    "header_spaces": ("distance, z_left, z_right\n0,0,0\n1,0,0\n", 1, "header"),
    "bom": ("\ufeff" + HEADER + "0,0,0\n1,0,0\n", 1, "byte-order mark"),
    "two_columns": (HEADER + "0,0,0\n1,0\n", 3, "2 columns"),
    "four_columns": (HEADER + "0,0,0,0\n1,0,0\n", 2, "4 columns"),
    "non_numeric": (HEADER + "0,0,0\n1,abc,0\n", 3, "z_left = 'abc' is not a number"),
    "space_in_number": (HEADER + "0,0,0\n1,0, 0.1\n", 3, "z_right"),
    "quoted": (HEADER + '0,0,0\n"1",0,0\n', 3, "distance"),
    "empty_field": (HEADER + "0,0,0\n1,,0\n", 3, "z_left = ''"),
    "nan": (HEADER + "0,0,0\n1,nan,0\n", 3, "not a finite number"),
    "inf": (HEADER + "0,0,-inf\n1,0,0\n", 2, "not a finite number"),
    "overflow": (HEADER + "0,0,0\n1e999,0,0\n", 3, "non-finite"),
    "equal_distance": (HEADER + "0,0,0\n1,0,0\n1,0,0\n", 4, "strictly increasing"),
    "decreasing": (HEADER + "0,0,0\n2,0,0\n1,0,0\n", 4, "strictly increasing"),
    "header_only": (HEADER, 1, "0 data rows"),
    "one_row": (HEADER + "0,0,0\n", 2, "1 data rows"),
    "blank_inside": (HEADER + "0,0,0\n\n1,0,0\n", 3, "blank line"),
}


@pytest.mark.parametrize("case", MALFORMED, ids=list(MALFORMED))
def test_malformed_csv_names_file_and_line(case, tmp_path):
    content, line, words = MALFORMED[case]
    path = tmp_path / f"{case}.csv"
    path.write_text(content, encoding="utf-8", newline="")
    with pytest.raises(ProfileError) as info:
        read_profile_csv(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert words in message, message
    assert info.value.line == line and info.value.path == str(path)
    assert isinstance(info.value, ValueError)


def test_non_ascii_bytes_are_refused_naming_file_line_and_column(tmp_path):
    path = tmp_path / "latin1.csv"
    path.write_bytes(HEADER.encode() + b"0,0,0\n1,0\xb5,0\n")
    with pytest.raises(ProfileError, match=r"latin1\.csv:3: z_left = '0\\\\xb5' is not a number"):
        read_profile_csv(path)


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_missing_or_unreadable_csv_names_file(kind, tmp_path):
    path = tmp_path / "nope.csv"
    if kind == "directory":
        path.mkdir()
    with pytest.raises(ProfileError) as info:
        read_profile_csv(path)
    assert str(info.value).startswith(f"{path}: cannot read profile"), str(info.value)
    assert info.value.line is None


def test_csv_reader_matches_the_documented_format():
    # The format the C reader implements is the one in the profiles module's docstring.
    assert profile_module.CSV_HEADER == "distance,z_left,z_right"
    assert "distance,z_left,z_right" in profile_module.__doc__
    assert "approximate iso 5008; they are not its ordinates" in tracks.__doc__.lower()
    assert "not the ordinates of ISO 5008" in tracks.ISO5008_NOTE


def test_committed_track_resources_are_what_the_generator_writes():
    """fmu_src/Track/resources/ is generated (python -m sprayboom.models.tracks); this fails when the
    synthesis changed without regenerating them, or the files were edited by hand."""
    from sprayboom.fmubuild.build import model_inputs

    packed = model_inputs("Track").resources
    generated = tracks.builtin_resources()
    assert set(packed) == set(generated) == set(tracks.BUILTIN_RESOURCES.values())
    for name, text in generated.items():
        assert packed[name].decode("utf-8") == text, f"fmu_src/Track/resources/{name} is stale"
