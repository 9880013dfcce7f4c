"""Ground profiles for the Track FMU: the built-in test tracks and the CSV profile format.

The built-in tracks approximate ISO 5008; they are NOT its ordinates
--------------------------------------------------------------------
ISO 5008 (agricultural wheeled tractors, whole-body vibration) defines a 100 m "smooth" and a
35 m "rough" artificial test track by tables of ordinates for the left and the right wheel track.
Those tables are not public and are not shipped here. The built-in tracks :data:`SMOOTH` (Track
FMU ``track = 1``) and :data:`ROUGH` (``track = 2``) only have the same lengths: they are random
profiles synthesised from the ISO 8608 displacement spectrum with a stated road class and a fixed
seed. A user who has the standard loads its ordinates as a CSV profile (``track = 0``, parameter
``profile``; format below). Results on the built-in tracks are not ISO 5008 results.

Road spectrum (ISO 8608)
------------------------
One-sided displacement PSD of each wheel track, in m^3 (= m^2 per cycle/m)::

    G_d(n) = G_d(n0) * (n / n0) ** (-w),   n0 = 0.1 cycles/m,  w = 2

ISO 8608 classes A..H (index k = 0..7) have the geometric-mean G_d(n0) = 16e-6 * 4**k m^3 and
boundaries a factor 2 either side (:data:`ISO8608_CLASSES`):

=====  ========================  ========================
class  G_d(n0) mean [1e-6 m^3]   G_d(n0) range [1e-6 m^3]
=====  ========================  ========================
A      16                        < 32
B      64                        32 - 128
C      256                       128 - 512
D      1024                      512 - 2048
E      4096                      2048 - 8192
F      16384                     8192 - 32768
G      65536                     32768 - 131072
H      262144                    >= 131072
=====  ========================  ========================

Built-in tracks (our choices, not the standard's)
-------------------------------------------------
======  ======  =======  =====  =============  ==========  =============  =======
name    length  spacing  class  G_d(n0) [m^3]  n [cyc/m]   RMS z [mm]     speed
======  ======  =======  =====  =============  ==========  =============  =======
smooth  100 m   0.05 m   B      64e-6          0.1 - 5     2.57           12 km/h
rough   35 m    0.05 m   D      1024e-6        0.1 - 5     10.02          5 km/h
======  ======  =======  =====  =============  ==========  =============  =======

(RMS z: each side, about the mean, over the whole band.)

- Classes: the smooth track stands for a compacted / concrete test track, so class B (the "good"
  class of ISO 8608); the rough one for a rough farm track, class D ("poor"), 16 times the PSD of
  the smooth one (4 times its RMS). Another class is a :func:`dataclasses.replace` of the spec
  away (``road_class`` and ``gd_n0`` must agree).
- Band start: ISO 5008's tracks are artificial tracks laid on level ground, so they carry no
  undulations much longer than a tractor. The built-in tracks keep wavelengths up to 10 m
  (``n_min`` = :data:`ARTIFICIAL_TRACK_N_MIN` = 0.1 cycles/m, 0.14 Hz at 5 km/h); a road
  spectrum down to 1/L would put most of the variance into the longest line and move the
  tractor as a slow manoeuvre rather than a vibration. The RMS is then 2.6 mm (smooth) and
  10.0 mm (rough).
- Speeds: 12 km/h on the smooth and 5 km/h on the rough track are the test speeds commonly
  quoted for ISO 5008 tests; we could not verify them against the standard, so they are an
  assumption. They are the defaults of :attr:`TrackSpec.speed_m_s` (the FMU's ``speed``).
- Spacing 0.05 m: a tractor tyre's contact length is 0.2 - 0.5 m, and the shortest wavelength
  kept, 1 / n_max = 0.2 m, gets 4 samples (a linearly interpolating reader then keeps about
  81 % of its amplitude, and the tyre's enveloping filters that wavelength out anyway).
- Band: n_min = 0.1 cycles/m (above); n_max = 5 cycles/m, which at
  12 km/h is 16.7 Hz and at 5 km/h is 6.9 Hz, above or at the tractor's highest modes (1 - 7 Hz).
  ISO 8608 classifies roads over about 0.011 - 2.83 cycles/m; above that the w = 2 line is
  extrapolated.

Synthesis (:func:`generate_track`)
----------------------------------
The profile is a sum of cosines on the FFT lines n_k = k / L of the track length L, for the lines
in [n_min, n_max], so it is exactly periodic with period L. Each line has a deterministic
amplitude a_k = sqrt(2 P_k), where P_k is the integral of G_d over the line's cell
[n_k - dn/2, n_k + dn/2], dn = 1/L, and a uniformly random phase. Deterministic (not Rayleigh)
amplitudes make the variance exact: it equals the integral of G_d over the cells of the first
and the last line, [n_first - dn/2, n_last + dn/2] (:attr:`TrackSpec.band_edges_cyc_m`,
:attr:`TrackSpec.rms_m`). n_min need not be a line: the smooth track's lines are k = 10 .. 500
(band 0.095 - 5.005 cycles/m), the rough track's k = 4 .. 175 (0.1 * 35 m = 3.5 is no line;
first line 0.114 cycles/m, band 0.1 - 5.014 cycles/m). There is no line at n = 0, so the mean
over a period is zero (what rounding leaves is removed).

Left/right coherence: each right line has the left line's amplitude and the left phase plus an
offset delta_k drawn from a wrapped normal distribution with E[exp(i delta_k)] = rho(n_k)
(variance -2 ln rho). Both sides then have the same amplitudes line by line (same PSD, same RMS,
exactly), the cross-spectrum is rho(n) G_d(n) and the coherence |gamma|^2 = rho^2, the same
second-order statistics as z_R = rho z_L + sqrt(1 - rho^2) z_indep, without that model's
random right-side amplitudes. rho(n) is that of an isotropic road surface with w = 2, at a lateral
separation B = ``track_width_m`` = 1.8 m (a typical tractor track width)::

    rho(n) = x K1(x),   x = 2 pi n B    (K1: modified Bessel function of the second kind)

(from the 2-D spectrum S(kappa) ~ kappa^-3 whose every line section has G ~ n^-2). It is
0.98 at 0.01, 0.80 at 0.05, 0.55 at 0.1, 0.23 at 0.2 and 0.011 at 0.5 cycles/m: wavelengths much
longer than the track width reach both wheels alike, shorter ones are independent. The built-in
tracks start at 0.1 cycles/m, so even their longest waves are only partly common to both sides
(rho <= 0.55, coherence <= 0.30); only a spec with a lower ``n_min`` reaches the high-coherence
end. ``track_width_m = 0`` gives identical tracks.

Random numbers come from ``numpy.random.default_rng(seed).random`` only (phase, then offset),
so a seed reproduces a track exactly. The Track FMU should embed the tables this module writes
rather than re-synthesise them, so that Python and C agree to the bit.

Profiles and their CSV format are in :mod:`sprayboom.models.profiles`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal, special

from sprayboom.common.checks import readonly
from sprayboom.common.errors import ModelError
from sprayboom.models.profiles import Side, TrackProfile, profile_csv_text

__all__ = [
    "BUILTIN_RESOURCES",
    "BUILTIN_TRACKS",
    "ISO5008_NOTE",
    "ISO8608_CLASSES",
    "N0_CYC_M",
    "ROUGH",
    "SMOOTH",
    "PsdFit",
    "SpectralLines",
    "TrackSpec",
    "coherence_rho",
    "displacement_psd",
    "fit_slope",
    "generate_track",
    "iso8608_class",
    "left_right_coherence",
    "profile_rms",
    "spectral_lines",
]


#: Reference spatial frequency of ISO 8608 [cycles/m].
N0_CYC_M = 0.1

#: ISO 8608 road classes: letter -> (lower bound, geometric mean, upper bound) of G_d(n0) [m^3].
ISO8608_CLASSES: dict[str, tuple[float, float, float]] = {
    letter: (0.0 if k == 0 else 8e-6 * 4**k, 16e-6 * 4**k, math.inf if k == 7 else 32e-6 * 4**k)
    for k, letter in enumerate("ABCDEFGH")
}

#: The plain statement for the FMU help and the README (one source for the wording).
ISO5008_NOTE = (
    "The built-in tracks (track = 1 smooth, 100 m; track = 2 rough, 35 m) approximate the ISO 5008 "
    "test tracks: they have the standard's lengths but are random profiles synthesised from the "
    "ISO 8608 road spectrum (class B and class D, fixed seeds), not the ordinates of ISO 5008, "
    "which are not public and not shipped. To run on the standard's tracks, load their ordinates "
    "as a CSV profile (track = 0, header distance,z_left,z_right, metres)."
)

_SIDES = ("left", "right")
# Integer-ness tolerance for length / spacing and line positions (relative).
_INT_TOL = 1e-9


def iso8608_class(gd_n0: float) -> str:
    """ISO 8608 class letter of a displacement PSD level.

    Parameters
    ----------
    gd_n0 : G_d(n0) at n0 = 0.1 cycles/m [m^3], > 0

    Returns
    -------
    str
        "A" .. "H"; a value on a boundary belongs to the rougher class.
    """
    if not (gd_n0 > 0 and math.isfinite(gd_n0)):
        raise ModelError(f"gd_n0 = {gd_n0!r} must be a finite number > 0 [m^3]")
    for letter, (lower, _, upper) in ISO8608_CLASSES.items():
        if lower <= gd_n0 < upper:
            return letter
    raise AssertionError("unreachable: the classes cover (0, inf)")


def coherence_rho(n_cyc_m: np.ndarray | float, track_width_m: float) -> np.ndarray:
    """Left/right correlation ratio rho(n) = x K1(x), x = 2 pi n B, of an isotropic w = 2 road.

    The cross-spectrum is rho(n) G_d(n) and the coherence rho(n)^2.

    Parameters
    ----------
    n_cyc_m : spatial frequency [cycles/m], >= 0
    track_width_m : lateral distance B between the wheel tracks [m], >= 0 (0: identical tracks)

    Returns
    -------
    numpy.ndarray
        rho in (0, 1], 1 at n = 0 or B = 0.
    """
    x = 2.0 * np.pi * np.abs(np.asarray(n_cyc_m, dtype=float)) * track_width_m
    rho = np.ones_like(x)
    positive = x > 0
    rho[positive] = x[positive] * special.k1(x[positive])
    return rho


@dataclass(frozen=True)
class TrackSpec:
    """How a synthetic track is generated (see the module docstring for the model).

    Parameters
    ----------
    name : short name ("smooth", "rough")
    length_m : track length L = period of the profile [m]; an integer multiple of spacing_m
    spacing_m : sample spacing [m]
    road_class : ISO 8608 class letter "A".."H"; must be the class of gd_n0
    gd_n0 : displacement PSD at n0 = 0.1 cycles/m [m^3]
    waviness : w, exponent of the PSD slope G ~ n^-w [-]
    n_min : lowest spatial frequency synthesised [cycles/m], >= 1/L
    n_max : highest spatial frequency synthesised [cycles/m], below the Nyquist frequency
        1 / (2 spacing_m)
    track_width_m : lateral distance between the left and right wheel tracks used by the
        coherence model [m] (0: identical tracks)
    seed : seed of numpy's default_rng
    speed_m_s : default test speed on this track [m/s]
    """

    name: str
    length_m: float
    spacing_m: float
    road_class: str
    gd_n0: float
    n_min: float
    n_max: float
    seed: int
    speed_m_s: float
    waviness: float = 2.0
    track_width_m: float = 1.8

    def __post_init__(self) -> None:
        where = f"TrackSpec {self.name!r}:"
        for attr in ("length_m", "spacing_m", "gd_n0", "waviness", "n_min", "n_max", "speed_m_s"):
            value = getattr(self, attr)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ModelError(f"{where} {attr} = {value!r} must be a finite number > 0")
        if not (math.isfinite(self.track_width_m) and self.track_width_m >= 0):
            raise ModelError(f"{where} track_width_m = {self.track_width_m!r} must be >= 0")
        seed_ok = isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool)
        if not (seed_ok and self.seed >= 0):
            raise ModelError(f"{where} seed = {self.seed!r} must be an integer >= 0")
        ratio = self.length_m / self.spacing_m
        if abs(ratio - round(ratio)) > _INT_TOL * ratio or round(ratio) < 4:
            raise ModelError(f"{where} length_m / spacing_m = {ratio!r} must be an integer >= 4 "
                             "(the profile is periodic on its samples)")
        if self.road_class not in ISO8608_CLASSES:
            raise ModelError(f"{where} road_class = {self.road_class!r} must be one of "
                             f"{', '.join(ISO8608_CLASSES)}")
        actual = iso8608_class(self.gd_n0)
        if actual != self.road_class:
            raise ModelError(f"{where} gd_n0 = {self.gd_n0!r} m^3 is ISO 8608 class {actual}, "
                             f"not road_class {self.road_class!r}")
        k_min, k_max = self.line_range
        if k_min < 1 or k_max < k_min:
            raise ModelError(f"{where} [n_min, n_max] = [{self.n_min!r}, {self.n_max!r}] cycles/m "
                             f"holds no line k / L with k >= 1 (L = {self.length_m!r} m)")
        if 2 * k_max >= self.n_samples:
            raise ModelError(f"{where} n_max = {self.n_max!r} cycles/m must be below the Nyquist "
                             f"frequency {0.5 / self.spacing_m!r} cycles/m")

    @property
    def n_samples(self) -> int:
        """Samples in one period, N = L / spacing (the profile has N + 1, the last = the first)."""
        return round(self.length_m / self.spacing_m)

    @property
    def line_range(self) -> tuple[int, int]:
        """First and last FFT line index k (n_k = k / L) inside [n_min, n_max]."""
        k_min = math.ceil(self.n_min * self.length_m * (1 - _INT_TOL))
        k_max = math.floor(self.n_max * self.length_m * (1 + _INT_TOL))
        return k_min, k_max

    @property
    def band_edges_cyc_m(self) -> tuple[float, float]:
        """Spatial-frequency band whose PSD power the lines carry [cycles/m]: the outer edges of
        the first and the last line's cell, (k_min - 1/2) / L and (k_max + 1/2) / L."""
        k_min, k_max = self.line_range
        return (k_min - 0.5) / self.length_m, (k_max + 0.5) / self.length_m

    def psd(self, n_cyc_m: np.ndarray | float) -> np.ndarray:
        """Model displacement PSD G_d(n) = gd_n0 (n / n0)^-w [m^3] at n [cycles/m] > 0."""
        return self.gd_n0 * (np.asarray(n_cyc_m, dtype=float) / N0_CYC_M) ** (-self.waviness)

    def psd_integral(self, n_lo: np.ndarray | float, n_hi: np.ndarray | float) -> np.ndarray:
        """Integral of G_d(n) over [n_lo, n_hi] [m^2] (closed form), 0 < n_lo <= n_hi."""
        lo = np.asarray(n_lo, dtype=float)
        hi = np.asarray(n_hi, dtype=float)
        w = self.waviness
        scale = self.gd_n0 * N0_CYC_M**w
        if w == 1.0:
            return scale * np.log(hi / lo)
        return scale * (hi ** (1 - w) - lo ** (1 - w)) / (1 - w)

    @property
    def rms_m(self) -> float:
        """Elevation RMS of each side [m]: sqrt of the PSD integral over :attr:`band_edges_cyc_m`,
        which the synthesis reproduces exactly."""
        return float(np.sqrt(self.psd_integral(*self.band_edges_cyc_m)))


