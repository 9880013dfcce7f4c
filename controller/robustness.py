"""Robustness check and beta iteration of Anthonis & Ramon (2003), section 4, eqs. (11)-(13).

For every measured FRF (one per excitation signal) the multiplicative model error is

    Delta_M,i(jw) = FRF_EV,i(jw) / P(jw) - 1                                  (eq. 11)

and the small-gain bound asks ``|Delta_M,i(jw)| < 1/|T(jw)|`` (eq. 13), i.e. the ratio
``r_i = |Delta_M,i| |T| < 1``. The paper tolerates isolated random spikes above the bound
("crossings occur rather randomly and are not located at particular frequencies") but not a
crossing *trend*. This module makes that rule explicit (:class:`SpikeRule`):

* per excitation (each FRF on its own, because the spikes come from the stochastic nonlinear
  contribution of that excitation and are independent between excitations):
  - the general trend must stay below the bound (the paper's words): the running median of
    ``r_i`` over ``trend_window`` (7) adjacent lines must stay below 1 everywhere. A median
    over 7 lines ignores up to 3 spikes among them but follows any model error that spans a
    band, such as a misfitted resonance (the lines are 0.05 Hz apart at the default 20 s
    period, so the window is 0.35 Hz wide, narrower than the boom's resonance peaks);
  - a run of ``min_run`` (3) or more *adjacent* lines (consecutive entries of the frequency
    vector) above the bound is a trend too: a random spike with a per-line probability p gives
    a run of three with probability ~p^3 (1e-5 for p = 2 %);
  - optionally (``max_share``, off by default) more than a fraction of all valid lines above
    the bound counts as a trend even if scattered; the trend rule already caps the local share
    below one half, so the default leaves a global cap out rather than choose an arbitrary one;
* pooled over excitations: a line above the bound for ``min_coincident`` (3) or more of the
  excitations at once is not random (the paper's own argument); with 4 excitations and p = 2 %
  per line that happens by chance with probability ~3e-5 per line.

Verdicts: ``"crossed"`` if any rule fires; otherwise ``"far_below"`` if the trend of every
``r_i`` stays below ``far_margin`` (0.5) (the design is conservative), else ``"robust"``.

That rule counts crossings of a single excitation (runs, one excitation's trend), which the
paper discards as "more due to the excitation signal than due to the system". It stays available
as the named conservative option ``SpikeRule()``. The default, :class:`PaperRule`, follows the
paper's own argument (the maintainers' decision of 2026-12-15, DESIGN.md):

* (A) the general trend: the running median over ``trend_window`` (7) lines of the per-line
  median over the excitations of ``|Delta_M,i| |T|`` stays below 1 over the excited band;
* (B) no particular frequency: no line where at least ``min_coincident`` (3) of the
  excitations cross the bound within +-``coincident_width`` (1) line.

Runs and single-excitation trends are computed and reported (:class:`ExcitationStats`, and the
conservative verdict beside the default) but do not gate under the paper's rule.

The beta iteration that uses this check is :mod:`sprayboom.controller.beta_iteration`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.controller.mixed_sensitivity import ChannelSynthesis
from sprayboom.identification.frf import running_median

__all__ = [
    "PaperRule",
    "SpikeRule",
    "ExcitationStats",
    "RobustnessCheck",
    "multiplicative_error",
    "longest_run",
    "check_ratios",
    "robustness_check",
]

CROSSED, ROBUST, FAR_BELOW, FAILED = "crossed", "robust", "far_below", "synthesis_failed"


@dataclass(frozen=True)
class SpikeRule:
    """When crossings of the robustness bound count (see the module docstring for reasons).

    Attributes
    ----------
    min_run : int
        A run of at least this many adjacent lines above the bound, in one excitation, is a
        crossing trend.
    max_share : float | None
        More than this fraction of one excitation's valid lines above the bound is a trend;
        None (default) disables the rule.
    trend_window : int | None
        Lines of the running median that is the trend of ``|Delta| |T|`` (odd); the trend above
        1 anywhere is a crossing. None disables the rule.
    min_coincident : int | None
        A line above the bound for at least this many excitations at once is a trend; None
        disables the rule (it cannot fire with fewer excitations than this).
    far_margin : float
        The trend (or, without a trend rule, ``|Delta| |T|`` itself) below this on all lines of
        all excitations means "far below".
    """

    min_run: int = 3
    max_share: float | None = None
    min_coincident: int | None = 3
    far_margin: float = 0.5
    trend_window: int | None = 7

    def __post_init__(self) -> None:
        if self.min_run < 1:
            raise ValueError(f"min_run must be >= 1, got {self.min_run}")
        if self.max_share is not None and not 0.0 <= self.max_share < 1.0:
            raise ValueError(f"max_share must lie in [0, 1) or be None, got {self.max_share}")
        if self.trend_window is not None and (self.trend_window < 3 or self.trend_window % 2 == 0):
            raise ValueError(f"trend_window must be an odd number >= 3 or None, got {self.trend_window}")
        if self.min_coincident is not None and self.min_coincident < 2:
            raise ValueError(f"min_coincident must be >= 2 or None, got {self.min_coincident}")
        if not 0.0 < self.far_margin <= 1.0:
            raise ValueError(f"far_margin must lie in (0, 1], got {self.far_margin}")


@dataclass(frozen=True)
class PaperRule:
    """The paper's rule (module docstring): a trend of the per-line median over the excitations,
    and coincident crossings; single-excitation crossings do not count.

    Attributes
    ----------
    trend_window : int
        Lines of the running median of the per-line median (odd).
    min_coincident : int
        Excitations that must cross within +-``coincident_width`` lines of a line for it to count.
    coincident_width : int
        Lines either side within which crossings of different excitations coincide.
    far_margin : float
        The trend below this everywhere means "far below".
    """

    trend_window: int = 7
    min_coincident: int = 3
    coincident_width: int = 1
    far_margin: float = 0.5

    def __post_init__(self) -> None:
        if self.trend_window < 3 or self.trend_window % 2 == 0:
            raise ValueError(f"trend_window must be an odd number >= 3, got {self.trend_window}")
        if self.min_coincident < 2:
            raise ValueError(f"min_coincident must be >= 2, got {self.min_coincident}")
        if self.coincident_width < 0:
            raise ValueError(f"coincident_width must be >= 0, got {self.coincident_width}")
        if not 0.0 < self.far_margin <= 1.0:
            raise ValueError(f"far_margin must lie in (0, 1], got {self.far_margin}")


@dataclass(frozen=True)
class ExcitationStats:
    """Crossing statistics of one excitation.

    ``n_lines`` counts valid (finite) lines, ``share = n_cross / n_lines``, ``longest_run`` the
    longest run of adjacent crossing lines, ``max_ratio = max |Delta| |T|``.
    """

    name: str
    n_lines: int
    n_cross: int
    share: float
    longest_run: int
    max_ratio: float
    run_rule: bool
    share_rule: bool
    max_trend: float = 0.0
    trend_rule: bool = False


@dataclass(frozen=True, eq=False)
class RobustnessCheck:
    """Result of :func:`robustness_check`.

    Attributes
    ----------
    f_hz : np.ndarray
        Frequency lines [Hz].
    delta : dict[str, np.ndarray]
        Complex ``Delta_M,i`` per excitation.
    bound : np.ndarray
        ``1/|T|`` on the lines [-].
    ratio : dict[str, np.ndarray]
        ``|Delta_M,i| |T|`` per excitation (NaN on invalid lines).
    crossing : dict[str, np.ndarray]
        Boolean masks of lines above the bound.
    counted : dict[str, np.ndarray]
        Boolean masks of the crossing lines that a rule counts (part of a run, coincident,
        under a crossing trend, or all of them under the share rule); the rest are tolerated spikes.
    stats : tuple[ExcitationStats, ...]
    coincident_lines : np.ndarray
        Indices of lines above the bound for at least ``rule.min_coincident`` excitations.
    max_ratio : float
        Largest ratio over all lines and excitations.
    verdict : str
        ``"crossed"``, ``"robust"`` or ``"far_below"`` by the gating ``rule``.
    rule : PaperRule or SpikeRule
        The rule that gates.
    median_trend : np.ndarray
        The paper's trend: running median over lines of the per-line median over excitations of
        ``|Delta_M,i| |T|`` (NaN where no excitation has data).
    paper_verdict, conservative_verdict : str
        What the paper's rule and the conservative SpikeRule say (one of them is ``verdict``).
    """

    f_hz: np.ndarray
    delta: dict[str, np.ndarray]
    bound: np.ndarray
    ratio: dict[str, np.ndarray]
    crossing: dict[str, np.ndarray]
    counted: dict[str, np.ndarray]
    stats: tuple[ExcitationStats, ...]
    coincident_lines: np.ndarray
    max_ratio: float
    verdict: str
    rule: PaperRule | SpikeRule
    median_trend: np.ndarray | None = None
    paper_verdict: str = ""
    conservative_verdict: str = ""

    @property
    def crossed(self) -> bool:
        return self.verdict == CROSSED

    @property
    def n_cross(self) -> int:
        """Crossing lines summed over excitations."""
        return int(sum(s.n_cross for s in self.stats))

    @property
    def longest_run(self) -> int:
        return int(max((s.longest_run for s in self.stats), default=0))

    @property
    def max_share(self) -> float:
        return float(max((s.share for s in self.stats), default=0.0))

    @property
    def max_trend(self) -> float:
        """Largest running-median ratio of a single excitation (reported; the conservative rule's)."""
        return float(max((s.max_trend for s in self.stats), default=0.0))

    @property
    def max_median_trend(self) -> float:
        """Largest value of the paper's trend (gate (A))."""
        if self.median_trend is None or not np.any(np.isfinite(self.median_trend)):
            return 0.0
        return float(np.nanmax(self.median_trend))


def _as_named(frfs: Mapping[str, Any] | Sequence[Any]) -> dict[str, np.ndarray]:
    if isinstance(frfs, Mapping):
        items = list(frfs.items())
    else:
        items = [(f"excitation {i + 1}", v) for i, v in enumerate(frfs)]
    if not items:
        raise ValueError("need at least one FRF")
    return {str(k): np.asarray(v, dtype=complex).reshape(-1) for k, v in items}


def multiplicative_error(frf: np.ndarray, P_jw: np.ndarray) -> np.ndarray:
    """``Delta_M = FRF / P - 1`` (paper eq. 11); NaN where P is zero or the FRF is not finite."""
    frf = np.asarray(frf, dtype=complex)
    P_jw = np.asarray(P_jw, dtype=complex)
    out = np.full(np.broadcast(frf, P_jw).shape, np.nan + 0j)
    ok = np.isfinite(frf) & np.isfinite(P_jw) & (np.abs(P_jw) > 0)
    out[ok] = frf[ok] / P_jw[ok] - 1.0
    return out


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    d = np.diff(m)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return int(np.max(ends - starts)) if starts.size else 0


def _run_mask(mask: np.ndarray, min_run: int) -> np.ndarray:
    """Lines belonging to a run of at least ``min_run`` True values."""
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros_like(mask)
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    for s, e in zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]):
        if e - s >= min_run:
            out[s:e] = True
    return out


