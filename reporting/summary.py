"""The main job's summary: summary.json and summary.md, both design variants side by side."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any, Mapping

from sprayboom.common.tables import markdown_table
from sprayboom.controller.design import DesignSettings
from sprayboom.identification.identify import CHANNELS, IdentificationSettings
from sprayboom.reporting.acceptance import acceptance_document, gates_table, monte_carlo_table, unstable_lines
from sprayboom.reporting.design import design_summary
from sprayboom.reporting.dose import comparison_document, comparison_table as dose_table
from sprayboom.reporting.identification import summary_table
from sprayboom.reporting.stability import calibration_lines, criterion_text, judged_on_text
from sprayboom.reporting.validation import comparison_table
from sprayboom.studies.acceptance import MonteCarloSettings
from sprayboom.studies.design_variant import DesignVariant
from sprayboom.studies.isolation import IsolationBound
from sprayboom.studies.stability import SETTLE_S

PAPER_REDUCTION = 3.0  # "almost 3", the paper's section 5
#: The gate-(c) issue's targets for the shipped design (fixed with its decision): rough-track
#: reduction (75 % of the 4.89 isolation bound), smooth-track reduction, the Monte Carlo's p10
#: (no sample made worse) and p50, the rough-track dose CV with the controller on.
TARGETS = {"rough_reduction": 3.7, "smooth_reduction": 2.0, "monte_carlo_p10": 1.0, "monte_carlo_p50": 2.0,
           "rough_dose_cv_on": 0.03}


def _targets(variant: DesignVariant) -> dict[str, Any]:
    """Each target with the variant's figure and whether it is met."""
    table = variant.acceptance.monte_carlo.table
    q = table.quantiles()
    dose = dict(variant.dose).get("rough")
    figures = {"rough_reduction": variant.comparison("rough").reduction_mean,
               "smooth_reduction": variant.comparison("smooth").reduction_mean,
               "monte_carlo_p10": q["p10"], "monte_carlo_p50": q["p50"],
               "rough_dose_cv_on": None if dose is None else dose.on.cv_longitudinal}
    out: dict[str, Any] = {"monte_carlo_all_stable": table.stable_count == len(table.rows)}
    for name, target in TARGETS.items():
        value = figures[name]
        met = None if value is None else (value <= target if name == "rough_dose_cv_on" else value >= target)
        out[name] = {"value": value, "target": target, "met": met}
    return out


def targets_table(variant: DesignVariant) -> str:
    """Markdown: the issue's targets against the shipped design's figures."""
    t = _targets(variant)
    words = {"rough_reduction": "rough-track reduction at least", "smooth_reduction": "smooth-track reduction at least",
             "monte_carlo_p10": "Monte Carlo p10 at least", "monte_carlo_p50": "Monte Carlo p50 at least",
             "rough_dose_cv_on": "rough-track dose CV, controller on, at most"}
    rows = [(f"{words[name]} {TARGETS[name] * 100:g} %" if name == "rough_dose_cv_on" else
             f"{words[name]} {TARGETS[name]:g}",
             "-" if t[name]["value"] is None else
             (f"{100 * t[name]['value']:.1f} %" if name == "rough_dose_cv_on" else f"{t[name]['value']:.2f}"),
             "-" if t[name]["met"] is None else ("met" if t[name]["met"] else "missed"))
            for name in TARGETS]
    rows.append(("Monte Carlo: every sample stable", "yes" if t["monte_carlo_all_stable"] else "no",
                 "met" if t["monte_carlo_all_stable"] else "missed"))
    return markdown_table(("target (the gate-(c) issue)", "shipped design", ""), rows)


