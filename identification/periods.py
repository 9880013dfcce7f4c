"""Periodic records and their periods: the conventions, checks and errors the FRF estimators share
(paper section 3): cutting a record into periods, the steady-state test, the spectra of the periods.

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

The estimators are in :mod:`sprayboom.identification.frf` (SISO / SIMO FRF_EV, FRF_EVa) and
:mod:`sprayboom.identification.decoupling` (the 2x2 FRF matrix and the paper's decoupling).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from sprayboom.common.checks import check_count, check_positive
from sprayboom.common.errors import IdentificationError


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


def channels_last(data: ArrayLike, what: str) -> np.ndarray:
    """A list/tuple of equal signals -> stacked on the last axis; arrays pass through."""
    if isinstance(data, (list, tuple)):
        try:
            return np.stack([np.asarray(c, dtype=float) for c in data], axis=-1)
        except ValueError as exc:
            raise FRFError(f"{what}: the channels of a list must have equal shapes ({exc})") from None
    return np.asarray(data, dtype=float)


def check_int(value: object, name: str, minimum: int) -> int:
    return check_count(value, name, minimum, FRFError)


def check_fs(fs_hz: object) -> float:
    if isinstance(fs_hz, np.generic):
        fs_hz = fs_hz.item()
    return check_positive(fs_hz, "fs_hz", FRFError)


def check_lines(lines: ArrayLike, n_per_period: int) -> np.ndarray:
    arr = np.asarray(lines)
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise FRFError(f"lines must be a non-empty 1-D array of int FFT lines, got {lines!r}")
    if np.any(np.diff(arr) <= 0):
        raise FRFError("lines must be strictly increasing")
    if arr[0] < 0 or arr[-1] > n_per_period // 2:
        raise FRFError(f"lines must lie in 0..{n_per_period // 2} for {n_per_period} samples per period, "
                       f"got {arr[0]}..{arr[-1]}")
    return arr.astype(np.int64)


def summarise(values: np.ndarray, frequencies_hz: np.ndarray | None, band_hz: tuple[float, float] | None,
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
    x = channels_last(signal, "signal")
    n_per_period = check_int(n_per_period, "n_per_period", minimum=1)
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
    min_steady = check_int(min_steady, "min_steady", minimum=1)
    ratio = steadiness(periods)
    unsteady = np.flatnonzero(~(ratio <= tol))  # NaN counts as unsteady
    first = int(unsteady[-1]) + 1 if unsteady.size else 0
    n_steady = ratio.size - first
    if n_steady < min_steady:
        raise NotSteadyError(name, n_steady, min_steady, ratio.size, tol)
    return first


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
    lines = check_lines(lines, p.shape[1])
    return np.fft.rfft(p, axis=1)[:, lines]


def steady_range(x_periods: np.ndarray, y_periods: np.ndarray, tol: float, min_periods: int,
                  max_periods: int | None, name: str) -> slice:
    first = max(first_steady_period(x_periods, tol, min_periods, f"{name}: input"),
                first_steady_period(y_periods, tol, min_periods, f"{name}: output"))
    if max_periods is not None:
        max_periods = check_int(max_periods, "max_periods", minimum=max(min_periods, 2))
        first = max(first, x_periods.shape[0] - max_periods)
    return slice(first, None)