@dataclass(frozen=True, eq=False)
class RuleOutcome:
    """What the spike rule says of a set of ratios (see :func:`check_ratios`).

    ``stats`` per excitation, ``coincident`` the indices of lines crossed by at least
    ``rule.min_coincident`` excitations, ``max_ratio`` the largest ratio, ``verdict``, and per
    excitation the masks of the lines above the bound (``crossing``) and of those a rule counts
    (``counted``).
    """

    stats: tuple[ExcitationStats, ...]
    coincident: np.ndarray
    max_ratio: float
    verdict: str
    crossing: dict[str, np.ndarray]
    counted: dict[str, np.ndarray]
    trend: np.ndarray | None = None  # the paper's rule: its median trend


def check_ratios(ratio: Mapping[str, np.ndarray], rule: SpikeRule = SpikeRule()) -> RuleOutcome:
    """Apply the spike rule to ratios ``|Delta_i| |T|`` on common lines (NaN = invalid line)."""
    stats = []
    crossing: dict[str, np.ndarray] = {}
    trends: dict[str, np.ndarray] = {}
    max_ratio = 0.0
    for name, r in ratio.items():
        r = np.asarray(r, dtype=float)
        valid = np.isfinite(r)
        cross = valid & (np.where(valid, r, 0.0) >= 1.0)
        crossing[name] = cross
        n = int(valid.sum())
        nc = int(cross.sum())
        share = nc / n if n else 0.0
        run = longest_run(cross)
        mr = float(np.max(r[valid])) if n else 0.0
        max_ratio = max(max_ratio, mr)
        trend = running_median(r, rule.trend_window) if rule.trend_window else r
        trends[name] = trend
        mt = float(np.nanmax(trend)) if n else 0.0
        stats.append(ExcitationStats(name=name, n_lines=n, n_cross=nc, share=share,
                                     longest_run=run, max_ratio=mr,
                                     run_rule=run >= rule.min_run,
                                     share_rule=rule.max_share is not None and share > rule.max_share,
                                     max_trend=mt,
                                     trend_rule=rule.trend_window is not None and mt >= 1.0))
    if rule.min_coincident is not None and crossing:
        counts = np.sum(np.vstack(list(crossing.values())), axis=0)
        coincident = np.nonzero(counts >= rule.min_coincident)[0]
    else:
        coincident = np.zeros(0, dtype=int)
    if any(s.run_rule or s.share_rule or s.trend_rule for s in stats) or coincident.size:
        verdict = CROSSED
    elif max(s.max_trend for s in stats) < rule.far_margin:
        verdict = FAR_BELOW
    else:
        verdict = ROBUST
    counted = {}
    for st in stats:
        cross = crossing[st.name]
        mask = _run_mask(cross, rule.min_run)
        mask[coincident] |= cross[coincident]
        if rule.trend_window is not None:
            mask |= cross & (np.nan_to_num(trends[st.name], nan=0.0) >= 1.0)
        counted[st.name] = cross.copy() if st.share_rule else mask
    return RuleOutcome(tuple(stats), coincident, max_ratio, verdict, crossing, counted)


