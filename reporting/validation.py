"""Reports of the validation on the nonlinear plant: the comparison table and Fig. 5 of the
paper (tip displacement with and without the controller)."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from sprayboom.common.tables import markdown_table
from sprayboom.reporting.files import new_figure
from sprayboom.studies.stability import SETTLE_S
from sprayboom.studies.validation import Comparison


def comparison_table(comparisons: Sequence[Comparison]) -> str:
    """Markdown table of the validation."""
    rows = []
    for c in comparisons:
        rows.append((
            c.track, c.variant, f"{1e3 * c.off.tip_rms[0]:.1f} / {1e3 * c.off.tip_rms[1]:.1f}",
            f"{1e3 * c.on.tip_rms[0]:.1f} / {1e3 * c.on.tip_rms[1]:.1f}",
            f"{c.reduction[0]:.2f} / {c.reduction[1]:.2f}",
            f"{1e3 * c.on.tip_peak[0]:.1f} / {1e3 * c.on.tip_peak[1]:.1f}",
            f"{1e3 * c.on.tip_mean[0]:.1f} / {1e3 * c.on.tip_mean[1]:.1f}", f"{1e3 * c.on.rod_max:.1f}",
            f"{c.on.pressure_max / 1e5:.1f}",
            "yes" if c.stable else f"NO: {c.stability.reason}"))
    return markdown_table(("track", "plant", "tip RMS off L/R [mm]", "tip RMS on L/R [mm]", "reduction L/R",
                           "tip peak on L/R [mm]", "tip mean on L/R [mm]", "rod max on [mm]", "p max on [bar]",
                           "stable on"), rows)


def tips_figure(off: np.ndarray, on: np.ndarray, title: str, speed_m_s: float | None = None,
                settle_s: float = SETTLE_S) -> Figure:
    """Fig. 5 of the paper: tip displacement with and without the controller, about each run's
    mean after settling (the static offset, which the accelerometers cannot see, removed and
    stated), the RMS of each in the legend, the settling time marked."""
    fig = new_figure(11, 6.4)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, side in zip(axes, ("left", "right")):
        for result, label, width in ((off, "controller off", 0.8), (on, "controller on", 1.0)):
            t = result["time"]
            tip = result[f"BoomPlant.tip_{side}"]
            after = t >= settle_s
            mean = float(tip[after].mean())
            rms = float(np.std(tip[after]))
            ax.plot(t, 1e3 * (tip - mean), lw=width,
                    label=f"{label}: RMS {1e3 * rms:.1f} mm (offset {1e3 * mean:+.1f} mm removed)")
        ax.axvline(settle_s, color="0.4", lw=0.8, ls=":")
        ax.set_ylabel(f"{side} tip about its mean [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel(f"time [s] (the controller runs from t = 0; RMS over t >= {settle_s:g} s, dotted)")
    speed = "" if speed_m_s is None else f", {speed_m_s * 3.6:.0f} km/h"
    axes[0].set_title(f"{title}{speed}")
    return fig
