"""The identified model of a channel: a continuous-time rational transfer function fitted to an FRF
(Anthonis & Ramon 2003, section 3, eq. 2), its figures of fit, and the errors of fitting.

Structure (the paper's): ``P(s) = B(s) / A(s)`` with equal numerator and denominator degree
``n``, ``b_1 = b_0 = 0`` (set-point positions to accelerations) and ``A`` monic; how it is fitted
is :mod:`sprayboom.identification.fit`, how its order is chosen :mod:`sprayboom.identification.order`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sprayboom.common.errors import IdentificationError

if TYPE_CHECKING:
    import control

TRANSLATION_ORDER = 5
"""Model order the paper chose for the translational (common-mode) channel sigma_t."""
ROTATION_ORDER = 4
"""Model order the paper chose for the rotational (differential-mode) channel sigma_r."""

class FitError(IdentificationError, ValueError):
    """A fit cannot be made: bad data or arguments (the message names the argument), or the
    nonlinear least squares diverged."""


class UnstableFitError(FitError):
    """The fitted model has poles with non-negative real part.

    Attributes
    ----------
    order : int
        Model order ``n``.
    poles : numpy.ndarray
        The unstable poles [rad/s] (complex).
    fit : RationalFit
        The full (unstable) fit, for inspection.
    """

    def __init__(self, fit: "RationalFit", message: str) -> None:
        super().__init__(message)
        self.fit = fit
        self.order = fit.order
        self.poles = fit.unstable_poles


@dataclass(frozen=True, eq=False)
class RationalFit:
    """Result of :func:`sprayboom.identification.fit.fit_rational`:
    ``P(s) = polyval(numerator, s) / polyval(denominator, s)``.

    Attributes
    ----------
    order : int
        Degree ``n`` of numerator and denominator.
    numerator : numpy.ndarray
        ``[b_n, ..., b_2, 0, 0]``, length ``n + 1``, highest power of ``s`` [rad/s] first; the
        last two entries are exactly zero.
    denominator : numpy.ndarray
        ``[1, a_{n-1}, ..., a_0]``, length ``n + 1``, highest power first, monic.
    poles : numpy.ndarray
        Roots of the denominator [rad/s], complex.
    zeros : numpy.ndarray
        Roots of the numerator [rad/s], complex, including the double zero at ``s = 0``.
    fit_error : float
        Unweighted relative error ``sqrt(sum |sigma - P|^2 / sum |sigma|^2)`` over the fitted lines.
    max_error : float
        ``max_k |sigma_k - P_k| / |sigma_k|`` (worst relative error on a single line).
    line_error : numpy.ndarray
        ``|sigma_k - P_k| / |sigma_k|`` per fitted line.
    stable : bool
        True when all poles have ``Re < 0``.
    condition : float
        2-norm condition number of the final weighted residual Jacobian with respect to the
        frequency-scaled parameters (``2N x (2n - 1)``).
    levy_condition : float
        Condition number of the first (plain Levy) frequency-scaled least-squares matrix.
    band_hz : tuple[float, float]
        Lowest and highest fitted line [Hz].
    n_lines : int
        Number of fitted lines ``N``.
    n_parameters : int
        Number of free real parameters, ``2n - 1``.
    scale_rad_s : float
        Frequency scale ``w_n`` [rad/s] used internally (``s = w_n p``).
    numerator_scaled, denominator_scaled : numpy.ndarray
        The same model in the scaled variable ``p = s / w_n`` (denominator monic), better
        conditioned for evaluation; :meth:`response` uses these.
    weighted_cost : float
        Final value of ``sum |w_k (sigma_k - P_k)|^2`` (the minimised cost, weights included).
    sk_iterations : int
        Sanathanan-Koerner iterations done after the Levy start.
    lm_iterations : int
        Jacobian evaluations (outer iterations) of the final nonlinear least-squares run.
    lm_nfev : int
        Residual evaluations of that run.
    converged : bool
        Whether the nonlinear least-squares run met its tolerance (not stopped by ``max_nfev``).
    stabilised : bool
        True when the returned model comes from the stability-constrained restart.
    notes : tuple[str, ...]
        Human-readable remarks (stabilisation attempts and their outcome).
    """

    order: int
    numerator: np.ndarray
    denominator: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    fit_error: float
    max_error: float
    line_error: np.ndarray
    stable: bool
    condition: float
    levy_condition: float
    band_hz: tuple[float, float]
    n_lines: int
    n_parameters: int
    scale_rad_s: float
    numerator_scaled: np.ndarray
    denominator_scaled: np.ndarray
    weighted_cost: float
    sk_iterations: int
    lm_iterations: int
    lm_nfev: int
    converged: bool
    stabilised: bool = False
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def unstable_poles(self) -> np.ndarray:
        """Poles [rad/s] with ``Re >= 0``."""
        return self.poles[self.poles.real >= 0.0]

    def response(self, f_hz: float | np.ndarray) -> np.ndarray:
        """Complex frequency response ``P(j 2 pi f)``.

        Parameters
        ----------
        f_hz : float or array_like
            Frequency [Hz].

        Returns
        -------
        numpy.ndarray
            Complex response, same shape as ``f_hz`` (0-d for a scalar).
        """
        f = np.asarray(f_hz, dtype=float)
        p = 2j * np.pi * f / self.scale_rad_s
        return np.polyval(self.numerator_scaled, p) / np.polyval(self.denominator_scaled, p)

    def to_statespace(self, minimal_tol: float | None = None) -> "control.StateSpace":
        """State-space realisation as a python-control ``StateSpace`` (time in s, s in rad/s).

        Built as the controllable canonical form of the frequency-scaled model (better
        conditioned than the raw coefficients, and it carries exactly the fitted poles) and
        then un-scaled: with ``s = w_n p``, ``x' = w_n (A_p x + B_p u)``, ``y = C_p x + D_p u``.
        It has ``order`` states and is minimal whenever numerator and denominator share no
        root, which holds for a generic fit.

        Parameters
        ----------
        minimal_tol : float, optional
            If given, additionally remove (near-)cancelling pole-zero pairs with
            ``control.minreal(..., tol=minimal_tol)``, e.g. after an over-ordered fit on exact data.
        """
        import control  # local: python-control is slow to import and only needed here
        import scipy.signal

        a, b, c, d = scipy.signal.tf2ss(self.numerator_scaled, self.denominator_scaled)
        w = self.scale_rad_s
        sys = control.ss(w * a, w * b, c, d)
        if minimal_tol is not None:
            sys = control.minreal(sys, tol=minimal_tol, verbose=False)
        return sys

    def summary(self) -> str:
        """A few lines of text: order, error, stability and the poles in Hz."""
        lines = [
            f"order {self.order} ({self.n_parameters} parameters, {self.n_lines} lines, "
            f"{self.band_hz[0]:.3g}-{self.band_hz[1]:.3g} Hz)",
            f"fit error {self.fit_error:.3e}, max line error {self.max_error:.3e}, "
            f"cond(J) {self.condition:.3e}, stable: {self.stable}"
            + (" (stabilised)" if self.stabilised else ""),
            "poles: " + ", ".join(format_pole(p) for p in self.poles),
        ]
        lines.extend(self.notes)
        return "\n".join(lines)


def format_pole(p: complex) -> str:
    return f"{p.real:+.4g}{p.imag:+.4g}j rad/s ({abs(p) / (2 * np.pi):.4g} Hz)"


def damping(roots: np.ndarray) -> np.ndarray:
    """-Re(r) / |r| of each root (1 for a root at the origin)."""
    mag = np.abs(roots)
    return np.where(mag > 0, -roots.real / np.where(mag > 0, mag, 1.0), 1.0)


def require_stable_fit(fit: RationalFit) -> RationalFit:
    """``fit`` itself if all its poles have Re < 0; else UnstableFitError naming the poles."""
    if not fit.stable:
        bad = fit.unstable_poles
        msg = (
            f"fitted order-{fit.order} model is unstable: {bad.size} pole(s) with Re >= 0: "
            + ", ".join(format_pole(q) for q in bad)
            + f" (fit error {fit.fit_error:.3e})"
        )
        if fit.notes:
            msg += "; " + "; ".join(fit.notes)
        raise UnstableFitError(fit, msg)
    return fit
