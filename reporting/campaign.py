"""Reports of a campaign (:mod:`sprayboom.studies.campaign`): its table as CSV and Parquet, a summary in
Markdown and a figure of the reduction."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from sprayboom.common.tables import markdown_table
from sprayboom.reporting.stability import criterion_text
from sprayboom.reporting.files import new_figure, save_figure, write_text
from sprayboom.studies.campaign import CSV_NAME, SPEED, CampaignTable, write_rows_csv

PARQUET_NAME = "campaign.parquet"
MARKDOWN_NAME = "campaign.md"
FIGURE_NAME = "campaign.png"


def _number(x: Any, digits: int = 3) -> str:
    return "-" if isinstance(x, float) and math.isnan(x) else f"{x:.{digits}g}"


def _spec_lines(table: CampaignTable) -> list[str]:
    spec = table.spec
    lines = [f"- samples {spec.samples}, seed {spec.seed}, runs of {spec.duration_s:g} s at a {spec.step_s:g} s "
             f"step, controller off and on",
             f"- controller: {spec.design or 'the shipped design (fmu_src/BoomController/default_design.json)'}",
             f"- tracks, cycled: {', '.join(str(t) for t in spec.tracks)}",
             f"- ranges sampled by {'Latin hypercube' if spec.sampling == 'lhs' else 'independent uniform draws'}"]
    rows = [(name, "range", f"{b[0]:g} .. {b[1]:g}") for name, b in spec.ranges.items()]
    rows += [(name, "values, cycled", ", ".join(str(v) for v in items)) for name, items in spec.values.items()]
    if rows:
        lines += ["", markdown_table(("varied", "how", "values" + (" (speed in m/s)" if SPEED in spec.varied else "")),
                                     rows)]
    return lines


def campaign_markdown(table: CampaignTable) -> str:
    """Counts, the stable share, the quantiles of the reduction, the spec, and the samples that
    were unstable or failed."""
    n = len(table.rows)
    ran = n - table.failed_count
    share = table.stable_count / n if n else math.nan
    q = table.quantiles()
    sides = {side: table.quantiles(column=f"reduction_{side}") for side in ("left", "right")}
    counts = markdown_table(("samples", "ran", "failed", "stable", "unstable", "stable share"),
                            [(n, ran, table.failed_count, table.stable_count, ran - table.stable_count,
                              f"{100 * share:.0f} %" if n else "-")], "rrrrrr")
    quantiles = markdown_table(("reduction", "p10", "p50", "p90"),
                               [("both tips", *(_number(q[k]) for k in ("p10", "p50", "p90"))),
                                *[(side, *(_number(sides[side][k]) for k in ("p10", "p50", "p90")))
                                  for side in ("left", "right")]], "lrrr")
    text = ["# Campaign", "",
            f"{n} samples ({table.ran} run now, {table.resumed} taken from an earlier run), {table.wall_s:.1f} s wall.",
            "", counts, "",
            "Reduction = tip RMS (about the mean, after the 5 s settling) controller off / on; \"both tips\" is "
            "the RMS over both tips, sqrt(mean(off_l^2, off_r^2)) / sqrt(mean(on_l^2, on_r^2)). Quantiles over "
            "the samples that ran, stable or not.", "", criterion_text(table.spec.duration_s),
            "", quantiles, "", "## Spec", "", *_spec_lines(table)]
    unstable = [r for r in table.rows if not r["error"] and not r["stable"]]
    if unstable:
        text += ["", "## Unstable samples", "",
                 markdown_table(("sample", "track", "reduction", "why"),
                                [(r["sample"], r["track"], _number(r["reduction"]), r["stability_reason"])
                                 for r in unstable], "rlrl")]
    failed = [r for r in table.rows if r["error"]]
    if failed:
        text += ["", "## Failed samples", "",
                 markdown_table(("sample", "track", "error"), [(r["sample"], r["track"], r["error"]) for r in failed],
                                "rll")]
    return "\n".join(text)


def campaign_figure(table: CampaignTable) -> Figure:
    """The reduction's histogram, then the reduction against each varied parameter (and the
    track, when there are several), stable and unstable samples marked."""
    ran = [r for r in table.rows if not r["error"]]
    panels = list(table.varied) + (["track"] if len(table.spec.tracks) > 1 else [])
    n = 1 + len(panels)
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig = new_figure(4.2 * ncols, 3.3 * nrows)
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    stable = np.array([bool(r["stable"]) for r in ran], dtype=bool)
    reduction = np.array([r["reduction"] for r in ran], dtype=float)
    ax = axes[0]
    if ran:
        bins = np.histogram_bin_edges(reduction, bins=min(20, max(5, len(ran) // 3)))
        ax.hist([reduction[stable], reduction[~stable]], bins=bins, stacked=True, color=["C0", "C3"],
                label=["stable", "unstable"])
        ax.legend(fontsize=8)
    ax.set_xlabel("reduction, both tips (off / on) [-]")
    ax.set_ylabel("samples")
    ax.set_title(f"{len(ran)} samples ran, {table.failed_count} failed", fontsize=10)
    for ax, name in zip(axes[1:], panels):
        if name == "track":
            names = list(dict.fromkeys(str(t) for t in table.spec.tracks))
            x = np.array([names.index(r["track"]) for r in ran], dtype=float)
            ax.set_xticks(range(len(names)), [Path(t).name for t in names], rotation=30, fontsize=8)
        else:
            x = np.array([float(r[name]) for r in ran], dtype=float)
        ax.plot(x[stable], reduction[stable], "o", color="C0", ms=4, label="stable")
        ax.plot(x[~stable], reduction[~stable], "x", color="C3", ms=5, label="unstable")
        ax.set_xlabel("speed [m/s]" if name == SPEED else name)
        ax.set_ylabel("reduction [-]")
        ax.grid(True, alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle("Campaign: tip RMS reduction, controller off / on")
    return fig


def write_parquet(path: str | Path, table: CampaignTable) -> Path | None:
    """The table as Parquet, if pyarrow is installed (None otherwise)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    path = Path(path)
    pq.write_table(pa.table({c: [r[c] for r in table.rows] for c in table.columns}), path)
    return path


def write_campaign(table: CampaignTable, folder: str | Path) -> list[Path]:
    """campaign.csv, campaign.parquet (with pyarrow), campaign.md and campaign.png in ``folder``."""
    folder = Path(folder)
    paths = [write_rows_csv(folder / CSV_NAME, table.columns, table.rows),
             write_parquet(folder / PARQUET_NAME, table),
             write_text(folder / MARKDOWN_NAME, campaign_markdown(table)),
             save_figure(campaign_figure(table), folder / FIGURE_NAME)]
    return [p for p in paths if p is not None]
