"""The two controllers of the main job, and which one ships.

Both come from the same pipeline: one on the plant as it is (the paper's), one with the friction
compensation in front of the plant. The decision of the design-gates issue, fixed before the
results: the compensated design ships only if it passes all three gates and beats the other on
the smooth track and in the Monte Carlo's median reduction; otherwise the one without ships.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from sprayboom.identification.identify import Identification
from sprayboom.studies.acceptance import Acceptance
from sprayboom.studies.dose import DoseComparison
from sprayboom.studies.validation import Comparison

#: Variant keys (folder names) and their labels.
VARIANTS = {"without_compensation": "without friction compensation",
            "with_compensation": "with friction compensation"}


@dataclass(frozen=True)
class DesignVariant:
    """One controller: how it was identified, its acceptance, its validation and its design file."""

    key: str
    ident: Identification
    acceptance: Acceptance
    comparisons: tuple[Comparison, ...]
    design_path: Path
    #: the nominal tracks with the design at the betas of gates (a) and (b), when gate (c) raised them
    first_comparisons: tuple[Comparison, ...] = ()
    #: the spray deposit on the nominal tracks, controller off against on: (track, comparison)
    dose: tuple[tuple[str, DoseComparison], ...] = ()
    first_dose: tuple[tuple[str, DoseComparison], ...] = ()

    @property
    def label(self) -> str:
        return VARIANTS[self.key]

    def comparison(self, track: str, variant: str = "nominal") -> Comparison:
        return next(c for c in self.comparisons if c.track == track and c.variant == variant)

    def first_comparison(self, track: str) -> Comparison:
        """The nominal ``track`` with the design of gates (a) and (b) (the shipped one's if gate (c)
        passed at once)."""
        return next((c for c in self.first_comparisons if c.track == track), None) or self.comparison(track)


def choose_shipped(variants: Mapping[str, DesignVariant]) -> tuple[str, str]:
    """The key of the design that ships and the reason in words (module docstring)."""
    plain, comp = variants["without_compensation"], variants["with_compensation"]
    smooth = (comp.comparison("smooth").reduction_mean, plain.comparison("smooth").reduction_mean)
    p50 = (comp.acceptance.monte_carlo.table.quantiles()["p50"], plain.acceptance.monte_carlo.table.quantiles()["p50"])
    reasons = []
    if not comp.acceptance.passed:
        reasons.append("it does not pass gate (c)")
    if not smooth[0] > smooth[1]:
        reasons.append(f"its smooth-track reduction {smooth[0]:.2f} is not above {smooth[1]:.2f}")
    if not p50[0] > p50[1]:
        reasons.append(f"its Monte Carlo median {p50[0]:.2f} is not above {p50[1]:.2f}")
    if reasons:
        return "without_compensation", "the design with friction compensation does not ship: " + "; ".join(reasons)
    return "with_compensation", (f"the design with friction compensation ships: it passes all three gates and "
                                 f"raises the smooth-track reduction from {smooth[1]:.2f} to {smooth[0]:.2f} and the "
                                 f"Monte Carlo median from {p50[1]:.2f} to {p50[0]:.2f}")
