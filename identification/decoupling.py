"""The 2x2 FRF matrix from two independent experiments and the paper's decoupling, eq. (1):
``G = U diag(sigma_t, sigma_r) V^T`` with constant rotations, so that translation and rotation
are identified as two SISO systems (conventions: :mod:`sprayboom.identification.periods`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike

from sprayboom.common.checks import readonly
from sprayboom.identification.periods import (FRFError, SingularInputError, channels_last, check_fs, check_int,
                                              check_lines, period_spectra, split_periods, steady_range, summarise)

SQRT1_2 = np.sqrt(0.5)
#: Output rotation of eq. (1): G = U diag(sigma_t, sigma_r) V^T.
U_PAPER = SQRT1_2 * np.array([[1.0, -1.0], [1.0, 1.0]])
#: Input rotation of eq. (1), as V^T.
VT_PAPER = SQRT1_2 * np.array([[1.0, 1.0], [-1.0, 1.0]])
#: Largest accepted condition number of the 2x2 (n x n) input matrix of a MIMO line.
MAX_INPUT_CONDITION = 1e8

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
        lines = check_lines(self.lines, self.n_per_period)
        values = np.asarray(self.values, dtype=complex)
        if values.ndim != 3 or values.shape[0] != lines.size:
            raise FRFError(f"values must have shape (n_lines={lines.size}, n_outputs, n_inputs), "
                           f"got {values.shape}")
        for field, value in (("lines", lines), ("values", values),
                             ("variance", np.asarray(self.variance, dtype=float)),
                             ("input_condition", np.asarray(self.input_condition, dtype=float))):
            object.__setattr__(self, field, readonly(value))
        object.__setattr__(self, "n_periods", tuple(int(m) for m in self.n_periods))
        object.__setattr__(self, "fs_hz", check_fs(self.fs_hz))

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
    fs_hz = check_fs(fs_hz)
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
    lines = check_lines(lines, n_per_period)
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
    min_periods = check_int(min_periods, "min_periods", minimum=2)
    if len(x) != len(y):
        raise FRFError(f"x has {len(x)} experiments, y {len(y)}")
    xps, yps = [], []
    for e, (xe, ye) in enumerate(zip(x, y)):
        xp, yp = split_periods(xe, n_per_period), split_periods(ye, n_per_period)
        if xp.shape[0] != yp.shape[0]:
            raise FRFError(f"experiment {e}: x and y have different lengths")
        keep = steady_range(xp, yp, tol, min_periods, max_periods, f"{name}[{e}]")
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
    s = channels_last(signals, "signals")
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
    return summarise(decoupled.ratio, decoupled.frequencies_hz, band_hz, statistic, "decoupled FRF")
