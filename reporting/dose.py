"""Reports of the spray deposit: dose.json (the uniformity figures) and dose.png (a heat map of
the deposit over the ground and the longitudinal profile of a tip lane); the off/on comparison
as a JSON document and a Markdown table for the main job's summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from sprayboom.common.tables import markdown_table
from sprayboom.reporting.files import new_figure, save_figure, write_json
from sprayboom.studies.dose import DoseAnalysis, DoseComparison, DoseMetrics

#: The metrics' keys in dose.json (fractions, not percent).
HEADLINE = ("cv_longitudinal", "cv_overall", "min_ratio", "max_ratio", "within_10", "within_20")


def metrics_document(m: DoseMetrics) -> dict[str, Any]:
    """The metrics as a JSON-ready mapping: the headline keys first, then the per-lane CVs."""
    doc: dict[str, Any] = {key: getattr(m, key) for key in HEADLINE}
    doc.update(cv_lanes=list(m.cv_lanes), lane_y_m=list(m.lane_y_m), cv_transverse=m.cv_transverse,
               cv_transverse_static=m.cv_transverse_static, mean_ratio=m.mean_ratio, evaluated_m=m.evaluated_m)
    return doc


def dose_document(analysis: DoseAnalysis) -> dict[str, Any]:
    """dose.json: the metrics, then what they were computed from."""
    s, d = analysis.settings, analysis.deposit
    doc = metrics_document(analysis.metrics)
    doc.update(
        source=analysis.source, speed_m_s=d.speed_m_s, intended_l_ha=d.intended_l_ha, duration_s=d.duration_s,
        evaluated_from_m=float(d.x_edges[0]), evaluated_to_m=float(d.x_edges[-1]),
        arm_deflection="modal columns (defl1/defl2)" if d.modal else "tip deflection with the first mode shape",
        sprayer={"nozzle_spacing_m": s.nozzle_spacing_m, "n_nozzles": s.n_nozzles, "height_m": s.height_m,
                 "fan_angle_deg": s.fan_angle_deg, "flow_l_min": s.flow_l_min, "pattern": "triangular",
                 "footprint_width_m": s.footprint_width_m, "footprint_depth_m": s.footprint_depth_m},
        grid={"dx_m": s.dx_m, "dy_m": s.dy_m, "settle_s": s.settle_s})
    return doc


def dose_figure(analysis: DoseAnalysis) -> Figure:
    """A heat map of dose / intended dose over the evaluated ground, and the longitudinal
    profile of the left tip lane (with the centre lane for contrast)."""
    d, m = analysis.deposit, analysis.metrics
    fig = new_figure(11, 7)
    heat, profile = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (3, 2)})
    spread = max(abs(m.max_ratio - 1.0), abs(1.0 - m.min_ratio), 0.05)
    image = heat.imshow(d.ratio, origin="lower", aspect="auto", cmap="RdBu_r",
                        extent=(d.x_edges[0], d.x_edges[-1], d.y_edges[0], d.y_edges[-1]),
                        norm=TwoSlopeNorm(1.0, 1.0 - spread, 1.0 + spread), interpolation="nearest")
    fig.colorbar(image, ax=heat, label="dose / intended dose")
    heat.set_ylabel("across the boom y [m] (left +)")
    heat.set_title(f"Spray deposit / intended dose ({d.intended_l_ha:.0f} l/ha at {d.speed_m_s:.3g} m/s): "
                   f"longitudinal CV {100 * m.cv_longitudinal:.1f} %, {100 * m.within_10:.0f} % of the area "
                   f"within +-10 %")
    centres = 0.5 * (d.x_edges[:-1] + d.x_edges[1:])
    lanes = d.lanes()
    tip, centre = len(lanes) - 1, len(lanes) // 2
    half = 0.5 * analysis.settings.nozzle_spacing_m
    profile.plot(centres, lanes[tip], lw=0.8, label=f"left tip lane, CV {100 * m.cv_lanes[tip]:.1f} %")
    profile.plot(centres, lanes[centre], lw=0.8, label=f"centre lane, CV {100 * m.cv_lanes[centre]:.1f} %")
    for level in (0.9, 1.1):
        profile.axhline(level, color="0.5", lw=0.6, ls="--")
    profile.set_xlabel("along the track x [m]")
    profile.set_ylabel("dose / intended dose")
    profile.set_title(f"Longitudinal profile of the left tip lane (y = {d.lane_y_m[tip] - half:.2f} to "
                      f"{d.lane_y_m[tip] + half:.2f} m); dashed: +-10 %")
    profile.legend(loc="upper right")
    profile.grid(True, alpha=0.3)
    return fig


def write_dose(analysis: DoseAnalysis, out: str | Path) -> list[Path]:
    """DIR/dose.json and DIR/dose.png; returns their paths."""
    out = Path(out)
    return [write_json(out / "dose.json", dose_document(analysis)),
            save_figure(dose_figure(analysis), out / "dose.png")]


def comparison_document(comparison: DoseComparison) -> dict[str, Any]:
    """Controller off and on with the reduction of the longitudinal CV (for summary.json)."""
    return {"off": metrics_document(comparison.off), "on": metrics_document(comparison.on),
            "cv_reduction": comparison.cv_reduction}


def comparison_table(rows: Sequence[tuple[str, DoseComparison]]) -> str:
    """Markdown table of (track, comparison) rows (for summary.md); percentages."""
    body = []
    for track, c in rows:
        body.append((track, f"{100 * c.off.cv_longitudinal:.1f} / {100 * c.on.cv_longitudinal:.1f}",
                     f"{c.cv_reduction:.2f}", f"{100 * c.off.cv_lanes[-1]:.1f} / {100 * c.on.cv_lanes[-1]:.1f}",
                     f"{c.off.min_ratio:.2f}-{c.off.max_ratio:.2f} / {c.on.min_ratio:.2f}-{c.on.max_ratio:.2f}",
                     f"{100 * c.off.within_10:.0f} / {100 * c.on.within_10:.0f}",
                     f"{100 * c.off.within_20:.0f} / {100 * c.on.within_20:.0f}",
                     f"{100 * c.on.cv_transverse_static:.1f}"))
    return markdown_table(("track", "longitudinal CV off / on [%]", "CV reduction (off / on)",
                           "left tip lane CV off / on [%]", "dose range off / on [x D0]", "within +-10 % off / on [%]", "within +-20 % off / on [%]",
                           "static transverse CV [%]"), body)