#: Lowest spatial frequency of the built-in tracks [cycles/m]: ISO 5008's tracks are artificial
#: tracks laid on level ground, so they carry no undulations much longer than a tractor; we keep
#: wavelengths up to 10 m (0.14 Hz at 5 km/h) and leave out the longer ones that a road spectrum
#: down to 1/L would add (and that would move the tractor as a slow manoeuvre, not a vibration).
ARTIFICIAL_TRACK_N_MIN = 0.1

#: The smooth track (Track FMU ``track = 1``): 100 m, ISO 8608 class B, 12 km/h.
SMOOTH = TrackSpec(name="smooth", length_m=100.0, spacing_m=0.05, road_class="B",
                   gd_n0=ISO8608_CLASSES["B"][1], n_min=ARTIFICIAL_TRACK_N_MIN, n_max=5.0,
                   seed=50081, speed_m_s=12.0 / 3.6)

#: The rough track (Track FMU ``track = 2``): 35 m, ISO 8608 class D, 5 km/h.
ROUGH = TrackSpec(name="rough", length_m=35.0, spacing_m=0.05, road_class="D",
                  gd_n0=ISO8608_CLASSES["D"][1], n_min=ARTIFICIAL_TRACK_N_MIN, n_max=5.0,
                  seed=50082, speed_m_s=5.0 / 3.6)

