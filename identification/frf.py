"""Nonparametric FRF estimation from periodic experiments (paper section 3, eqs. (1), (5), (6)).

Conventions
-----------
* A *record* is a sampled signal whose sample 0 is the first sample of excitation period 0, with
  ``n_per_period`` samples per period; period ``i`` is samples ``[i N, (i + 1) N)``. The input and
  output records of one experiment must be aligned sample by sample (same time base).
* Spectra are ``numpy.fft.rfft`` of one period along time, unnormalised
  (``X(k) = sum_n x[n] exp(-2j pi k n / N)``). A *line* ``k`` is an index into that spectrum at
  ``k * fs_hz / N`` [Hz] (the line convention of :mod:`sprayboom.identification.excitation`).
* The FRF estimated this way is that of the sampled system between the sampled input and the
  sampled output (with a zero-order-hold input it includes the hold).
* Shapes: time records ``(n_samples,)`` or ``(n_samples, n_channels)``; periods
  ``(n_periods, N)`` or ``(n_periods, N, n_channels)``. An FRF with several outputs has values of
  shape ``(n_lines, n_outputs)``; a SISO FRF ``(n_lines,)``. A list or tuple of 1-D signals is
  stacked as channels along the last axis.

Contents: :func:`split_periods`, :func:`first_steady_period` (the steady-state test),
:func:`frf_ev` / :func:`measure_frf` (errors-in-variables FRF and its noise variance),
:func:`average_frf` (FRF_EVa and the spread between excitations as a nonlinear-distortion
measure), :func:`frf_matrix` / :func:`measure_frf_matrix` (2x2 FRF matrix from two experiments),
:func:`decouple` (the paper's constant rotations, eq. (1)) and :func:`to_modal`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike

from sprayboom.common.checks import check_count, check_positive, readonly
from sprayboom.common.errors import IdentificationError

SQRT1_2 = np.sqrt(0.5)
#: Output rotation of eq. (1): G = U diag(sigma_t, sigma_r) V^T.
U_PAPER = SQRT1_2 * np.array([[1.0, -1.0], [1.0, 1.0]])
#: Input rotation of eq. (1), as V^T.
VT_PAPER = SQRT1_2 * np.array([[1.0, 1.0], [-1.0, 1.0]])

#: A line is "not excited" if its period-averaged input magnitude is below this fraction of the
#: largest one on the requested lines.
UNEXCITED_FRACTION = 1e-9
#: Largest accepted condition number of the 2x2 (n x n) input matrix of a MIMO line.
MAX_INPUT_CONDITION = 1e8
#: The low-power mask of FRF_EVa and of the robustness check: a line counts for an excitation only
#: where it carries at least this fraction of that excitation's mean line power (10 dB below the
#: mean, where its FRF_EV is mostly distortion from the other lines; about 10 % of a periodic
#: random sequence's lines, none of a multisine's).
LOW_POWER_FRACTION = 0.1


class FRFError(IdentificationError, ValueError):
    """Invalid data or arguments for an FRF estimate; the message names the argument."""


class NotSteadyError(FRFError):
    """Fewer steady periods than required.

    Attributes
    ----------
    name : str
        The signal that is not steady.
    n_steady : int
        Steady periods found (the last period always counts as one).
    required : int
        Steady periods required.
    """

    def __init__(self, name: str, n_steady: int, required: int, n_periods: int, tol: float):
        self.name, self.n_steady, self.required = name, n_steady, required
        super().__init__(
            f"signal {name!r} is not steady: {n_steady} of {n_periods} periods are steady "
            f"(period-to-last-period RMS difference <= tol={tol:g} times its RMS), need {required}")


class UnexcitedLineError(FRFError):
    """A requested line carries (almost) no input power."""


class SingularInputError(FRFError):
    """The input matrix of a MIMO line is singular or badly conditioned."""


# --------------------------------------------------------------------------------------------
# Helpers


def _channels_last(data: ArrayLike, what: str) -> np.ndarray:
    """A list/tuple of equal signals -> stacked on the last axis; arrays pass through."""
    if isinstance(data, (list, tuple)):
        try:
            return np.stack([np.asarray(c, dtype=float) for c in data], axis=-1)
        except ValueError as exc:
            raise FRFError(f"{what}: the channels of a list must have equal shapes ({exc})") from None
    return np.asarray(data, dtype=float)


def _check_int(value: object, name: str, minimum: int) -> int:
    return check_count(value, name, minimum, FRFError)


def _check_fs(fs_hz: object) -> float:
    if isinstance(fs_hz, np.generic):
        fs_hz = fs_hz.item()
    return check_positive(fs_hz, "fs_hz", FRFError)


def _check_lines(lines: ArrayLike, n_per_period: int) -> np.ndarray:
    arr = np.asarray(lines)
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise FRFError(f"lines must be a non-empty 1-D array of int FFT lines, got {lines!r}")
    if np.any(np.diff(arr) <= 0):
        raise FRFError("lines must be strictly increasing")
    if arr[0] < 0 or arr[-1] > n_per_period // 2:
        raise FRFError(f"lines must lie in 0..{n_per_period // 2} for {n_per_period} samples per period, "
                       f"got {arr[0]}..{arr[-1]}")
    return arr.astype(np.int64)


def _summarise(values: np.ndarray, frequencies_hz: np.ndarray | None, band_hz: tuple[float, float] | None,
               statistic: str, what: str) -> float:
    values = np.asarray(values, dtype=float)
    if band_hz is not None:
        if frequencies_hz is None:
            raise FRFError(f"band_hz given but the {what} has no frequencies")
        f_min, f_max = band_hz
        mask = (frequencies_hz >= f_min) & (frequencies_hz <= f_max)
        if not mask.any():
            raise FRFError(f"band_hz={band_hz!r} holds no line of the {what}")
        values = values[mask]
    if statistic == "median":
        return float(np.median(values))
    if statistic == "max":
        return float(np.max(values))
    if statistic == "mean":
        return float(np.mean(values))
    raise FRFError(f"statistic must be 'median', 'max' or 'mean', got {statistic!r}")


# --------------------------------------------------------------------------------------------
# Periods and steady state


def split_periods(signal: ArrayLike, n_per_period: int) -> np.ndarray:
    """Cut a record into its periods.

    Parameters
    ----------
    signal : array_like
        Record, shape ``(n_samples,)`` or ``(n_samples, n_channels)`` (a list of 1-D channels is
        stacked on the last axis); sample 0 starts period 0.
    n_per_period : int
        Samples per period.

    Returns
    -------
    numpy.ndarray
        Shape ``(n_periods, n_per_period)`` or ``(n_periods, n_per_period, n_channels)``; row
        ``i`` is period ``i``.

    Raises
    ------
    FRFError
        If the record length is not a whole number of periods (a partial period is ambiguous:
        cut it off at the right end yourself).
    """
    x = _channels_last(signal, "signal")
    n_per_period = _check_int(n_per_period, "n_per_period", minimum=1)
    if x.ndim not in (1, 2):
        raise FRFError(f"signal must be 1-D or 2-D (samples x channels), got shape {x.shape}")
    if x.shape[0] == 0 or x.shape[0] % n_per_period:
        raise FRFError(f"signal length {x.shape[0]} is not a positive multiple of "
                       f"n_per_period={n_per_period}")
    return x.reshape((x.shape[0] // n_per_period, n_per_period) + x.shape[1:])


def steadiness(periods: ArrayLike) -> np.ndarray:
    """Relative RMS difference of each period to the last period.

    Parameters
    ----------
    periods : array_like
        Shape ``(n_periods, N)`` or ``(n_periods, N, n_channels)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n_periods,)``: ``rms(P_i - P_last) / rms(P_last)`` [-], per channel and the
        largest over channels (a weak channel must settle too). 0 for the last period; ``inf``
        where a channel's last period is zero but period ``i`` differs from it.
    """
    p = np.asarray(periods, dtype=float)
    if p.ndim == 2:
        p = p[:, :, None]
    if p.ndim != 3 or p.shape[0] == 0:
        raise FRFError(f"periods must have shape (n_periods, N) or (n_periods, N, n_channels), got {p.shape}")
    last = p[-1]
    diff = np.sqrt(np.mean((p - last) ** 2, axis=1))  # (n_periods, n_channels)
    ref = np.sqrt(np.mean(last**2, axis=0))           # (n_channels,)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(diff == 0, 0.0, diff / ref)
    return ratio.max(axis=1)


def first_steady_period(periods: ArrayLike, tol: float = 1e-2, min_steady: int = 2,
                        name: str = "signal") -> int:
    """Index of the first steady period.

    A period is *steady* when the RMS of its difference to the last period is at most ``tol``
    times the RMS of the last period (:func:`steadiness`; with several channels, in every
    channel). The first steady period is the first one from which on all periods are steady.
    The last period always counts as steady, so the test can only see a transient that has
    decayed by the end of the record; ``min_steady >= 2`` demands that at least the last two
    periods agree. Measurement noise alone gives a relative difference of about ``sqrt(2)``
    times the noise-to-signal RMS ratio: choose ``tol`` above it.

    Parameters
    ----------
    periods : array_like
        Shape ``(n_periods, N)`` or ``(n_periods, N, n_channels)`` (from :func:`split_periods`).
    tol : float
        Relative tolerance [-], > 0.
    min_steady : int
        Fewest steady periods required, >= 1.
    name : str
        Name of the signal for the error message.

    Returns
    -------
    int
        Index ``i0`` into ``periods``; periods ``i0 ..`` are steady.

    Raises
    ------
    NotSteadyError
        If fewer than ``min_steady`` periods are steady.
    """
    try:
        tol_ok = bool(np.isfinite(tol) and tol > 0)
    except TypeError:
        tol_ok = False
    if not tol_ok:
        raise FRFError(f"tol must be a positive finite number, got {tol!r}")
    min_steady = _check_int(min_steady, "min_steady", minimum=1)
    ratio = steadiness(periods)
    unsteady = np.flatnonzero(~(ratio <= tol))  # NaN counts as unsteady
    first = int(unsteady[-1]) + 1 if unsteady.size else 0
    n_steady = ratio.size - first
    if n_steady < min_steady:
        raise NotSteadyError(name, n_steady, min_steady, ratio.size, tol)
    return first


# --------------------------------------------------------------------------------------------
# SISO / SIMO errors-in-variables FRF


@dataclass(frozen=True, eq=False)
class FRF:
    """A nonparametric FRF on a set of lines.

    Attributes
    ----------
    name : str
        Label (e.g. the excitation's name).
    lines : numpy.ndarray
        FFT lines (int, strictly increasing), shape ``(n_lines,)``.
    values : numpy.ndarray
        Complex FRF, shape ``(n_lines,)`` or ``(n_lines, n_outputs)`` [output unit / input unit,
        e.g. (m/s2)/m].
    variance : numpy.ndarray
        Noise variance of ``values`` (``E|G_hat - G|^2``), same shape, real [(output/input)^2].
    n_periods : int
        Periods averaged (for FRF_EVa: the smallest over the averaged FRFs).
    fs_hz : float
        Sample rate [Hz].
    n_per_period : int
        Samples per period N.
    first_period : int
        Index in the record of the first period used (0 if periods were given directly).
    x_mean, y_mean : numpy.ndarray or None
        Period-averaged input and output spectra on the lines (unnormalised rfft), shapes
        ``(n_lines,)`` and like ``values``; ``None`` for averaged FRFs.
    """

    name: str
    lines: np.ndarray
    values: np.ndarray
    variance: np.ndarray
    n_periods: int
    fs_hz: float
    n_per_period: int
    first_period: int = 0
    x_mean: np.ndarray | None = None
    y_mean: np.ndarray | None = None

    def __post_init__(self) -> None:
        lines = _check_lines(self.lines, self.n_per_period)
        values = np.asarray(self.values, dtype=complex)
        variance = np.asarray(self.variance, dtype=float)
        if values.ndim not in (1, 2) or values.shape[0] != lines.size:
            raise FRFError(f"values must have shape (n_lines,) or (n_lines, n_outputs) with "
                           f"n_lines={lines.size}, got {values.shape}")
        if variance.shape != values.shape:
            raise FRFError(f"variance shape {variance.shape} differs from values shape {values.shape}")
        for field, value in (("lines", lines), ("values", values), ("variance", variance),
                             ("x_mean", self.x_mean), ("y_mean", self.y_mean)):
            object.__setattr__(self, field, readonly(value))
        object.__setattr__(self, "fs_hz", _check_fs(self.fs_hz))

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Frequencies of the lines, ``lines * fs_hz / n_per_period`` [Hz]."""
        return self.lines * (self.fs_hz / self.n_per_period)

    @property
    def std(self) -> np.ndarray:
        """Noise standard deviation of ``values`` [output unit / input unit]."""
        return np.sqrt(self.variance)

    def restrict(self, lines: ArrayLike) -> FRF:
        """The same FRF on a subset of its lines (every line in ``lines`` must be present)."""
        lines = _check_lines(lines, self.n_per_period)
        index = np.searchsorted(self.lines, lines)
        index_ok = np.minimum(index, self.lines.size - 1)
        missing = lines[(index >= self.lines.size) | (self.lines[index_ok] != lines)]
        if missing.size:
            raise FRFError(f"lines {missing.tolist()} are not lines of FRF {self.name!r}")
        pick = (lambda a: None if a is None else a[index])
        return FRF(self.name, lines, self.values[index], self.variance[index], self.n_periods,
                   self.fs_hz, self.n_per_period, self.first_period, pick(self.x_mean), pick(self.y_mean))


def period_spectra(periods: ArrayLike, lines: ArrayLike) -> np.ndarray:
    """Spectra of every period on the given lines.

    Parameters
    ----------
    periods : array_like
        Shape ``(n_periods, N)`` or ``(n_periods, N, n_channels)``.
    lines : array_like of int
        FFT lines.

    Returns
    -------
    numpy.ndarray
        Complex, shape ``(n_periods, n_lines)`` or ``(n_periods, n_lines, n_channels)``
        (unnormalised rfft along the time axis).
    """
    p = np.asarray(periods, dtype=float)
    if p.ndim not in (2, 3):
        raise FRFError(f"periods must have shape (n_periods, N[, n_channels]), got {p.shape}")
    lines = _check_lines(lines, p.shape[1])
    return np.fft.rfft(p, axis=1)[:, lines]


def frf_ev(x_periods: ArrayLike, y_periods: ArrayLike, lines: ArrayLike, fs_hz: float,
           name: str = "", first_period: int = 0) -> FRF:
    """Errors-in-variables FRF, eq. (5), and its noise variance.

    ``FRF_EV(k) = Ybar(k) / Xbar(k)`` with ``Xbar = mean_i X_i``, ``Ybar = mean_i Y_i`` over the
    ``m`` given periods. The variance is the first-order (linearised) formula for the ratio of
    two sample means (Pintelon & Schoukens, System Identification, 2012, ch. 2)::

        var(G) = |G|^2 / m * ( s2_Y / |Ybar|^2 + s2_X / |Xbar|^2 - 2 Re( s_YX / (Ybar conj(Xbar)) ) )

    with the sample (co)variances over periods, denominator ``m - 1``:
    ``s2_X = sum_i |X_i - Xbar|^2 / (m-1)``, ``s2_Y`` likewise and
    ``s_YX = sum_i (Y_i - Ybar) conj(X_i - Xbar) / (m-1)``. The covariance term matters when the
    same noise enters input and output (e.g. noise before the plant that is also measured at its
    input). Valid for a high signal-to-noise ratio on each line; it describes noise only, not the
    nonlinear distortion (that needs several excitations: :func:`average_frf`).

    Parameters
    ----------
    x_periods : array_like
        Steady input periods, shape ``(m, N)`` [input unit, e.g. m].
    y_periods : array_like
        Steady output periods, shape ``(m, N)`` or ``(m, N, n_outputs)`` (or a list of
        ``(m, N)`` arrays, one per output) [output unit, e.g. m/s2].
    lines : array_like of int
        Excited FFT lines (e.g. ``Excitation.lines``).
    fs_hz : float
        Sample rate [Hz].
    name : str
        Label of the result.
    first_period : int
        Record index of the first period given, stored for traceability.

    Returns
    -------
    FRF
        Values of shape ``(n_lines,)`` or ``(n_lines, n_outputs)``.

    Raises
    ------
    FRFError
        On bad shapes or fewer than 2 periods (no variance from one period).
    UnexcitedLineError
        If ``|Xbar|`` on a requested line is below ``UNEXCITED_FRACTION`` of its largest value.
    """
    fs_hz = _check_fs(fs_hz)
    x = np.asarray(x_periods, dtype=float)
    y = _channels_last(y_periods, "y_periods")
    if x.ndim != 2:
        raise FRFError(f"x_periods must have shape (n_periods, N), got {x.shape}")
    if y.ndim not in (2, 3) or y.shape[:2] != x.shape:
        raise FRFError(f"y_periods must have shape {x.shape} or {x.shape + ('n_outputs',)}, got {y.shape}")
    m, n_per_period = x.shape
    if m < 2:
        raise FRFError(f"need at least 2 periods to estimate the noise variance, got {m}")
    lines = _check_lines(lines, n_per_period)
    X = period_spectra(x, lines)                     # (m, L)
    Y = period_spectra(y, lines)                     # (m, L[, p])
    x_mean, y_mean = X.mean(axis=0), Y.mean(axis=0)
    ax = np.abs(x_mean)
    weak = ~(ax > UNEXCITED_FRACTION * ax.max())  # all lines weak if the input is zero
    if weak.any():
        raise UnexcitedLineError(
            f"{name or 'FRF'}: lines {lines[weak].tolist()} are not excited (|Xbar| below "
            f"{UNEXCITED_FRACTION:g} of its maximum); pass the excited lines only")
    if y.ndim == 3:  # broadcast the input over the outputs
        X, x_mean = X[:, :, None], x_mean[:, None]
    G = y_mean / x_mean
    dX, dY = X - x_mean, Y - y_mean
    s2_x = np.sum(np.abs(dX) ** 2, axis=0) / (m - 1)
    s2_y = np.sum(np.abs(dY) ** 2, axis=0) / (m - 1)
    s_yx = np.sum(dY * np.conj(dX), axis=0) / (m - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # |G|^2 s2_Y/|Ybar|^2 = s2_Y/|Xbar|^2 stays finite where Ybar = 0; so write it that way.
        var = (s2_y + np.abs(G) ** 2 * s2_x
               - 2.0 * np.real(np.conj(G) * s_yx)) / (m * np.abs(x_mean) ** 2)
    var = np.maximum(var, 0.0)  # rounding can make a zero variance slightly negative
    return FRF(name, lines, G, var, m, fs_hz, n_per_period, int(first_period),
               x_mean if y.ndim == 2 else x_mean[:, 0], y_mean)


def _steady_range(x_periods: np.ndarray, y_periods: np.ndarray, tol: float, min_periods: int,
                  max_periods: int | None, name: str) -> slice:
    first = max(first_steady_period(x_periods, tol, min_periods, f"{name}: input"),
                first_steady_period(y_periods, tol, min_periods, f"{name}: output"))
    if max_periods is not None:
        max_periods = _check_int(max_periods, "max_periods", minimum=max(min_periods, 2))
        first = max(first, x_periods.shape[0] - max_periods)
    return slice(first, None)


def measure_frf(x: ArrayLike, y: ArrayLike, n_per_period: int, lines: ArrayLike, fs_hz: float,
                tol: float = 1e-2, min_periods: int = 2, max_periods: int | None = None,
                name: str = "") -> FRF:
    """FRF_EV of one experiment from its records, keeping the steady periods only.

    The records are cut into periods (:func:`split_periods`); the first steady period of the
    input and of the output (:func:`first_steady_period`) are found and the later of the two is
    used; with ``max_periods`` only the last ``max_periods`` periods are used (the paper uses 15).

    Parameters
    ----------
    x : array_like
        Input record, shape ``(n_samples,)`` [input unit, m].
    y : array_like
        Output record, ``(n_samples,)`` or ``(n_samples, n_outputs)``, or a list of 1-D records
        [output unit, m/s2].
    n_per_period : int
        Samples per period.
    lines : array_like of int
        Excited FFT lines.
    fs_hz : float
        Sample rate [Hz].
    tol : float
        Steady-state tolerance [-] (see :func:`first_steady_period`).
    min_periods : int
        Fewest steady periods to accept, >= 2.
    max_periods : int, optional
        Use at most this many (the last) periods.
    name : str
        Label; also names the signal in a :class:`NotSteadyError`.

    Returns
    -------
    FRF
        With ``first_period`` the record index of the first period used.
    """
    min_periods = _check_int(min_periods, "min_periods", minimum=2)
    xp = split_periods(x, n_per_period)
    yp = split_periods(y, n_per_period)
    if xp.ndim != 2:
        raise FRFError(f"x must be a single input record (1-D), got shape {np.shape(x)}")
    if yp.shape[0] != xp.shape[0]:
        raise FRFError(f"x and y have different lengths ({xp.shape[0]} vs {yp.shape[0]} periods)")
    keep = _steady_range(xp, yp, tol, min_periods, max_periods, name or "FRF")
    return frf_ev(xp[keep], yp[keep], lines, fs_hz, name=name, first_period=keep.start)


# --------------------------------------------------------------------------------------------
# FRF_EVa and the nonlinear distortion


@dataclass(frozen=True, eq=False)
class AveragedFRF:
    """FRF_EVa (eq. (6)) with its members and their spread.

    Attributes
    ----------
    frf : FRF
        The mean of the members on the common lines. Its ``variance`` is the noise variance of
        the mean, ``sum_i var_i / M^2`` (the experiments are independent); ``n_periods`` is the
        smallest of the members'.
    members : tuple of FRF
        The averaged FRF_EV, each restricted to the common lines.
    spread : numpy.ndarray
        Per line (and output), ``sqrt(mean_i |G_i - G_a|^2) / |G_a|`` [-]: the relative RMS
        deviation of the members from their mean. Noise and the stochastic nonlinear
        distortion (which depends on the phases of the excitation) both contribute.
    noise_spread : numpy.ndarray
        The part of ``spread`` that noise alone explains: ``sqrt((1 - 1/M) mean_i var_i) / |G_a|``
        [-], the expectation of the spread for a linear plant. ``spread`` clearly above it
        indicates nonlinear distortion.
    n_members : numpy.ndarray
        Members averaged on each line: all of them without a low-power mask.
    """

    frf: FRF
    members: tuple[FRF, ...]
    spread: np.ndarray
    noise_spread: np.ndarray
    n_members: np.ndarray | None = None  # members averaged on each line (the low-power mask)

    def __post_init__(self) -> None:
        object.__setattr__(self, "spread", readonly(np.asarray(self.spread, dtype=float)))
        object.__setattr__(self, "noise_spread", readonly(np.asarray(self.noise_spread, dtype=float)))

    @property
    def lines(self) -> np.ndarray:
        return self.frf.lines

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.frf.frequencies_hz

    @property
    def distortion(self) -> float:
        """Median of ``spread`` over all lines (and outputs) [-]."""
        return float(np.median(self.spread))


def running_median(values: np.ndarray, window: int) -> np.ndarray:
    """Median of each valid line and its valid neighbours (``window`` valid lines, fewer at the
    ends); invalid (NaN) lines stay NaN and are skipped, so unexcited lines do not thin it."""
    values = np.asarray(values, dtype=float)
    valid = np.flatnonzero(np.isfinite(values))
    compact = values[valid]
    half = window // 2
    out = np.full(values.shape, np.nan)
    for j, k in enumerate(valid):
        out[k] = np.median(compact[max(0, j - half): j + half + 1])
    return out


def common_lines(frfs: Sequence[FRF]) -> np.ndarray:
    """Lines present in every FRF (or FRFMatrix), sorted."""
    if not frfs:
        raise FRFError("frfs is empty")
    lines = frfs[0].lines
    for f in frfs[1:]:
        lines = np.intersect1d(lines, f.lines)
    return lines


def informative_lines(frf: FRF, min_power: float) -> np.ndarray:
    """Mask of the lines where the excitation puts at least ``min_power`` times its mean line power.

    A periodic random sequence has random line amplitudes; on its weakest lines its FRF_EV is
    mostly the distortion of the other lines, so there it says little about the plant. Needs the
    period-averaged input spectrum (``frf.x_mean``); all lines count when it is absent."""
    if frf.x_mean is None or not min_power > 0:
        return np.ones(frf.lines.shape, dtype=bool)
    power = np.abs(np.asarray(frf.x_mean)) ** 2
    return power >= min_power * power.mean()


def average_frf(frfs: Sequence[FRF], lines: Literal["intersection", "equal"] = "intersection",
                name: str = "FRF_EVa", min_power: float = 0.0) -> AveragedFRF:
    """FRF_EVa = mean of several FRF_EV (eq. (6)) and their spread.

    With ``min_power > 0`` a member takes part in the mean (and the spread) of a line only where
    its excitation carries at least that fraction of its mean line power
    (:func:`informative_lines`, the same mask the robustness check uses); a line no member
    excites that well takes all members.

    Parameters
    ----------
    frfs : sequence of FRF
        At least 2 FRFs of the same plant with equal ``fs_hz``, ``n_per_period`` and output
        count (e.g. one per excitation of :func:`sprayboom.identification.excitation.standard_excitations`).
    lines : {"intersection", "equal"}
        ``"intersection"``: average on the lines every FRF has (the sweep may lack edge lines);
        ``"equal"``: require identical line sets.
    name : str
        Name of the averaged FRF.
    min_power : float
        Low-power mask (fraction of an excitation's mean line power), 0: none.

    Returns
    -------
    AveragedFRF

    Raises
    ------
    FRFError
        On fewer than 2 FRFs, mismatched ``fs_hz`` / ``n_per_period`` / shapes, differing lines
        with ``lines="equal"``, or an empty intersection.
    """
    frfs = tuple(frfs)
    if len(frfs) < 2:
        raise FRFError(f"frfs must hold at least 2 FRFs to average, got {len(frfs)}")
    ref = frfs[0]
    for f in frfs[1:]:
        if f.fs_hz != ref.fs_hz or f.n_per_period != ref.n_per_period:
            raise FRFError(f"FRF {f.name!r} has fs_hz={f.fs_hz:g}, n_per_period={f.n_per_period}; "
                           f"{ref.name!r} has fs_hz={ref.fs_hz:g}, n_per_period={ref.n_per_period}")
        if f.values.shape[1:] != ref.values.shape[1:]:
            raise FRFError(f"FRF {f.name!r} has {f.values.shape[1:]} outputs, {ref.name!r} has "
                           f"{ref.values.shape[1:]}")
    if lines == "equal":
        for f in frfs[1:]:
            if not np.array_equal(f.lines, ref.lines):
                raise FRFError(f"lines='equal' but FRF {f.name!r} has other lines than {ref.name!r}")
        common = ref.lines
    elif lines == "intersection":
        common = common_lines(frfs)
        if common.size == 0:
            raise FRFError("the FRFs have no line in common")
    else:
        raise FRFError(f"lines must be 'intersection' or 'equal', got {lines!r}")
    members = tuple(f.restrict(common) for f in frfs)
    G = np.stack([f.values for f in members])          # (M, L[, p])
    V = np.stack([f.variance for f in members])
    use = np.stack([informative_lines(f, min_power) for f in members])  # (M, L)
    use[:, ~use.any(axis=0)] = True
    use = use.reshape(use.shape + (1,) * (G.ndim - 2))
    M = use.sum(axis=0)                                # members per line
    Ga = np.where(use, G, 0.0).sum(axis=0) / M
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.sqrt(np.where(use, np.abs(G - Ga) ** 2, 0.0).sum(axis=0) / M) / np.abs(Ga)
        noise_spread = np.sqrt((1.0 - 1.0 / M) * np.where(use, V, 0.0).sum(axis=0) / M) / np.abs(Ga)
    variance = np.where(use, V, 0.0).sum(axis=0) / M**2
    M_shape = np.broadcast_to(M, Ga.shape)
    avg = FRF(name, common, Ga, variance, min(f.n_periods for f in members), ref.fs_hz, ref.n_per_period)
    return AveragedFRF(avg, members, spread, noise_spread, readonly(M_shape.astype(int)))


def distortion_summary(averaged: AveragedFRF, band_hz: tuple[float, float] | None = None,
                       statistic: Literal["median", "max", "mean"] = "median") -> float:
    """Scalar summary of the spread between excitations over a band.

    Parameters
    ----------
    averaged : AveragedFRF
    band_hz : (float, float), optional
        Only lines with ``f_min <= f <= f_max`` [Hz]; all lines if omitted.
    statistic : {"median", "max", "mean"}
        Over lines (and outputs).

    Returns
    -------
    float
        [-]
    """
    spread = averaged.spread
    freqs = averaged.frequencies_hz
    if spread.ndim == 2:  # several outputs: one value per line and output
        freqs = np.repeat(freqs, spread.shape[1])
        spread = spread.reshape(-1)
    return _summarise(spread, freqs, band_hz, statistic, "averaged FRF")


# --------------------------------------------------------------------------------------------
# MIMO


@dataclass(frozen=True, eq=False)
class FRFMatrix:
    """An FRF matrix per line from ``n_inputs`` independent experiments.

    Attributes
    ----------
    name : str
        Label.
    lines : numpy.ndarray
        FFT lines (int), shape ``(n_lines,)``.
    values : numpy.ndarray
        Complex, shape ``(n_lines, n_outputs, n_inputs)``; ``values[l, o, i]`` is output ``o``
        over input ``i`` [output unit / input unit].
    variance : numpy.ndarray
        First-order noise variance of each entry, same shape, real.
    input_condition : numpy.ndarray
        2-norm condition number of the period-averaged input matrix per line [-].
    n_periods : tuple of int
        Periods averaged per experiment.
    fs_hz : float
        Sample rate [Hz].
    n_per_period : int
        Samples per period.
    """

    name: str
    lines: np.ndarray
    values: np.ndarray
    variance: np.ndarray
    input_condition: np.ndarray
    n_periods: tuple[int, ...]
    fs_hz: float
    n_per_period: int

    def __post_init__(self) -> None:
        lines = _check_lines(self.lines, self.n_per_period)
        values = np.asarray(self.values, dtype=complex)
        if values.ndim != 3 or values.shape[0] != lines.size:
            raise FRFError(f"values must have shape (n_lines={lines.size}, n_outputs, n_inputs), "
                           f"got {values.shape}")
        for field, value in (("lines", lines), ("values", values),
                             ("variance", np.asarray(self.variance, dtype=float)),
                             ("input_condition", np.asarray(self.input_condition, dtype=float))):
            object.__setattr__(self, field, readonly(value))
        object.__setattr__(self, "n_periods", tuple(int(m) for m in self.n_periods))
        object.__setattr__(self, "fs_hz", _check_fs(self.fs_hz))

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Frequencies of the lines [Hz]."""
        return self.lines * (self.fs_hz / self.n_per_period)


def frf_matrix(x_periods: Sequence[ArrayLike], y_periods: Sequence[ArrayLike], lines: ArrayLike,
               fs_hz: float, name: str = "G") -> FRFMatrix:
    """FRF matrix ``G = Ybar Xbar^{-1}`` per line from ``n_inputs`` experiments.

    Column ``e`` of ``Xbar`` (``n_inputs x n_experiments``) and of ``Ybar``
    (``n_outputs x n_experiments``) are the period-averaged input and output spectra of
    experiment ``e`` on the line; ``n_experiments`` must equal ``n_inputs``. For the boom, e.g.
    a common-mode experiment (equal setpoints) and a differential-mode experiment (opposite
    setpoints), with different excitation signals or phases.

    Variance (first order, experiments independent): with the residuals
    ``r_{e,i} = Y_{e,i} - G X_{e,i}`` of period ``i`` of experiment ``e`` and their sample
    variance ``s2_e`` (per output, denominator ``m_e - 1``)::

        var(G[o, j]) = sum_e |Xbar^{-1}[e, j]|^2 * s2_e[o] / m_e

    which for one input reduces to the formula of :func:`frf_ev`.

    Parameters
    ----------
    x_periods : sequence of array_like
        Per experiment, the steady input periods, shape ``(m_e, N, n_inputs)`` [m].
    y_periods : sequence of array_like
        Per experiment, the steady output periods, shape ``(m_e, N, n_outputs)`` [m/s2].
    lines : array_like of int
        Lines excited in every experiment (e.g. ``numpy.intersect1d`` of the excitations' lines).
    fs_hz : float
        Sample rate [Hz].
    name : str
        Label.

    Returns
    -------
    FRFMatrix

    Raises
    ------
    FRFError
        On bad shapes, a wrong number of experiments or fewer than 2 periods in one.
    SingularInputError
        If the input matrix of a line has a condition number above ``MAX_INPUT_CONDITION`` (the
        experiments do not excite independent input directions there).
    """
    fs_hz = _check_fs(fs_hz)
    if len(x_periods) != len(y_periods):
        raise FRFError(f"x_periods has {len(x_periods)} experiments, y_periods {len(y_periods)}")
    xs = [np.asarray(x, dtype=float) for x in x_periods]
    ys = [np.asarray(y, dtype=float) for y in y_periods]
    n_exp = len(xs)
    for e, (x, y) in enumerate(zip(xs, ys)):
        if x.ndim != 3 or y.ndim != 3 or x.shape[:2] != y.shape[:2]:
            raise FRFError(f"experiment {e}: x_periods and y_periods must have shapes (m, N, n_inputs) "
                           f"and (m, N, n_outputs) with equal m, N; got {x.shape} and {y.shape}")
        if x.shape[1:] != xs[0].shape[1:] or y.shape[1:] != ys[0].shape[1:]:
            raise FRFError(f"experiment {e}: period length or channel count differs from experiment 0")
        if x.shape[0] < 2:
            raise FRFError(f"experiment {e}: need at least 2 periods, got {x.shape[0]}")
    if n_exp == 0 or xs[0].shape[2] != n_exp:
        raise FRFError(f"need one experiment per input: {xs[0].shape[2] if xs else 0} inputs, "
                       f"{n_exp} experiments")
    n_per_period = xs[0].shape[1]
    lines = _check_lines(lines, n_per_period)
    Xs = [period_spectra(x, lines) for x in xs]   # each (m_e, L, n_in)
    Ys = [period_spectra(y, lines) for y in ys]   # each (m_e, L, n_out)
    Xbar = np.stack([X.mean(axis=0) for X in Xs], axis=-1)  # (L, n_in, n_exp)
    Ybar = np.stack([Y.mean(axis=0) for Y in Ys], axis=-1)  # (L, n_out, n_exp)
    cond = np.linalg.cond(Xbar)
    bad = ~(cond <= MAX_INPUT_CONDITION)
    if bad.any():
        raise SingularInputError(
            f"{name}: the input matrix is singular or badly conditioned (cond > {MAX_INPUT_CONDITION:g}) "
            f"on lines {lines[bad].tolist()[:10]}{' ...' if bad.sum() > 10 else ''}: the experiments "
            f"must excite independent input directions")
    Xinv = np.linalg.inv(Xbar)                    # (L, n_exp, n_in)
    G = Ybar @ Xinv                               # (L, n_out, n_in)
    var = np.zeros(G.shape)
    for e, (X, Y) in enumerate(zip(Xs, Ys)):
        m = X.shape[0]
        r = Y - np.einsum("lij,mlj->mli", G, X)   # residuals, (m, L, n_out)
        s2 = np.sum(np.abs(r - r.mean(axis=0)) ** 2, axis=0) / (m - 1)   # (L, n_out)
        var += s2[:, :, None] * (np.abs(Xinv[:, e, :]) ** 2)[:, None, :] / m
    return FRFMatrix(name, lines, G, var, cond, tuple(X.shape[0] for X in Xs), fs_hz, n_per_period)


def measure_frf_matrix(x: Sequence[ArrayLike], y: Sequence[ArrayLike], n_per_period: int,
                       lines: ArrayLike, fs_hz: float, tol: float = 1e-2, min_periods: int = 2,
                       max_periods: int | None = None, name: str = "G") -> FRFMatrix:
    """:func:`frf_matrix` from records, keeping the steady periods of each experiment.

    Parameters
    ----------
    x : sequence of array_like
        Per experiment the input record, shape ``(n_samples_e, n_inputs)`` [m].
    y : sequence of array_like
        Per experiment the output record, shape ``(n_samples_e, n_outputs)`` [m/s2].
    n_per_period : int
        Samples per period (equal in all experiments).
    lines : array_like of int
        Lines excited in every experiment.
    fs_hz : float
        Sample rate [Hz].
    tol, min_periods, max_periods
        As in :func:`measure_frf`, per experiment.
    name : str
        Label; experiment ``e`` is named ``f"{name}[{e}]"`` in a :class:`NotSteadyError`.

    Returns
    -------
    FRFMatrix
    """
    min_periods = _check_int(min_periods, "min_periods", minimum=2)
    if len(x) != len(y):
        raise FRFError(f"x has {len(x)} experiments, y {len(y)}")
    xps, yps = [], []
    for e, (xe, ye) in enumerate(zip(x, y)):
        xp, yp = split_periods(xe, n_per_period), split_periods(ye, n_per_period)
        if xp.shape[0] != yp.shape[0]:
            raise FRFError(f"experiment {e}: x and y have different lengths")
        keep = _steady_range(xp, yp, tol, min_periods, max_periods, f"{name}[{e}]")
        xps.append(xp[keep])
        yps.append(yp[keep])
    return frf_matrix(xps, yps, lines, fs_hz, name=name)


# --------------------------------------------------------------------------------------------
# Decoupling, eq. (1)


def to_modal(signals: ArrayLike) -> np.ndarray:
    """Left/right signals to (translation, rotation) coordinates of eq. (1).

    Applies ``V^T`` (inputs) or equivalently ``U^T`` (outputs; ``U = V`` for the paper's
    rotations) along the last axis: ``t = (left + right) / sqrt2``, ``r = (right - left) / sqrt2``.
    With these coordinates the plant is ``diag(sigma_t, sigma_r)``, so each mode is a SISO
    identification (e.g. :func:`measure_frf` on ``to_modal(u)[:, 0]`` and ``to_modal(a)[:, 0]``).

    Parameters
    ----------
    signals : array_like
        Shape ``(..., 2)``, last axis (left, right) [any unit].

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 2)``, last axis (translation, rotation) [same unit].
    """
    s = _channels_last(signals, "signals")
    if s.shape[-1:] != (2,):
        raise FRFError(f"signals must have a last axis of length 2 (left, right), got shape {s.shape}")
    return s @ VT_PAPER.T


@dataclass(frozen=True, eq=False)
class Decoupled:
    """An FRF matrix in the rotated coordinates ``D = U^T G V``.

    Attributes
    ----------
    values : numpy.ndarray
        Complex, shape ``(n_lines, 2, 2)``; the diagonal is (sigma_t, sigma_r).
    row_ratio : numpy.ndarray
        Shape ``(n_lines, 2)``: ``|D[0,1]| / |D[0,0]|`` and ``|D[1,0]| / |D[1,1]|`` [-], the
        off-diagonal entry of each row relative to that row's diagonal entry (``inf`` where the
        diagonal is 0).
    frequencies_hz : numpy.ndarray or None
        Frequencies of the lines [Hz] (None when built from a bare array).
    lines : numpy.ndarray or None
        FFT lines (None when built from a bare array).
    name : str
        Label.
    """

    values: np.ndarray
    row_ratio: np.ndarray
    frequencies_hz: np.ndarray | None = None
    lines: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        for field in ("values", "row_ratio", "frequencies_hz", "lines"):
            object.__setattr__(self, field, readonly(getattr(self, field)))

    @property
    def sigma_t(self) -> np.ndarray:
        """Translation (common-mode) FRF ``D[:, 0, 0]``."""
        return self.values[:, 0, 0]

    @property
    def sigma_r(self) -> np.ndarray:
        """Rotation (differential-mode) FRF ``D[:, 1, 1]``."""
        return self.values[:, 1, 1]

    @property
    def ratio(self) -> np.ndarray:
        """Coupling ratio per line: the larger of the two ``row_ratio`` entries [-]."""
        return self.row_ratio.max(axis=1)


def decouple(g: FRFMatrix | ArrayLike, u: ArrayLike = U_PAPER, vt: ArrayLike = VT_PAPER) -> Decoupled:
    """Rotate a 2x2 FRF matrix into the decoupled coordinates: ``D = U^T G V``.

    If ``G = U diag(sigma_t, sigma_r) V^T`` holds exactly (a plant symmetric between left and
    right), ``D`` is diagonal and the coupling ratio is 0. ``U`` and ``V`` must be orthogonal.

    Parameters
    ----------
    g : FRFMatrix or array_like
        Shape ``(n_lines, 2, 2)`` (or ``(2, 2)`` for one line).
    u : array_like
        Output rotation ``U`` (default eq. (1)).
    vt : array_like
        Input rotation as ``V^T`` (default eq. (1)).

    Returns
    -------
    Decoupled
    """
    u = np.asarray(u, dtype=float)
    vt = np.asarray(vt, dtype=float)
    for label, mat in (("u", u), ("vt", vt)):
        if mat.shape != (2, 2) or not np.allclose(mat @ mat.T, np.eye(2), atol=1e-12):
            raise FRFError(f"{label} must be an orthogonal 2x2 matrix, got {mat.tolist()}")
    if isinstance(g, FRFMatrix):
        values, freqs, lines, name = g.values, g.frequencies_hz, g.lines, g.name
    else:
        values, freqs, lines, name = np.asarray(g, dtype=complex), None, None, ""
        if values.shape == (2, 2):
            values = values[None]
    if values.ndim != 3 or values.shape[1:] != (2, 2):
        raise FRFError(f"g must have shape (n_lines, 2, 2), got {values.shape}")
    d = u.T @ values @ vt.T
    with np.errstate(divide="ignore", invalid="ignore"):
        row_ratio = np.stack([np.abs(d[:, 0, 1]) / np.abs(d[:, 0, 0]),
                              np.abs(d[:, 1, 0]) / np.abs(d[:, 1, 1])], axis=1)
    row_ratio = np.where(np.isnan(row_ratio), np.inf, row_ratio)  # 0/0: no diagonal to compare with
    return Decoupled(d, row_ratio, freqs, lines, name)


def coupling_summary(decoupled: Decoupled, band_hz: tuple[float, float] | None = None,
                     statistic: Literal["median", "max", "mean"] = "median") -> float:
    """Scalar summary of :attr:`Decoupled.ratio` over a band.

    Parameters
    ----------
    decoupled : Decoupled
    band_hz : (float, float), optional
        Only lines with ``f_min <= f <= f_max`` [Hz] (needs frequencies); all lines if omitted.
    statistic : {"median", "max", "mean"}
        Over the lines.

    Returns
    -------
    float
        [-]
    """
    return _summarise(decoupled.ratio, decoupled.frequencies_hz, band_hz, statistic, "decoupled FRF")