def median_trend(ratio: Mapping[str, np.ndarray], window: int) -> np.ndarray:
    """The paper's trend: the running median over ``window`` lines of the per-line median over
    the excitations (masked lines, NaN, left out of both)."""
    stack = np.vstack([np.asarray(r, dtype=float) for r in ratio.values()])
    per_line = np.full(stack.shape[1], np.nan)
    valid = np.any(np.isfinite(stack), axis=0)
    per_line[valid] = np.nanmedian(stack[:, valid], axis=0)
    return running_median(per_line, window)


def _widened(mask: np.ndarray, width: int) -> np.ndarray:
    """``mask`` with every True spread to ``width`` lines either side."""
    return np.convolve(mask.astype(int), np.ones(2 * width + 1, dtype=int), mode="same") > 0


def check_paper(ratio: Mapping[str, np.ndarray], rule: PaperRule = PaperRule(),
                reported: RuleOutcome | None = None) -> RuleOutcome:
    """The paper's rule on ratios ``|Delta_i| |T|`` (NaN = masked line); ``stats`` are those of
    the conservative rule (reported, not gating; ``reported``: its outcome with the default
    SpikeRule, if already computed); ``counted`` marks the crossings under a trend above 1 or at
    a coincident line."""
    if reported is None:
        reported = check_ratios(ratio, SpikeRule())
    trend = median_trend(ratio, rule.trend_window)
    crossing = reported.crossing
    w = rule.coincident_width
    counts = np.sum(np.vstack([_widened(c, w) for c in crossing.values()]), axis=0)
    coincident = np.nonzero(counts >= rule.min_coincident)[0]
    finite = trend[np.isfinite(trend)]
    max_trend = float(finite.max()) if finite.size else 0.0
    if max_trend >= 1.0 or coincident.size:
        verdict = CROSSED
    elif max_trend < rule.far_margin:
        verdict = FAR_BELOW
    else:
        verdict = ROBUST
    under_trend = np.nan_to_num(trend, nan=0.0) >= 1.0
    coincident_mask = np.zeros(trend.shape, dtype=bool)
    coincident_mask[coincident] = True
    spread = _widened(coincident_mask, w)
    counted = {name: c & (under_trend | spread) for name, c in crossing.items()}
    return RuleOutcome(reported.stats, coincident, reported.max_ratio, verdict, crossing, counted, trend)


