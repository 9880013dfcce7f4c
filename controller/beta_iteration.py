"""The beta iteration of Anthonis & Ramon (2003), section 4: the mixed-sensitivity design at a
weight scale beta, judged by the robustness check of :mod:`sprayboom.controller.robustness` (and
any further gate, such as the margins of :mod:`sprayboom.controller.gates`).

The iteration raises beta while the check says no and lowers it while it says yes, as a
bisection on log(beta); it returns the smallest beta found to pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import RobustnessError, SynthesisError
from sprayboom.common.tables import markdown_table
from sprayboom.controller.mixed_sensitivity import ChannelSynthesis, mixed_sensitivity
from sprayboom.controller.robustness import CROSSED, FAILED, PaperRule, RobustnessCheck, SpikeRule, robustness_check

__all__ = ["BETA_MAX", "IterationRow", "BetaIteration", "fixed_beta", "beta_iteration", "iteration_table_markdown"]


@dataclass(frozen=True)
class IterationRow:
    """One step of the beta iteration (crossing numbers pooled over excitations, see fields).

    ``n_cross`` sum of crossing lines, ``longest_run`` / ``max_share`` maxima over
    excitations, ``n_coincident`` lines crossed by >= min_coincident excitations,
    ``max_ratio`` max |Delta||T|; ``phase`` is "start", "expand" or "bisect".
    """

    iteration: int
    phase: str
    beta: float
    gamma: float
    n_cross: int
    longest_run: int
    max_share: float
    n_coincident: int
    max_ratio: float
    verdict: str
    note: str = ""
    max_trend: float = float("nan")
    median_trend: float = float("nan")  # the paper's trend (gate (A)), largest value
    conservative_verdict: str = ""
    gate_passed: bool | None = None  # the further gate (margins), None if none was asked
    gate_note: str = ""

    @property
    def accepted(self) -> bool:
        return self.verdict not in (CROSSED, FAILED) and self.gate_passed is not False

    @property
    def failed_gate(self) -> str:
        """Which gate turned this design down: "a" (robustness check), "b" (the further gate), ""."""
        if self.verdict in (CROSSED, FAILED):
            return "a"
        return "b" if self.gate_passed is False else ""


@dataclass(frozen=True, eq=False)
class BetaIteration:
    """Result of :func:`beta_iteration`.

    Attributes
    ----------
    synthesis : ChannelSynthesis
        Synthesis at ``beta`` (smallest beta found robust).
    beta : float
    check : RobustnessCheck
        Its robustness check.
    beta_crossing : float | None
        Largest beta found to cross (the lower end of the final bracket); None if the lower
        limit was reached without a crossing.
    rows : tuple[IterationRow, ...]
        Every design evaluated, in order.
    limited_by : str | None
        "beta_min" if even ``beta_min`` did not cross (performance-limited, not
        robustness-limited); "fixed" for :func:`fixed_beta` (no iteration: ``check`` may
        say crossed); None otherwise.
    gate : object or None
        The further gate's outcome for ``synthesis`` (e.g. :class:`sprayboom.controller.gates.MarginCheck`).
    """

    synthesis: ChannelSynthesis
    beta: float
    check: RobustnessCheck
    beta_crossing: float | None
    rows: tuple[IterationRow, ...]
    limited_by: str | None = None
    gate: Any = None

    @property
    def binding(self) -> str:
        """The gate that sets beta: "a" (the paper's check) or "b" (margins), the one that turned
        down the largest beta below it; "beta_min" if nothing did; "fixed" for a fixed beta."""
        if self.limited_by in ("beta_min", "fixed"):
            return self.limited_by
        failing = [r for r in self.rows if self.beta_crossing is not None and r.beta == self.beta_crossing]
        return failing[-1].failed_gate if failing else ""


#: A further acceptance gate on a synthesis: returns an outcome with ``passed`` and ``reason``.
Gate = Callable[[ChannelSynthesis], Any]


def _design_and_check(P: Any, W: Any, f_hz: np.ndarray, frfs: Mapping[str, Any] | Sequence[Any], beta: float,
                      rule: PaperRule | SpikeRule, design_kwargs: Mapping[str, Any], iteration: int, phase: str,
                      gate: Gate | None = None
                      ) -> tuple[IterationRow, ChannelSynthesis | None, RobustnessCheck | None, Any]:
    """Synthesis at ``beta``, its robustness check and the further gate, as one iteration-table row."""
    try:
        design = mixed_sensitivity(P, W, beta, **design_kwargs)
    except SynthesisError as exc:
        return (IterationRow(iteration, phase, beta, np.nan, 0, 0, 0.0, 0, np.nan, FAILED,
                             note=" ".join(str(exc).split())[:200]), None, None, None)
    chk = robustness_check(design, f_hz, frfs, rule)
    outcome = gate(design) if gate is not None else None
    row = IterationRow(iteration, phase, beta, design.gamma, chk.n_cross, chk.longest_run, chk.max_share,
                       int(chk.coincident_lines.size), chk.max_ratio, chk.verdict, max_trend=chk.max_trend,
                       median_trend=chk.max_median_trend, conservative_verdict=chk.conservative_verdict,
                       gate_passed=None if outcome is None else bool(outcome.passed),
                       gate_note="" if outcome is None else outcome.reason)
    return row, design, chk, outcome


def fixed_beta(P: Any, W: Any, f_hz: np.ndarray, frfs: Mapping[str, Any] | Sequence[Any], beta: float, *,
               rule: PaperRule | SpikeRule = PaperRule(), design_kwargs: Mapping[str, Any] | None = None,
               gate: Gate | None = None) -> BetaIteration:
    """The design at a given beta and its robustness check, without iterating.

    For studies of the performance/robustness trade-off: the result says whether the check
    passes (``result.check.verdict``) but is returned either way (``limited_by = "fixed"``).

    Raises
    ------
    SynthesisError
        No verified controller at this beta.
    """
    row, design, chk, outcome = _design_and_check(P, W, f_hz, frfs, float(beta), rule, dict(design_kwargs or {}),
                                                  1, "fixed", gate)
    if design is None or chk is None:
        raise SynthesisError(f"no controller at beta = {beta:g}: {row.note}")
    return BetaIteration(synthesis=design, beta=float(beta), check=chk, beta_crossing=None, rows=(row,),
                         limited_by="fixed", gate=outcome)


#: The largest beta any search goes to (a T weight that small no longer shapes anything).
BETA_MAX = 1e4


def beta_iteration(P: Any, W: Any, f_hz: np.ndarray, frfs: Mapping[str, Any] | Sequence[Any],
                   beta_start: float = 1.0, *, rule: PaperRule | SpikeRule = PaperRule(), gate: Gate | None = None,
                   beta_rtol: float = 0.02, expand: float = 2.0, beta_min: float = 1e-4,
                   beta_max: float = BETA_MAX, max_designs: int = 60,
                   design_kwargs: Mapping[str, Any] | None = None,
                   on_row: Callable[[IterationRow], None] | None = None) -> BetaIteration:
    """Smallest beta whose design passes the robustness check (paper section 4).

    1. Design at ``beta_start`` and check.
    2. Bracket: if it crosses, multiply beta by ``expand`` until a design does not cross
       (RobustnessError beyond ``beta_max``); if not, divide by ``expand`` until one crosses
       (stop at ``beta_min`` and return that design with ``limited_by="beta_min"``).
    3. Bisection on log(beta) until ``beta_hi / beta_lo <= 1 + beta_rtol``.

    A beta whose synthesis fails (SynthesisError) counts as not acceptable, like a crossing.
    The bisection assumes that a larger beta never makes the check worse; that holds when
    the uncertainty is what limits T, and the table shows it if it did not.

    Parameters
    ----------
    P, W : control LTI
        Model and sensitivity weight (see :func:`sprayboom.controller.mixed_sensitivity.mixed_sensitivity`).
    f_hz : np.ndarray
        FRF lines [Hz].
    frfs : mapping or sequence of complex arrays
        FRF_EV,i per excitation on ``f_hz``.
    beta_start : float
        First beta.
    rule : PaperRule (default) or SpikeRule (the conservative option)
    gate : callable, optional
        A further acceptance gate on each synthesis (e.g. the margins of :mod:`sprayboom.controller.gates`);
        a beta is acceptable when the check does not cross and the gate passes.
    beta_rtol : float
        Relative resolution of the result (default 2 %).
    expand : float
        Bracketing factor (> 1).
    beta_min, beta_max : float
        Limits of the search.
    max_designs : int
        Safety limit on the number of syntheses.
    design_kwargs : mapping, optional
        Extra keyword arguments of :func:`mixed_sensitivity`.
    on_row : callable, optional
        Called with each row of the iteration table as soon as its design is judged (progress).
    """
    if not (beta_min > 0 and beta_min <= beta_start <= beta_max):
        raise ValueError(f"need 0 < beta_min <= beta_start <= beta_max, got {beta_min}, "
                         f"{beta_start}, {beta_max}")
    if not expand > 1.0:
        raise ValueError(f"expand must be > 1, got {expand}")
    if not beta_rtol > 0.0:
        raise ValueError(f"beta_rtol must be > 0, got {beta_rtol}")
    kwargs = dict(design_kwargs or {})
    rows: list[IterationRow] = []
    found: dict[float, tuple[ChannelSynthesis, RobustnessCheck, Any]] = {}

    def evaluate(beta: float, phase: str) -> bool:
        """True if the design at beta is acceptable (synthesised, not crossing, the gate passing)."""
        if len(rows) >= max_designs:
            raise RobustnessError(f"beta iteration stopped after {max_designs} designs:\n"
                                  + iteration_table_markdown(rows))
        row, design, chk, outcome = _design_and_check(P, W, f_hz, frfs, beta, rule, kwargs, len(rows) + 1, phase,
                                                      gate)
        rows.append(row)
        if on_row is not None:
            on_row(row)
        if not row.accepted:
            return False
        found[beta] = (design, chk, outcome)
        return True

    beta = float(beta_start)
    ok = evaluate(beta, "start")
    limited_by = None
    if ok:
        hi, lo = beta, None
        while lo is None:
            if hi <= beta_min * (1 + 1e-12):
                limited_by = "beta_min"
                break
            b = max(hi / expand, beta_min)
            if evaluate(b, "expand"):
                hi = b
            else:
                lo = b
    else:
        lo, hi = beta, None
        while hi is None:
            if lo >= beta_max * (1 - 1e-12):
                raise RobustnessError(f"no robust design up to beta_max = {beta_max}:\n"
                                      + iteration_table_markdown(rows))
            b = min(lo * expand, beta_max)
            if evaluate(b, "expand"):
                hi = b
            else:
                lo = b
    if lo is not None:
        while hi / lo > 1.0 + beta_rtol:
            mid = float(np.sqrt(lo * hi))
            if evaluate(mid, "bisect"):
                hi = mid
            else:
                lo = mid
    design, chk, outcome = found[hi]
    return BetaIteration(synthesis=design, beta=hi, check=chk, beta_crossing=lo, rows=tuple(rows),
                         limited_by=limited_by, gate=outcome)


def iteration_table_markdown(rows: Sequence[IterationRow]) -> str:
    """Markdown table of the beta iteration (also the body of a RobustnessError's message)."""
    header = ("#", "phase", "beta", "gamma", "crossing lines", "longest run", "max share", "coincident",
              "median trend (A)", "max single-excitation trend", "max abs(Delta T)", "check (a)", "conservative rule",
              "margins (b)")
    body = [(r.iteration, r.phase, f"{r.beta:.4g}", f"{r.gamma:.4g}", r.n_cross, r.longest_run,
             f"{100 * r.max_share:.1f} %", r.n_coincident, f"{r.median_trend:.3g}", f"{r.max_trend:.3g}",
             f"{r.max_ratio:.3g}", (r.verdict + (f" ({r.note})" if r.note else "")).replace("|", "/"),
             r.conservative_verdict or "-",
             "-" if r.gate_passed is None else ("pass" if r.gate_passed else f"FAIL: {r.gate_note}")) for r in rows]
    return markdown_table(header, body, "rlrrrrrrrrrlll")