def summary_document(variants: Mapping[str, DesignVariant], shipped: str, reason: str, bound: IsolationBound,
                     identification: IdentificationSettings, design_settings: DesignSettings,
                     monte_carlo: MonteCarloSettings, duration_s: float, wall_s: float) -> dict[str, Any]:
    """The numbers of a main-job run (summary.json)."""
    ident = variants["without_compensation"].ident
    doc: dict[str, Any] = {
        "shipped": shipped, "shipping_decision": reason,
        "identification": {
            name: {"order": ident.channel(name).fit.order, "paper_order": ident.channel(name).paper_order,
                   "fit_error": ident.channel(name).fit.fit_error,
                   "poles_hz": sorted(abs(p) / 6.283185307179586 for p in ident.channel(name).fit.poles),
                   "spread_median": ident.channel(name).spread_median()}
            for name in CHANNELS},
        "decoupling_ratio_median_0.3_5_hz": ident.decoupling_ratio((0.3, 5.0)),
        "isolation_bound": asdict(bound),
        "variants": {},
        "settings": {"identification": asdict(identification), "design": asdict(design_settings),
                     "monte_carlo": asdict(monte_carlo), "duration_s": duration_s},
        "wall_s": wall_s,
    }
    for key, v in variants.items():
        deadband, inverse = v.ident.deadband, v.ident.compensation
        doc["variants"][key] = {
            "design": design_summary(v.acceptance.design), "acceptance": acceptance_document(v.acceptance),
            "deadband_m": None if deadband is None else {"extend": deadband.extend_m, "retract": deadband.retract_m},
            "compensation_m": None if inverse is None else {"extend": inverse.deadband_extend,
                                                            "retract": inverse.deadband_retract},
            "validation": [{"track": c.track, "variant": c.variant, "reduction": list(c.reduction),
                            "reduction_both_tips": c.reduction_mean, "off": asdict(c.off), "on": asdict(c.on),
                            "stability": asdict(c.stability)} for c in v.comparisons],
            "fraction_of_isolation_bound": bound.fraction(v.comparison("rough").reduction_mean),
            "at_gates_a_b": {"betas": list(v.acceptance.steps[0].betas),
                             "binding": {n: v.acceptance.binding_ab(n) for n in CHANNELS},
                             "rough_reduction": v.first_comparison("rough").reduction_mean,
                             "smooth_reduction": v.first_comparison("smooth").reduction_mean,
                             "fraction_of_isolation_bound": bound.fraction(v.first_comparison("rough").reduction_mean),
                             "monte_carlo": v.acceptance.steps[0].table.quantiles()},
            "dose": {track: comparison_document(c) for track, c in v.dose},
            "dose_at_gates_a_b": {track: comparison_document(c) for track, c in v.first_dose},
            "targets": _targets(v)}
    return doc


def headline(variants: Mapping[str, DesignVariant], shipped: str, bound: IsolationBound) -> str:
    """The one-paragraph result: the shipped design's rough-track reduction against the paper's,
    the isolation bound, the Monte Carlo."""
    v = variants[shipped]
    rough = v.comparison("rough")
    q = v.acceptance.monte_carlo.table.quantiles()
    table = v.acceptance.monte_carlo.table
    met = "reached" if rough.reduction_mean >= PAPER_REDUCTION else "not reached"
    return (f"Shipped: the design {v.label}. Tip RMS reduction on the rough track at "
            f"{rough.off.speed_m_s * 3.6:.0f} km/h: {rough.reduction[0]:.2f} (left), {rough.reduction[1]:.2f} "
            f"(right), {rough.reduction_mean:.2f} both tips (the paper: almost {PAPER_REDUCTION:g}; {met} here), "
            f"{100 * bound.fraction(rough.reduction_mean):.0f} % of the isolation bound {bound.both_tips:.2f} "
            f"(S = 0 over {bound.band_hz[0]:g}-{bound.band_hz[1]:g} Hz). Monte Carlo of gate (c) "
            f"({table.spec.duration_s:g} s runs): {table.stable_count} of {len(table.rows)} samples stable, reduction p10 {q['p10']:.2f}, "
            f"p50 {q['p50']:.2f}, p90 {q['p90']:.2f} (targets p10 >= {TARGETS['monte_carlo_p10']:g}, "
            f"p50 >= {TARGETS['monte_carlo_p50']:g})."
            + "".join(f" Spray deposit on the {track} track: longitudinal CV {100 * c.off.cv_longitudinal:.1f} % off, "
                      f"{100 * c.on.cv_longitudinal:.1f} % on ({c.cv_reduction:.2f}x)." for track, c in v.dose[:1]))


