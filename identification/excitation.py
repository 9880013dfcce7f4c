"""Periodic excitation signals for the frequency-domain identification (paper section 3).

Every signal here is one period of ``n_samples`` samples at the sample rate ``fs_hz``; it is
meant to be played repeatedly (:func:`repeat_periods`), so that after the transient each period of
the plant's response is the same and the FFT of one period has no leakage.

Line convention
---------------
An FFT *line* (bin) ``k`` is the index into ``numpy.fft.rfft`` of one period, at the frequency
``k * fs_hz / n_samples``. The lines of a band ``(f_min, f_max)`` are all ``k`` with
``f_min <= k * fs_hz / n_samples <= f_max``, without DC (``k = 0``) and without the Nyquist line
(``k = n_samples / 2``), whose phase cannot be chosen freely (it is real for a real signal).
:func:`band_lines` returns them.

The four signals of the paper (section 3, "a random sequence, a swept sine and two different
multisines"):

* :func:`periodic_random`: random complex Gaussian amplitudes (Rayleigh magnitude, uniform phase)
  on the band lines, zero elsewhere. Exactly band-limited.
* :func:`swept_sine`: one linear sweep per period from the lowest to (about) the highest band
  line, its phase closed to a multiple of 2 pi at the period end so the repeated signal has
  neither a jump nor a kink at the period boundary.
  Not band-limited: a few percent of its power leaks outside the band.
* :func:`random_phase_multisine`: equal amplitudes, uniformly random phases on the band lines.
* :func:`schroeder_multisine`: equal amplitudes, Schroeder phases (low crest factor).

All levels are RMS values over one period in the unit of the signal (here metres of cylinder
position setpoint). Random signals take an integer ``seed`` and use their own
``numpy.random.Generator``: no global random state is read or changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from sprayboom.common.checks import check_count, check_positive
from sprayboom.common.errors import IdentificationError

Kind = Literal["periodic_random", "swept_sine", "random_phase_multisine", "schroeder_multisine"]

#: Fewest band lines an excitation accepts: one line is a sine, not an identification signal.
MIN_LINES = 2

#: Default threshold, relative to the largest in-band line magnitude, above which a line of the
#: swept sine counts as excited (0.1 = -20 dB).
SWEEP_LINE_THRESHOLD = 0.1


class ExcitationError(IdentificationError, ValueError):
    """An excitation argument is invalid; the message names the argument and its value."""


@dataclass(frozen=True, eq=False)
class Excitation:
    """One period of a periodic excitation signal.

    Attributes
    ----------
    name : str
        Label for plots and result tables (defaults to ``kind``).
    kind : str
        ``"periodic_random"``, ``"swept_sine"``, ``"random_phase_multisine"`` or
        ``"schroeder_multisine"``.
    signal : numpy.ndarray
        One period, shape ``(n_samples,)``, in the unit of the signal [m]. Read-only.
    fs_hz : float
        Sample rate [Hz].
    lines : numpy.ndarray
        Excited FFT lines (int indices into ``rfft`` of one period), strictly increasing.
        Read-only. For the multisines and the periodic random signal exactly the band lines; for
        the swept sine the band lines whose magnitude is at least ``line_threshold`` times the
        largest in-band magnitude.
    band_hz : tuple of float
        The requested band ``(f_min, f_max)`` [Hz].
    seed : int or None
        Seed of the random generator, ``None`` for deterministic signals.
    """

    name: str
    kind: Kind
    signal: np.ndarray
    fs_hz: float
    lines: np.ndarray
    band_hz: tuple[float, float]
    seed: int | None = None

    def __post_init__(self) -> None:
        signal = np.array(self.signal, dtype=float)
        lines = np.array(self.lines, dtype=np.int64)
        if signal.ndim != 1:
            raise ExcitationError(
                f"signal must be one-dimensional (one period), got shape {signal.shape}")
        if lines.ndim != 1 or lines.size == 0 or np.any(np.diff(lines) <= 0):
            raise ExcitationError(f"lines must be a non-empty strictly increasing 1-D array, got {lines!r}")
        if lines[0] < 0 or lines[-1] > signal.size // 2:
            raise ExcitationError(f"lines must lie in 0..{signal.size // 2} for {signal.size} samples, got {lines!r}")
        # Read-only copies: the dataclass is frozen, its arrays should be too.
        signal.setflags(write=False)
        lines.setflags(write=False)
        object.__setattr__(self, "signal", signal)
        object.__setattr__(self, "lines", lines)
        object.__setattr__(self, "band_hz", (float(self.band_hz[0]), float(self.band_hz[1])))

    @property
    def n_samples(self) -> int:
        """Samples per period."""
        return int(self.signal.size)

    @property
    def period_s(self) -> float:
        """Period length [s]."""
        return self.n_samples / self.fs_hz

    @property
    def resolution_hz(self) -> float:
        """Spacing of the FFT lines, ``fs_hz / n_samples`` [Hz]."""
        return self.fs_hz / self.n_samples

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Frequencies of the excited lines [Hz]."""
        return self.lines * self.resolution_hz

    @property
    def rms(self) -> float:
        """RMS over one period [signal unit, m]."""
        return float(np.sqrt(np.mean(self.signal**2)))

    @property
    def peak(self) -> float:
        """Largest absolute sample over one period [signal unit, m]."""
        return float(np.max(np.abs(self.signal)))

    @property
    def crest_factor(self) -> float:
        """Peak over RMS of the samples [-] (the continuous-time peak between samples may be higher)."""
        return self.peak / self.rms

    @property
    def spectrum(self) -> np.ndarray:
        """``numpy.fft.rfft`` of one period (unnormalised), shape ``(n_samples // 2 + 1,)``."""
        return np.fft.rfft(self.signal)

    @property
    def band_power_fraction(self) -> float:
        """Fraction of the signal power on the excited lines [-]; 1 for band-limited signals."""
        power = np.abs(self.spectrum) ** 2
        return float(power[self.lines].sum() / power.sum())

    def time_s(self, n_periods: int = 1) -> np.ndarray:
        """Sample times ``n / fs_hz`` for ``n_periods`` periods, starting at 0 [s]."""
        n_periods = _check_count(n_periods, "n_periods", minimum=1)
        return np.arange(n_periods * self.n_samples) / self.fs_hz


