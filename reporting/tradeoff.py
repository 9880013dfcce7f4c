"""Reports of the beta trade-off study: its table, figure and JSON."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from sprayboom.common.tables import markdown_table
from sprayboom.reporting.files import new_figure, save_figure, write_json, write_text
from sprayboom.studies.tradeoff import TradeoffRow


def tradeoff_table(rows: Sequence[TradeoffRow], duration_s: float, variants: bool) -> str:
    """Markdown table of :func:`sprayboom.studies.tradeoff.beta_tradeoff`."""
    body = [(r.label, f"{r.beta[0]:.3g} / {r.beta[1]:.3g}", f"{r.verdict[0]} / {r.verdict[1]}",
             f"{r.max_trend[0]:.2f} / {r.max_trend[1]:.2f}", r.controller_states,
             f"{r.reduction[0]:.2f} / {r.reduction[1]:.2f}", f"{r.reduction_both_tips:.2f}",
             f"{r.min_variant_reduction:.2f}" if variants else "-", "yes" if r.stable_everywhere else "NO",
             f"{1e3 * r.rod_max_m:.1f}") for r in rows]
    table = markdown_table(("design", "beta t / r", "check t / r", "trend t / r", "states", "reduction L / R",
                            "both tips", "min over variants", "stable on all runs", "rod max [mm]"), body,
                           "llllrlrrlr")
    return (f"Rough track, {duration_s:g} s per run; reduction = tip RMS off / on (about the mean). "
            "Check: the paper's robustness check with the spike rule of sprayboom.controller.robustness.SpikeRule "
            "(translation / rotation); trend = largest running median of |Delta_M| |T|.\n\n" + table)


def tradeoff_figure(rows: Sequence[TradeoffRow]) -> Figure:
    """Tip reduction against beta; filled markers where the robustness check passes."""
    fig = new_figure(6.5, 4)
    ax = fig.subplots()
    fixed = [r for r in rows if r.label != "beta iteration"]
    beta = [float(np.sqrt(r.beta[0] * r.beta[1])) for r in fixed]
    ax.semilogx(beta, [r.reduction_both_tips for r in fixed], "-", color="C0", lw=1)
    for r, b in zip(fixed, beta):
        passed = all(v != "crossed" for v in r.verdict)
        ax.plot(b, r.reduction_both_tips, "o", color="C0", mfc="C0" if passed else "white")
    for r in rows:
        if r.label == "beta iteration":
            ax.plot(np.sqrt(r.beta[0] * r.beta[1]), r.reduction_both_tips, "s", color="C3",
                    label=f"beta iteration ({r.beta[0]:.2g} / {r.beta[1]:.2g})")
    ax.axhline(3.0, color="k", lw=0.8, ls="--", label="the paper's reduction (about 3)")
    ax.plot([], [], "o", color="C0", label="fixed beta, check passes")
    ax.plot([], [], "o", color="C0", mfc="white", label="fixed beta, check crosses")
    ax.set_xlabel("beta (geometric mean of the channels) [-]")
    ax.set_ylabel("tip RMS reduction, rough track [-]")
    ax.set_title("Robustness check against tip reduction on the nonlinear plant")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def write_tradeoff(rows: Sequence[TradeoffRow], folder: str | Path, duration_s: float, variants: bool) -> list[Path]:
    """tradeoff.json, tradeoff.md and tradeoff.png in ``folder``."""
    folder = Path(folder)
    return [write_json(folder / "tradeoff.json", [asdict(r) for r in rows]),
            write_text(folder / "tradeoff.md", tradeoff_table(rows, duration_s, variants)),
            save_figure(tradeoff_figure(rows), folder / "tradeoff.png")]
