"""The stability criterion and its calibration in words and tables, for every report that judges runs."""

from __future__ import annotations

from typing import Sequence

from sprayboom.common.tables import markdown_table
from sprayboom.studies.calibration import ControlResult
from sprayboom.studies.stability import RULE, StabilityRule


def judged_on_text(duration_s: float, rule: StabilityRule = RULE) -> str:
    """What a run of ``duration_s`` [s] is judged on, in one sentence."""
    windows = rule.windows(duration_s)
    tested = ("all four tests" if rule.tests_growth(duration_s) else
              f"(a), (b) and (d) only (the growth test needs {2 * rule.growth_windows} windows, runs of "
              f"{rule.growth_run_s:g} s)")
    return f"A {duration_s:g} s run has {windows} window{'s' if windows != 1 else ''} and is judged on {tested}."


def criterion_text(duration_s: float | None = None, rule: StabilityRule = RULE) -> str:
    """The criterion in one paragraph; with ``duration_s``, what a run of that length is judged on."""
    return (f"Stability (sprayboom.studies.stability, the decision of 2026-12-21): the controller-on run beside the "
            f"controller-off run of the same sample, in consecutive {rule.window_s:g} s windows after "
            f"{rule.settle_s:g} s of settling, each tip's RMS about the window's mean. Unstable if (a) a signal is "
            f"not finite, a tip goes beyond {rule.tip_limit_m:g} m or a rod enters its end-stop zone; (b) in some "
            f"window a tip's RMS on exceeds {rule.harm_factor:g} x its RMS off + {rule.harm_offset_m * 1e3:g} mm; "
            f"(c) a tip's on/off RMS ratio, median of the last {rule.growth_windows} windows, exceeds "
            f"{rule.growth_limit:g} x that of the first {rule.growth_windows} while its last RMS exceeds "
            f"{rule.growth_min_rms_m * 1e3:g} mm; (d) u at its clamp over {100 * rule.clamp_share:g} % of the judged "
            f"time or {rule.clamp_episode_s:g} s at a stretch. Rods and u are not growth-tested (a stuck rod that "
            f"slips is friction). A run stops as soon as (a), (b) or (d) holds; its figures are then over the "
            f"seconds it ran." + ("" if duration_s is None else " " + judged_on_text(duration_s, rule)))


def calibration_table(controls: Sequence[ControlResult]) -> str:
    """Markdown: each calibration control, what was expected, what the criterion said."""
    rows = []
    for c in controls:
        flagged = [str(sample) for sample in c.flagged_samples]
        rows.append((c.kind, c.name + (f" ({c.note})" if c.note else ""), c.expected,
                     f"{c.flagged} of {c.samples}" + (f": {', '.join(flagged[:12])}{' ...' if len(flagged) > 12 else ''}"
                                                      if flagged else ""),
                     "as expected" if c.passed else "FAILED"))
    return markdown_table(("control", "design", "expected", "flagged unstable", "outcome"), rows)


def calibration_lines(controls: Sequence[ControlResult]) -> list[str]:
    """The calibration section of a report: the table and, for a control that failed, its runs."""
    if not controls:
        return ["The criterion's calibration controls did not run (MonteCarloSettings.calibrate is off).", ""]
    lines = ["The stability criterion's calibration (negative controls must be stable, positive ones flagged; "
             "fixed with the criterion, run at the Monte Carlo's seed over its samples):", "",
             calibration_table(controls), ""]
    for c in controls:
        if not c.passed:
            lines += [f"Control \"{c.name}\" failed; its runs:", ""]
            lines += [f"- sample {r['sample']} ({r['track']}): " + ("stable" if r["stable"] and not r["error"] else
                      (r["error"] or r["stability_reason"])) + f", judged {r['judged_s']:g} s" for r in c.rows]
            lines.append("")
    return lines