#: The Track FMU parameter ``track`` -> built-in spec (0 is a user CSV profile).
BUILTIN_TRACKS: dict[int, TrackSpec] = {1: SMOOTH, 2: ROUGH}

#: The Track FMU's resource file of each built-in track (declared in its variables.toml).
BUILTIN_RESOURCES: dict[int, str] = {1: "track_smooth.csv", 2: "track_rough.csv"}


@dataclass(frozen=True, eq=False)
class SpectralLines:
    """The cosine lines a synthetic track is the sum of:
    z_side(x) = sum_k amplitude_m[k] cos(2 pi n_cyc_m[k] x + phase_side_rad[k]).

    Parameters
    ----------
    n_cyc_m : line frequencies k / L [cycles/m]
    amplitude_m : line amplitudes, both sides [m]
    phase_left_rad, phase_right_rad : line phases [rad]
    """

    n_cyc_m: np.ndarray
    amplitude_m: np.ndarray
    phase_left_rad: np.ndarray
    phase_right_rad: np.ndarray

    def elevation_m(self, distance_m: np.ndarray | float, side: Side) -> np.ndarray:
        """Evaluate the sum of lines directly at any distance [m] (slow; for checks)."""
        if side not in _SIDES:
            raise ModelError(f"side = {side!r} must be 'left' or 'right'")
        phase = self.phase_left_rad if side == "left" else self.phase_right_rad
        x = np.asarray(distance_m, dtype=float)
        arg = 2.0 * np.pi * np.multiply.outer(x, self.n_cyc_m) + phase
        return np.cos(arg) @ self.amplitude_m