def robustness_check(synthesis: ChannelSynthesis, f_hz: np.ndarray,
                     frfs: Mapping[str, Any] | Sequence[Any],
                     rule: PaperRule | SpikeRule = PaperRule()) -> RobustnessCheck:
    """Check ``|Delta_M,i(jw)| < 1/|T(jw)|`` for every excitation (paper eq. 13).

    Parameters
    ----------
    synthesis : ChannelSynthesis
        Provides the model P and the complementary sensitivity T.
    f_hz : np.ndarray
        Frequency lines of the FRFs [Hz], increasing; "adjacent" lines are consecutive
        entries.
    frfs : mapping name -> complex array, or sequence of complex arrays
        FRF_EV,i on ``f_hz`` [m/s^2 per m]; NaN marks a line without data.
    rule : PaperRule (default: the paper's argument) or SpikeRule (the conservative option)
    """
    f = np.asarray(f_hz, dtype=float).reshape(-1)
    named = _as_named(frfs)
    for k, v in named.items():
        if v.shape != f.shape:
            raise ValueError(f"FRF {k!r} has {v.size} lines, f_hz has {f.size}")
    Pjw = np.asarray(synthesis.P(2j * np.pi * f), dtype=complex).reshape(-1)
    Tm = np.abs(synthesis.T(f))
    bound = np.where(Tm > 0, 1.0 / np.where(Tm > 0, Tm, 1.0), np.inf)
    delta = {k: multiplicative_error(v, Pjw) for k, v in named.items()}
    ratio = {k: np.abs(d) * Tm for k, d in delta.items()}
    conservative = check_ratios(ratio, rule if isinstance(rule, SpikeRule) else SpikeRule())
    paper = check_paper(ratio, rule if isinstance(rule, PaperRule) else PaperRule(),
                        reported=conservative if isinstance(rule, PaperRule) else None)
    outcome = paper if isinstance(rule, PaperRule) else conservative
    return RobustnessCheck(f_hz=f, delta=delta, bound=bound, ratio=ratio, crossing=outcome.crossing,
                           counted=outcome.counted, stats=outcome.stats, coincident_lines=outcome.coincident,
                           max_ratio=outcome.max_ratio, verdict=outcome.verdict, rule=rule,
                           median_trend=paper.trend, paper_verdict=paper.verdict,
                           conservative_verdict=conservative.verdict)
