"""Gate (b) of the design acceptance: margins, on the model and on the measurements.

The maintainers' decision of 2026-12-15 (DESIGN.md), fixed before any result was seen:

* a modulus margin ``min |1 + L|`` of at least 0.5 (``|S| <= 2``), on the model loop
  ``L = k P`` and on each measured loop ``L_i = k FRF_EV,i``, the measured FRF smoothed by the
  7-line running median over the lines its excitation drives (one line's spike is the
  excitation's, as in the robustness check). The median runs over the measured FRF relative to
  the model, ``FRF_EV,i / P`` (its real and imaginary parts), and the result is multiplied back
  by P: a median of the FRF itself would flatten the arms' resonances, which are two lines wide
  (3 % damping at 1.5 Hz on 0.05 Hz lines), and so judge a loop that was never measured;
* ``|T| <= 0.5`` from the highest excited frequency up to the controller's Nyquist frequency:
  nothing is measured there, so a 200 % model error is assumed (``|Delta| |T| < 1`` with
  ``|Delta| = 2``).

Gate (a) is the paper's robustness check (:mod:`sprayboom.controller.robustness`); gate (c), the nonlinear
Monte Carlo, runs on the campaign engine (:mod:`sprayboom.studies.acceptance`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from sprayboom.controller.linear_systems import freq
from sprayboom.controller.mixed_sensitivity import ChannelSynthesis
from sprayboom.identification.frf import running_median


@dataclass(frozen=True)
class MarginRule:
    """Gate (b)'s numbers (module docstring)."""

    min_modulus: float = 0.5
    smoothing_lines: int = 7
    max_T_unmeasured: float = 0.5


@dataclass(frozen=True, eq=False)
class MarginCheck:
    """Gate (b) of one synthesis.

    ``model_modulus``: min |1 + L| of the model loop; ``measured_modulus``: the same per measured
    FRF (smoothed); ``T_unmeasured``: max |T| of the model loop from ``f_measured_hz`` to
    ``f_top_hz``; ``passed`` and, if not, ``reason``.
    """

    passed: bool
    model_modulus: float
    measured_modulus: Mapping[str, float]
    T_unmeasured: float
    f_measured_hz: float
    f_top_hz: float
    reason: str = ""
    rule: MarginRule = field(default_factory=MarginRule)

    @property
    def worst_measured_modulus(self) -> float:
        return float(min(self.measured_modulus.values(), default=np.inf))


def smoothed(values: np.ndarray, model: np.ndarray, window: int) -> np.ndarray:
    """The measured ``values`` smoothed relative to ``model``: the running median of the real and
    of the imaginary part of ``values / model`` over the valid (finite) lines, times ``model``."""
    ratio = np.asarray(values, dtype=complex) / np.asarray(model, dtype=complex)
    return (running_median(ratio.real, window) + 1j * running_median(ratio.imag, window)) * model


def margin_check(synthesis: ChannelSynthesis, f_hz: np.ndarray, frfs: Mapping[str, Any], f_measured_hz: float,
                 f_top_hz: float, rule: MarginRule = MarginRule()) -> MarginCheck:
    """Gate (b) for the loop of ``synthesis`` (its K on its P, which for the boom includes the
    washout) against the measured FRFs (on ``f_hz``, NaN on masked lines, times the same washout).

    Parameters
    ----------
    synthesis : the channel's synthesis
    f_hz : frequencies of the measured lines [Hz]
    frfs : FRF_EV per excitation on ``f_hz`` (NaN: a line the excitation hardly drives)
    f_measured_hz : the highest excited frequency [Hz]
    f_top_hz : upper end of the unmeasured range [Hz] (the controller's Nyquist frequency)
    rule : the gate's numbers
    """
    f = np.asarray(f_hz, dtype=float)
    model_modulus = float(synthesis.margins.modulus_margin)
    k = freq(synthesis.K, 2 * np.pi * f)
    model = np.asarray(synthesis.P(2j * np.pi * f), dtype=complex).reshape(-1)
    measured = {}
    for name, frf in frfs.items():
        loop = k * smoothed(np.asarray(frf, dtype=complex), model, rule.smoothing_lines)
        distance = np.abs(1.0 + loop)
        measured[name] = float(np.nanmin(distance)) if np.any(np.isfinite(distance)) else np.inf
    high = np.geomspace(f_measured_hz, f_top_hz, 2000)
    T_high = float(np.max(np.abs(synthesis.T(high))))
    reasons = []
    if model_modulus < rule.min_modulus:
        reasons.append(f"model modulus margin {model_modulus:.3f} < {rule.min_modulus}")
    worst = min(measured, key=measured.get) if measured else None
    if worst is not None and measured[worst] < rule.min_modulus:
        reasons.append(f"measured modulus margin {measured[worst]:.3f} < {rule.min_modulus} ({worst})")
    if T_high > rule.max_T_unmeasured:
        reasons.append(f"|T| = {T_high:.3f} > {rule.max_T_unmeasured} above {f_measured_hz:g} Hz (unmeasured)")
    return MarginCheck(not reasons, model_modulus, measured, T_high, float(f_measured_hz), float(f_top_hz),
                       "; ".join(reasons), rule)