def spectral_lines(spec: TrackSpec) -> SpectralLines:
    """Amplitudes and phases of the lines of a track (deterministic for spec.seed).

    Line k (n_k = k / L) has amplitude sqrt(2 P_k), P_k the PSD integral over its cell of width
    1/L; left phase uniform in [0, 2 pi); right phase = left phase + a wrapped-normal offset
    with mean resultant length rho(n_k) (:func:`coherence_rho`).
    """
    k_min, k_max = spec.line_range
    k = np.arange(k_min, k_max + 1, dtype=float)
    n = k / spec.length_m
    dn = 1.0 / spec.length_m
    power_m2 = spec.psd_integral(n - 0.5 * dn, n + 0.5 * dn)
    amplitude = np.sqrt(2.0 * power_m2)
    rng = np.random.default_rng(spec.seed)
    # random() only (k / 2**53): stable across numpy versions, unlike the normal generators.
    u_phase = rng.random(k.size)
    u_offset = rng.random(k.size) + 2.0**-54  # into (0, 1) so that ndtri stays finite
    phase_left = 2.0 * np.pi * u_phase
    rho = np.maximum(coherence_rho(n, spec.track_width_m), 1e-300)  # log(0) guard; rho ~ 0 anyway
    offset = np.sqrt(-2.0 * np.log(rho)) * special.ndtri(u_offset)  # E[exp(i offset)] = rho
    phase_right = np.mod(phase_left + offset, 2.0 * np.pi)
    return SpectralLines(readonly(n), readonly(amplitude), readonly(phase_left), readonly(phase_right))