# --------------------------------------------------------------------------------------------
# Argument checks (each names the argument in its message)


def _check_count(value: object, name: str, minimum: int) -> int:
    return check_count(value, name, minimum, ExcitationError)


def _check_positive(value: object, name: str) -> float:
    return check_positive(value, name, ExcitationError)


def _check_seed(seed: object) -> int:
    return check_count(seed, "seed", 0, ExcitationError)


def _check_band(band_hz: object, fs_hz: float) -> tuple[float, float]:
    try:
        f_min, f_max = (float(f) for f in band_hz)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ExcitationError(f"band_hz must be a pair (f_min, f_max) in Hz, got {band_hz!r}") from None
    if not (math.isfinite(f_min) and math.isfinite(f_max)):
        raise ExcitationError(f"band_hz must be finite, got {band_hz!r}")
    if not 0.0 <= f_min < f_max <= fs_hz / 2:
        raise ExcitationError(
            f"band_hz must satisfy 0 <= f_min < f_max <= fs_hz/2 = {fs_hz / 2:g} Hz, got {band_hz!r}")
    return f_min, f_max


def band_lines(band_hz: tuple[float, float], n_samples: int, fs_hz: float) -> np.ndarray:
    """FFT lines of one period that lie in a band.

    Parameters
    ----------
    band_hz : (float, float)
        ``(f_min, f_max)`` [Hz], ``0 <= f_min < f_max <= fs_hz / 2``; edges are inclusive.
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].

    Returns
    -------
    numpy.ndarray
        Strictly increasing int indices ``k`` (``rfft`` bins) with ``f_min <= k fs/n <= f_max``,
        excluding DC and the Nyquist line.

    Raises
    ------
    ExcitationError
        If an argument is invalid or the band holds fewer than :data:`MIN_LINES` lines (the
        period is too short for the band: the line spacing is ``fs_hz / n_samples``).
    """
    fs_hz = _check_positive(fs_hz, "fs_hz")
    n_samples = _check_count(n_samples, "n_samples", minimum=2)
    f_min, f_max = _check_band(band_hz, fs_hz)
    df = fs_hz / n_samples
    k = np.arange(1, (n_samples + 1) // 2)  # 1 .. last line below Nyquist
    # A relative slack keeps band edges that fall exactly on a line despite rounding.
    slack = 1e-9 * df
    lines = k[(k * df >= f_min - slack) & (k * df <= f_max + slack)]
    if lines.size < MIN_LINES:
        raise ExcitationError(
            f"n_samples={n_samples} is too few for band_hz={band_hz!r} at fs_hz={fs_hz:g}: line spacing "
            f"{df:g} Hz gives {lines.size} line(s) in the band, need at least {MIN_LINES}")
    return lines


def _scaled(x: np.ndarray, rms: float) -> np.ndarray:
    return x * (rms / np.sqrt(np.mean(x**2)))


def _from_lines(n_samples: int, lines: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    spectrum = np.zeros(n_samples // 2 + 1, dtype=complex)
    spectrum[lines] = coefficients
    return np.fft.irfft(spectrum, n_samples)


# --------------------------------------------------------------------------------------------
# The four excitations


def periodic_random(band_hz: tuple[float, float], n_samples: int, fs_hz: float, rms: float,
                    seed: int = 0, name: str | None = None) -> Excitation:
    """Periodic random sequence: random amplitudes and phases on the band lines.

    Each band line gets an independent complex Gaussian coefficient (so a Rayleigh magnitude and
    a uniform phase); all other lines are zero, so the signal is exactly band-limited and periodic.

    Parameters
    ----------
    band_hz : (float, float)
        Excited band ``(f_min, f_max)`` [Hz].
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].
    rms : float
        RMS over one period [m], > 0.
    seed : int
        Seed of the generator (non-negative).
    name : str, optional
        Label; default ``"periodic_random"``.

    Returns
    -------
    Excitation
    """
    lines = band_lines(band_hz, n_samples, fs_hz)
    rms = _check_positive(rms, "rms")
    seed = _check_seed(seed)
    rng = np.random.default_rng(seed)
    coefficients = rng.standard_normal(lines.size) + 1j * rng.standard_normal(lines.size)
    x = _scaled(_from_lines(n_samples, lines, coefficients), rms)
    return Excitation(name or "periodic_random", "periodic_random", x, float(fs_hz), lines,
                      tuple(band_hz), seed)


def random_phase_multisine(band_hz: tuple[float, float], n_samples: int, fs_hz: float, rms: float,
                           seed: int = 0, name: str | None = None) -> Excitation:
    """Multisine with equal amplitudes and independent uniform random phases on the band lines.

    A different ``seed`` gives another realisation with the same lines and amplitude spectrum.

    Parameters
    ----------
    band_hz : (float, float)
        Excited band ``(f_min, f_max)`` [Hz].
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].
    rms : float
        RMS over one period [m], > 0.
    seed : int
        Seed of the generator (non-negative).
    name : str, optional
        Label; default ``"random_phase_multisine"``.

    Returns
    -------
    Excitation
    """
    lines = band_lines(band_hz, n_samples, fs_hz)
    rms = _check_positive(rms, "rms")
    seed = _check_seed(seed)
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, lines.size)
    x = _scaled(_from_lines(n_samples, lines, np.exp(1j * phases)), rms)
    return Excitation(name or "random_phase_multisine", "random_phase_multisine", x, float(fs_hz),
                      lines, tuple(band_hz), seed)


def schroeder_multisine(band_hz: tuple[float, float], n_samples: int, fs_hz: float, rms: float,
                        name: str | None = None) -> Excitation:
    """Multisine with equal amplitudes and Schroeder phases on the band lines.

    The phase of the i-th band line (i = 1 .. F, F lines) is ``-i (i - 1) pi / F``, which spreads
    the components in time like a sweep and gives a crest factor of about 1.7-1.9.

    Parameters
    ----------
    band_hz : (float, float)
        Excited band ``(f_min, f_max)`` [Hz].
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].
    rms : float
        RMS over one period [m], > 0.
    name : str, optional
        Label; default ``"schroeder_multisine"``.

    Returns
    -------
    Excitation
    """
    lines = band_lines(band_hz, n_samples, fs_hz)
    rms = _check_positive(rms, "rms")
    i = np.arange(1, lines.size + 1)
    phases = -i * (i - 1) * np.pi / lines.size
    x = _scaled(_from_lines(n_samples, lines, np.exp(1j * phases)), rms)
    return Excitation(name or "schroeder_multisine", "schroeder_multisine", x, float(fs_hz), lines,
                      tuple(band_hz), None)


def swept_sine(band_hz: tuple[float, float], n_samples: int, fs_hz: float, rms: float,
               line_threshold: float = SWEEP_LINE_THRESHOLD, name: str | None = None) -> Excitation:
    """Periodic linear swept sine: one sweep per period, upwards through the band.

    The instantaneous frequency rises linearly from the lowest band line ``k1`` to the highest
    band line ``k2`` over one period: phase ``2 pi (k1 n / N + (k2 - k1) n^2 / (2 N^2))``. Its
    value at ``n = N`` is ``pi (k1 + k2)``; when ``k1 + k2`` is odd the sweep stops one line
    lower, so the phase at the period end is a multiple of 2 pi. The repeated signal then passes
    the period boundary like any rising zero crossing (with an odd multiple of pi it would be
    continuous in value but fold back, a kink); only the frequency drops from f2 to f1 there.
    The mean is removed (no DC in a position setpoint), then the signal is scaled to ``rms``.

    A sweep is not band-limited: a few percent of its power lies outside the band
    (:attr:`Excitation.band_power_fraction`), and its in-band magnitude ripples (Fresnel ripple).

    Parameters
    ----------
    band_hz : (float, float)
        Swept band ``(f_min, f_max)`` [Hz].
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].
    rms : float
        RMS over one period [m], > 0.
    line_threshold : float
        A band line counts as excited if its magnitude is at least this fraction of the largest
        in-band magnitude (0 < line_threshold <= 1; default 0.1, i.e. -20 dB).
    name : str, optional
        Label; default ``"swept_sine"``.

    Returns
    -------
    Excitation
    """
    lines = band_lines(band_hz, n_samples, fs_hz)
    rms = _check_positive(rms, "rms")
    line_threshold = _check_positive(line_threshold, "line_threshold")
    if line_threshold > 1:
        raise ExcitationError(f"line_threshold must be in (0, 1], got {line_threshold!r}")
    k1, k2 = int(lines[0]), int(lines[-1])
    if (k1 + k2) % 2:
        k2 -= 1
    if k2 <= k1:
        raise ExcitationError(
            f"n_samples={n_samples} is too few for a sweep over band_hz={band_hz!r} at fs_hz={fs_hz:g}: "
            f"need at least 3 lines in the band, got {lines.size}")
    n = np.arange(n_samples)
    phase = 2.0 * np.pi * (k1 * n / n_samples + (k2 - k1) * n**2 / (2.0 * n_samples**2))
    x = np.sin(phase)
    x = _scaled(x - x.mean(), rms)
    magnitude = np.abs(np.fft.rfft(x))[lines]
    excited = lines[magnitude >= line_threshold * magnitude.max()]
    return Excitation(name or "swept_sine", "swept_sine", x, float(fs_hz), excited, tuple(band_hz), None)


def standard_excitations(band_hz: tuple[float, float], n_samples: int, fs_hz: float, rms: float,
                         seed: int = 0) -> list[Excitation]:
    """The paper's four excitations, all at the same band, period and RMS level.

    Parameters
    ----------
    band_hz : (float, float)
        Excited band ``(f_min, f_max)`` [Hz].
    n_samples : int
        Samples per period.
    fs_hz : float
        Sample rate [Hz].
    rms : float
        RMS over one period [m], > 0.
    seed : int
        The periodic random sequence uses ``seed``, the random-phase multisine ``seed + 1``
        (independent streams; each is reproducible by calling its function with that seed).

    Returns
    -------
    list of Excitation
        ``[periodic_random, swept_sine, random_phase_multisine, schroeder_multisine]``. Their line
        sets may differ (the sweep may miss edge lines): intersect them before averaging FRFs.
    """
    seed = _check_seed(seed)
    return [
        periodic_random(band_hz, n_samples, fs_hz, rms, seed=seed),
        swept_sine(band_hz, n_samples, fs_hz, rms),
        random_phase_multisine(band_hz, n_samples, fs_hz, rms, seed=seed + 1),
        schroeder_multisine(band_hz, n_samples, fs_hz, rms),
    ]


def repeat_periods(excitation: Excitation | ArrayLike, n_periods: int) -> np.ndarray:
    """The time signal fed to the plant: one period repeated ``n_periods`` times.

    Parameters
    ----------
    excitation : Excitation or array_like
        An excitation, or one period as a 1-D array (or ``(n_samples, n_channels)``).
    n_periods : int
        Number of periods, >= 1.

    Returns
    -------
    numpy.ndarray
        Shape ``(n_periods * n_samples,)`` (or with the channel axis kept); sample ``n`` belongs
        to period ``n // n_samples``, sample 0 is the first sample of period 0.
    """
    n_periods = _check_count(n_periods, "n_periods", minimum=1)
    period = excitation.signal if isinstance(excitation, Excitation) else np.asarray(excitation, dtype=float)
    if period.ndim not in (1, 2) or period.shape[0] == 0:
        raise ExcitationError(f"excitation must be one non-empty period (1-D or 2-D), got shape {period.shape}")
    reps = (n_periods,) + (1,) * (period.ndim - 1)
    return np.tile(period, reps)