def _overview(variants: Mapping[str, DesignVariant], bound: IsolationBound) -> str:
    rows = []
    for v in variants.values():
        rough, smooth = v.comparison("rough"), v.comparison("smooth")
        q = v.acceptance.monte_carlo.table.quantiles()
        table = v.acceptance.monte_carlo.table
        first_q = v.acceptance.steps[0].table.quantiles()
        rows.append((v.label, f"{rough.reduction_mean:.2f}", f"{100 * bound.fraction(rough.reduction_mean):.0f} %",
                     f"{smooth.reduction_mean:.2f}", f"{table.stable_count} / {len(table.rows)}",
                     f"{q['p10']:.2f} / {q['p50']:.2f} / {q['p90']:.2f}",
                     " / ".join(v.acceptance.binding(n) for n in CHANNELS),
                     f"{v.first_comparison('rough').reduction_mean:.2f} / {v.first_comparison('smooth').reduction_mean:.2f}"
                     f" / {first_q['p50']:.2f}", " / ".join(v.acceptance.binding_ab(n) for n in CHANNELS)))
    return markdown_table(("design", "rough reduction", "of the isolation bound", "smooth reduction",
                           "Monte Carlo stable", "Monte Carlo p10 / p50 / p90", "binding gate (translation / rotation)",
                           "at the betas of gates (a) and (b): rough / smooth / Monte Carlo p50",
                           "gate setting those betas (t / r)"), rows)


def summary_markdown(variants: Mapping[str, DesignVariant], shipped: str, reason: str, bound: IsolationBound,
                     duration_s: float, wall_s: float) -> str:
    """summary.md."""
    ident = variants["without_compensation"].ident
    lines = ["# sprayboom main job", "", headline(variants, shipped, bound), "", f"Decision: {reason}.", "",
             _overview(variants, bound), "",
             f"Isolation bound (S = 0 over {bound.band_hz[0]:g}-{bound.band_hz[1]:g} Hz on the controller-off rough-"
             f"track tip spectrum): {bound.per_tip[0]:.2f} (left), {bound.per_tip[1]:.2f} (right), "
             f"{bound.both_tips:.2f} both tips.", "",
             "## Identification", "", summary_table(ident), ""]
    ident_comp = variants["with_compensation"].ident
    comp, inverse, robust = ident_comp.deadband, ident_comp.compensation, ident_comp.robust
    if comp is not None:
        lines += [f"Dead band of the position loops measured on the rig (ramps at 20 and 40 mm/s, extrapolated to "
                  f"zero speed): {comp.extend_m * 1e3:.2f} mm extending, {comp.retract_m * 1e3:.2f} mm retracting.", ""]
    if inverse is not None:
        lines += [f"The friction compensation inverts {inverse.deadband_extend * 1e3:.2f} mm extending and "
                  f"{inverse.deadband_retract * 1e3:.2f} mm retracting"
                  + ("" if robust is None else
                     f": the smallest dead band of gate (c)'s box ({100 * robust.fractions[0]:.0f} % and "
                     f"{100 * robust.fractions[1]:.0f} % of the measured one; at "
                     + ", ".join(f"{k} {lo:.3g}-{hi:.3g}" for k, (lo, hi) in robust.box.items())
                     + "), so that it never overshoots a lighter seal") + ".", ""]
    lines += [criterion_text(variants[shipped].acceptance.monte_carlo.table.spec.duration_s), "",
              "## Calibration of the stability criterion", "",
              *calibration_lines(variants[shipped].acceptance.calibration),
              f"## Targets of the gate-(c) issue, the design {variants[shipped].label} (shipped)", "",
              targets_table(variants[shipped]), ""]
    for v in variants.values():
        last = len(v.acceptance.steps)
        unstable = [line for line in unstable_lines(v.acceptance) if line.startswith(f"- run {last},")]
        if unstable:
            unstable = [f"Unstable samples of the last Monte Carlo (all runs: variants/{v.key}/acceptance.md):", ""] + unstable
        lines += [f"## Design {v.label}", "", gates_table(v.acceptance), "", monte_carlo_table(v.acceptance), "",
                  *(unstable + [""] if unstable else []),
                  f"### Spray deposit, {v.label}", "",
                  "Nozzles every 0.5 m, 110 degree flat fans at 0.5 m (`sprayboom dose --help`); nominal plant:", "",
                  dose_table(list(v.dose)), "",
                  *(["At the betas of gates (a) and (b):", "", dose_table(list(v.first_dose)), ""] if v.first_dose else []),
                  f"### Validation on the nonlinear plant, {v.label}", "",
                  f"{duration_s:g} s per run; tip RMS and peak about the run's mean after {SETTLE_S:g} s; 'mean' is "
                  "the static offset of the boom, which the accelerometer feedback does not act on. "
                  + judged_on_text(duration_s), "",
                  comparison_table(v.comparisons), ""]
    lines += [f"Wall time {wall_s:.0f} s.", ""]
    return "\n".join(lines)