def generate_track(spec: TrackSpec) -> TrackProfile:
    """Synthesise a track: N + 1 samples at 0, dx, ..., L with z[N] == z[0] (periodic).

    Parameters
    ----------
    spec : what to generate (e.g. :data:`SMOOTH`, :data:`ROUGH`)

    Returns
    -------
    TrackProfile
        distance [m], left and right elevation [m] with zero mean over a period; the same seed
        gives the same profile bit for bit.
    """
    lines = spectral_lines(spec)
    n_period = spec.n_samples
    k = np.rint(lines.n_cyc_m * spec.length_m).astype(int)
    sides = []
    for phase in (lines.phase_left_rad, lines.phase_right_rad):
        # irfft(X)[j] = (1/N) (sum_k X_k e^{i 2 pi k j / N} + c.c.), so X_k = (N/2) a e^{i phi}
        # is the line a cos(2 pi k j / N + phi).
        spectrum = np.zeros(n_period // 2 + 1, dtype=complex)
        spectrum[k] = 0.5 * n_period * lines.amplitude_m * np.exp(1j * phase)
        z = np.fft.irfft(spectrum, n=n_period)
        z -= z.mean()
        sides.append(np.append(z, z[0]))  # closing sample: the loop joins without a seam
    # Rounded so that the distances print as short decimals (0.15, not 0.15000000000000002).
    distance = np.round(np.arange(n_period + 1) * spec.spacing_m, 9)
    return TrackProfile(distance, sides[0], sides[1], spec)


def profile_rms(profile: TrackProfile, side: Side) -> float:
    """RMS of one side about its mean [m], over one period for a closed profile (the closing
    sample not counted twice), over all samples otherwise (assumes uniform spacing)."""
    z = profile.period_samples(side)
    return float(np.sqrt(np.mean((z - z.mean()) ** 2)))


def _spectra(profile: TrackProfile, method: str, nperseg: int | None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One-sided auto- and cross-spectral densities: n [cycles/m], G_LL, G_RR [m^3], G_LR."""
    spacing = profile.uniform_spacing_m()
    left = profile.period_samples("left")
    right = profile.period_samples("right")
    if method == "auto":
        method = "periodogram" if profile.is_closed else "welch"
    if method == "periodogram":
        # Exact for a periodic profile sampled over whole periods: no window, no leakage.
        size = left.size
        x_l = np.fft.rfft(left - left.mean())
        x_r = np.fft.rfft(right - right.mean())
        scale = np.full(x_l.size, 2.0 * spacing / size)  # one-sided density [m^2 / (cycles/m)]
        if size % 2 == 0:
            scale[-1] *= 0.5  # the Nyquist line has no mirror image
        n = np.fft.rfftfreq(size, d=spacing)
        g_ll = scale * np.abs(x_l) ** 2
        g_rr = scale * np.abs(x_r) ** 2
        g_lr = scale * x_l * np.conj(x_r)
        return n[1:], g_ll[1:], g_rr[1:], g_lr[1:]
    if method == "welch":
        seg = min(left.size, nperseg or 1024)
        kwargs = dict(fs=1.0 / spacing, window="hann", nperseg=seg, detrend="constant")
        n, g_ll = signal.welch(left, **kwargs)
        _, g_rr = signal.welch(right, **kwargs)
        _, g_lr = signal.csd(left, right, **kwargs)
        return n[1:], g_ll[1:], g_rr[1:], np.conj(g_lr[1:])
    raise ModelError(f"method = {method!r} must be 'auto', 'periodogram' or 'welch'")


def displacement_psd(profile: TrackProfile, side: Side, method: str = "auto",
                     nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Estimate the one-sided displacement PSD of one side.

    Parameters
    ----------
    profile : uniformly spaced profile
    side : "left" or "right"
    method : "periodogram" (whole record, no window; exact on the lines of a periodic profile),
        "welch" (Hann segments, for non-periodic records), or "auto": periodogram for a closed
        profile, Welch otherwise
    nperseg : Welch segment length in samples (default min(N, 1024))

    Returns
    -------
    n : spatial frequencies [cycles/m], without n = 0
    G : PSD [m^3]
    """
    if side not in _SIDES:
        raise ModelError(f"side = {side!r} must be 'left' or 'right'")
    n, g_ll, g_rr, _ = _spectra(profile, method, nperseg)
    return n, g_ll if side == "left" else g_rr


def left_right_coherence(profile: TrackProfile, band_edges_cyc_m: np.ndarray, method: str = "auto",
                         nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude-squared left/right coherence averaged over bands of spatial frequency.

    |sum G_LR|^2 / (sum G_LL sum G_RR) over the spectral lines in each band [e_i, e_i+1): one
    periodogram line alone always has coherence 1, so the band must hold several lines (with M
    independent lines the estimate of a zero coherence is about 1/M).

    Parameters
    ----------
    profile : uniformly spaced profile
    band_edges_cyc_m : increasing band edges [cycles/m]
    method, nperseg : as for :func:`displacement_psd`

    Returns
    -------
    n_centre : geometric band centres [cycles/m]
    coherence : [-], NaN for a band without lines
    """
    edges = np.asarray(band_edges_cyc_m, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0) or edges[0] <= 0:
        raise ModelError("band_edges_cyc_m must be at least 2 positive, increasing frequencies")
    n, g_ll, g_rr, g_lr = _spectra(profile, method, nperseg)
    coherence = np.full(edges.size - 1, np.nan)
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        inside = (n >= lo) & (n < hi)
        if np.any(inside):
            coherence[i] = abs(g_lr[inside].sum()) ** 2 / (g_ll[inside].sum() * g_rr[inside].sum())
    return np.sqrt(edges[:-1] * edges[1:]), coherence


@dataclass(frozen=True)
class PsdFit:
    """A straight line fitted to log10 G over log10 n.

    Parameters
    ----------
    slope : d log G / d log n [-] (-w)
    gd_n0 : the fitted line at n0 = 0.1 cycles/m [m^3]
    n_lines : number of spectral lines used
    """

    slope: float
    gd_n0: float
    n_lines: int


def fit_slope(n_cyc_m: np.ndarray, psd_m3: np.ndarray, band: tuple[float, float]) -> PsdFit:
    """Least-squares line through (log10 n, log10 G) for band[0] <= n <= band[1].

    Every line weighs the same, so the many high-n lines dominate; the cell-integral bias of
    the lowest lines (for w = 2 a line k / L carries k^2 / (k^2 - 1/4) times G_d(n_k): +33 %
    at k = 1, +1.6 % on the rough track's first line k = 4, +0.25 % on the smooth track's
    first line k = 10) hardly moves the slope.

    Parameters
    ----------
    n_cyc_m : spatial frequencies [cycles/m]
    psd_m3 : PSD values [m^3], > 0 inside the band
    band : (n_lo, n_hi) [cycles/m]
    """
    n = np.asarray(n_cyc_m, dtype=float)
    g = np.asarray(psd_m3, dtype=float)
    inside = (n >= band[0] * (1 - _INT_TOL)) & (n <= band[1] * (1 + _INT_TOL))
    if np.count_nonzero(inside) < 2:
        raise ModelError(f"band {band} cycles/m holds fewer than 2 spectral lines")
    if not np.all(g[inside] > 0):
        raise ModelError("the PSD must be > 0 inside the band to fit in log-log")
    slope, intercept = np.polyfit(np.log10(n[inside]), np.log10(g[inside]), 1)
    return PsdFit(slope=float(slope), gd_n0=float(10 ** (intercept + slope * math.log10(N0_CYC_M))),
                  n_lines=int(np.count_nonzero(inside)))


def builtin_resources() -> dict[str, str]:
    """The CSV text of every built-in track, by the Track FMU's resource file name."""
    return {BUILTIN_RESOURCES[k]: profile_csv_text(generate_track(spec)) for k, spec in BUILTIN_TRACKS.items()}


def write_builtin_resources(folder: str | Path) -> list[Path]:
    """Write the built-in tracks into ``folder`` (``fmu_src/Track/resources``), where the build
    packs them into the Track FMU; tests/test_tracks.py checks the committed files against this."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in builtin_resources().items():
        (folder / name).write_text(text, encoding="utf-8", newline="\n")
        paths.append(folder / name)
    return paths


if __name__ == "__main__":  # python -m sprayboom.models.tracks: regenerate the Track FMU's resources
    import sys

    for written in write_builtin_resources(Path(__file__).resolve().parents[1] / "fmu_src" / "Track" / "resources"):
        print(f"wrote {written}", file=sys.stderr)
