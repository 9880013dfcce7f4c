"""Nonparametric FRF estimation from periodic experiments (paper section 3, eqs. (5), (6)).

The conventions of records, periods and lines are those of :mod:`sprayboom.identification.periods`.
Contents: :func:`frf_ev` / :func:`measure_frf` (errors-in-variables FRF and its noise variance),
:func:`average_frf` (FRF_EVa and the spread between excitations as a nonlinear-distortion
measure), the low-power mask (:func:`informative_lines`) and :func:`running_median`. The 2x2 FRF
matrix and the decoupling of eq. (1) are in :mod:`sprayboom.identification.decoupling`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike

from sprayboom.common.checks import readonly
from sprayboom.identification.periods import (FRFError, UnexcitedLineError, channels_last, check_fs, check_int,
                                              check_lines, period_spectra, split_periods, steady_range, summarise)

#: A line is "not excited" if its period-averaged input magnitude is below this fraction of the
#: largest one on the requested lines.
UNEXCITED_FRACTION = 1e-9
#: The low-power mask of FRF_EVa and of the robustness check: a line counts for an excitation only
#: where it carries at least this fraction of that excitation's mean line power (10 dB below the
#: mean, where its FRF_EV is mostly distortion from the other lines; about 10 % of a periodic
#: random sequence's lines, none of a multisine's).
LOW_POWER_FRACTION = 0.1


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
        lines = check_lines(self.lines, self.n_per_period)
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
        object.__setattr__(self, "fs_hz", check_fs(self.fs_hz))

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
        lines = check_lines(lines, self.n_per_period)
        index = np.searchsorted(self.lines, lines)
        index_ok = np.minimum(index, self.lines.size - 1)
        missing = lines[(index >= self.lines.size) | (self.lines[index_ok] != lines)]
        if missing.size:
            raise FRFError(f"lines {missing.tolist()} are not lines of FRF {self.name!r}")
        pick = (lambda a: None if a is None else a[index])
        return FRF(self.name, lines, self.values[index], self.variance[index], self.n_periods,
                   self.fs_hz, self.n_per_period, self.first_period, pick(self.x_mean), pick(self.y_mean))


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
    fs_hz = check_fs(fs_hz)
    x = np.asarray(x_periods, dtype=float)
    y = channels_last(y_periods, "y_periods")
    if x.ndim != 2:
        raise FRFError(f"x_periods must have shape (n_periods, N), got {x.shape}")
    if y.ndim not in (2, 3) or y.shape[:2] != x.shape:
        raise FRFError(f"y_periods must have shape {x.shape} or {x.shape + ('n_outputs',)}, got {y.shape}")
    m, n_per_period = x.shape
    if m < 2:
        raise FRFError(f"need at least 2 periods to estimate the noise variance, got {m}")
    lines = check_lines(lines, n_per_period)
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
    min_periods = check_int(min_periods, "min_periods", minimum=2)
    xp = split_periods(x, n_per_period)
    yp = split_periods(y, n_per_period)
    if xp.ndim != 2:
        raise FRFError(f"x must be a single input record (1-D), got shape {np.shape(x)}")
    if yp.shape[0] != xp.shape[0]:
        raise FRFError(f"x and y have different lengths ({xp.shape[0]} vs {yp.shape[0]} periods)")
    keep = steady_range(xp, yp, tol, min_periods, max_periods, name or "FRF")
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
    return summarise(spread, freqs, band_hz, statistic, "averaged FRF")
