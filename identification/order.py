"""The order of a channel's model: every order fitted, tabulated, and the one of smallest minimum
description length (MDL) chosen among the stable fits whose poles describe the excited band.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from sprayboom.identification.fit import check_fit_arguments, fit_rational
from sprayboom.identification.rational import FitError, RationalFit, damping

def mdl(fit: RationalFit) -> float:
    """Minimum description length of a fit: ``V (1 + n_par ln(2F) / (2F))``, V the weighted cost
    it minimised, F its number of lines (2F real equations). This is the MDL criterion of
    Pintelon & Schoukens (System Identification: A Frequency Domain Approach, 2012, section
    11.3): with weights of about 1/std(sigma_k), V is chi-square like, and each parameter has to
    lower it by more than ln(2F)/(2F) of itself to be worth keeping."""
    two_f = 2.0 * fit.n_lines
    return float(fit.weighted_cost * (1.0 + fit.n_parameters * np.log(two_f) / two_f))


def degenerate_poles(fit: RationalFit, band_hz: tuple[float, float]) -> np.ndarray:
    """Poles [rad/s] that do not describe the plant in the excited ``band_hz`` [Hz]: beyond 10 times
    its top or below 0.1 times its bottom (an order the data cannot support puts its extra poles
    there, or as a pair at about 0 Hz)."""
    f = np.abs(fit.poles) / (2.0 * np.pi)
    return fit.poles[(f > 10.0 * band_hz[1]) | (f < 0.1 * band_hz[0])]


@dataclass(frozen=True, eq=False)
class OrderRow:
    """One row of :func:`order_table`: the full :class:`RationalFit` of that order (possibly
    unstable); its figures are the fit's own, judged against the excited band ``band_hz``."""

    fit: RationalFit
    band_hz: tuple[float, float] = (0.0, np.inf)

    @property
    def weighted_cost(self) -> float:
        return self.fit.weighted_cost

    @property
    def mdl(self) -> float:
        return mdl(self.fit)

    @property
    def degenerate(self) -> bool:
        return degenerate_poles(self.fit, self.band_hz).size > 0

    @property
    def order(self) -> int:
        return self.fit.order

    @property
    def n_parameters(self) -> int:
        return self.fit.n_parameters

    @property
    def fit_error(self) -> float:
        return self.fit.fit_error

    @property
    def max_error(self) -> float:
        return self.fit.max_error

    @property
    def stable(self) -> bool:
        return self.fit.stable

    @property
    def condition(self) -> float:
        return self.fit.condition


def order_table(
    f_hz: Sequence[float] | np.ndarray,
    sigma: Sequence[complex] | np.ndarray,
    orders: Iterable[int] = range(2, 9),
    excited_band_hz: tuple[float, float] | None = None,
    **fit_kwargs,
) -> list[OrderRow]:
    """Fit every order in ``orders`` and tabulate the result (for order selection).

    Parameters
    ----------
    f_hz, sigma
        As for :func:`fit_rational` (frequencies in Hz).
    orders : iterable of int
        Orders to try, each >= 2.
    excited_band_hz : (float, float), optional
        The band the excitation covered [Hz], for :func:`degenerate_poles` (default: the lines').
    **fit_kwargs
        Passed to :func:`fit_rational`; ``require_stable`` is forced to False so that unstable
        orders appear in the table (column ``stable``) instead of aborting it.

    Returns
    -------
    list of OrderRow
        One row per order, in the given order.
    """
    orders = list(orders)
    if not orders:
        raise FitError("orders is empty")
    for o in orders:  # validate everything before the (slower) fits
        check_fit_arguments(f_hz, sigma, o, fit_kwargs.get("weights"), fit_kwargs.get("band_hz"))
    fit_kwargs = {**fit_kwargs, "require_stable": False}
    f = np.asarray(f_hz, dtype=float)
    band = excited_band_hz or (float(f.min()), float(f.max()))
    return [OrderRow(fit_rational(f_hz, sigma, o, **fit_kwargs), band) for o in orders]


def choose_order(rows: Sequence[OrderRow], min_damping: float = 0.0) -> OrderRow:
    """The row with the smallest :func:`mdl` among the stable, non-degenerate fits whose poles are
    all damped at least ``min_damping``; FitError naming the orders if there is none."""
    def usable(r: OrderRow) -> bool:
        return r.stable and not r.degenerate and bool(np.all(damping(r.fit.poles) >= min_damping))

    candidates = [r for r in rows if usable(r)]
    if not candidates:
        raise FitError(f"no usable fit among orders {[r.order for r in rows]}: each is unstable, degenerate "
                       f"(poles outside 0.1x-10x the excited band) or has poles damped less than {min_damping}")
    return min(candidates, key=lambda r: r.mdl)
