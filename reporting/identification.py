"""Reports of the identification: the model file, its tables and Fig. 2 of the paper."""

from __future__ import annotations

from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure

from sprayboom.common.provenance import software_versions
from sprayboom.common.tables import markdown_table
from sprayboom.identification.order import OrderRow
from sprayboom.identification.identify import CHANNELS, Identification
from sprayboom.reporting.files import new_figure, save_figure, write_json, write_text

MODEL_FORMAT = "sprayboom-identified-model"


def _complex_list(values: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in np.asarray(values)]


def model_document(ident: Identification) -> dict[str, Any]:
    """The identified model as a JSON-ready dict (``identified_model.json``)."""
    channels = {}
    for name in CHANNELS:
        ch = ident.channel(name)
        fit = ch.fit
        channels[name] = {
            "order": fit.order,
            "paper_order": ch.paper_order,
            "numerator": fit.numerator.tolist(),  # highest power first, s in rad/s
            "denominator": fit.denominator.tolist(),
            "poles_rad_s": _complex_list(fit.poles),
            "zeros_rad_s": _complex_list(fit.zeros),
            "fit_error": fit.fit_error,
            "max_line_error": fit.max_error,
            "stable": bool(fit.stable),
            "band_hz": list(fit.band_hz),
            "spread_median": ch.spread_median(),
            "frequencies_hz": ch.average.frequencies_hz.tolist(),
            "frf_eva": _complex_list(ch.average.frf.values),
            "frf_ev": {f.name: _complex_list(f.values) for f in ch.average.members},
            "weights": ch.weights.tolist(),
        }
    return {
        "format": MODEL_FORMAT,
        "version": 1,
        "model": "P(s) = B(s)/A(s) from the modal setpoint v = V^T u [m] to sigma = U^T a [m/s2]",
        "channels": channels,
        "decoupling_ratio_median": {
            f"{lo:g}-{hi:g} Hz": ident.decoupling_ratio((lo, hi)) for lo, hi in ((0.3, 5.0), (0.1, 10.0))},
        "excitations": [{"name": e.name, "kind": e.kind, "rms_m": e.rms, "crest_factor": e.crest_factor,
                         "lines": len(e.lines), "band_hz": list(e.band_hz)} for e in ident.excitations],
        "settings": asdict(ident.settings),
        "plant_parameters": dict(ident.plant_parameters),
        "plant_fmu": ident.fmu,
        "software": software_versions(),
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_s": ident.wall_s,
    }


def summary_table(ident: Identification) -> str:
    """Short Markdown table: fit errors, poles, spread, decoupling."""
    rows = []
    for name in CHANNELS:
        ch = ident.channel(name)
        poles = sorted((p for p in ch.fit.poles if p.imag >= 0), key=abs)
        text = ", ".join(f"{abs(p) / 2 / np.pi:.2f} ({-p.real / abs(p):.2f})" for p in poles)
        rows.append((name, ch.fit.order, ch.paper_order, f"{ch.fit.fit_error:.3f}", "yes" if ch.fit.stable else "NO",
                     text, f"{ch.spread_median():.3f}"))
    table = markdown_table(("channel", "order", "paper's order", "fit error", "stable", "poles [Hz (damping)]",
                            "FRF_EV spread (median)"), rows)
    return (f"{table}\n\nDecoupling ratio (off-diagonal / diagonal of U^T G V, median): "
            f"{ident.decoupling_ratio((0.3, 5.0)):.3f} in 0.3-5 Hz, "
            f"{ident.decoupling_ratio((0.1, 10.0)):.3f} over the band.")


def order_table(rows: Sequence[OrderRow], chosen: int | None = None, paper: int | None = None) -> str:
    """Markdown table of :func:`sprayboom.identification.order.order_table` rows: the weighted cost the fit
    minimises, the MDL criterion, the unweighted relative error, stability and degeneracy."""
    body = []
    for r in rows:
        marks = [m for m, o in (("chosen", chosen), ("paper", paper)) if o == r.order]
        body.append((f"{r.order}{' (' + ', '.join(marks) + ')' if marks else ''}", r.n_parameters,
                     f"{r.weighted_cost:.4g}", f"{r.mdl:.4g}", f"{r.fit_error:.3e}", f"{r.max_error:.3e}",
                     ("yes" if r.stable else "NO") + (" (stabilised)" if r.fit.stabilised else ""),
                     "DEGENERATE" if r.degenerate else "no", f"{r.condition:.2e}"))
    return markdown_table(("order", "n_par", "weighted cost", "MDL", "fit error", "max line error", "stable",
                           "degenerate poles", "cond(J)"), body, "rrrrrrrlr")


def order_tables(ident: Identification) -> str:
    text = ("The order is the one with the smallest MDL, V (1 + n_par ln(2F)/(2F)) (Pintelon & Schoukens 2012), "
            "among the stable fits without degenerate poles (beyond 10x the top or below 0.1x the bottom of the "
            f"excited band {ident.settings.band_hz[0]:g}-{ident.settings.band_hz[1]:g} Hz); 'paper' marks the "
            "paper's order. Weighted cost: what the fit minimises; fit error: unweighted, relative.")
    if ident.settings.order_selection == "paper":
        text = "The paper's orders were used (order_selection = 'paper')."
    return text + "\n\n" + "\n\n".join(
        f"Order selection, {name}:\n\n"
        f"{order_table(ident.channel(name).orders, ident.channel(name).fit.order, ident.channel(name).paper_order)}"
        for name in CHANNELS)


EXCITATION_WORDS = {"periodic_random": "periodic random", "swept_sine": "swept sine",
                    "random_phase_multisine": "random-phase multisine", "schroeder_multisine": "Schroeder multisine"}
CHANNEL_WORDS = {"translation": "translation (common setpoints, mean acceleration)",
                 "rotation": "rotation (opposite setpoints, acceleration difference)"}


def _unwrapped_deg(values: np.ndarray) -> np.ndarray:
    """Phase [deg] unwrapped along frequency (NaN lines left out of the unwrapping)."""
    values = np.asarray(values, dtype=complex)
    out = np.full(values.shape, np.nan)
    ok = np.isfinite(values)
    out[ok] = np.degrees(np.unwrap(np.angle(values[ok])))
    return out


def identification_figure(ident: Identification) -> Figure:
    """Fig. 2 of the paper: the four FRF_EV, FRF_EVa and the fit per channel, magnitude and
    unwrapped phase, the fitted band shaded."""
    fig = new_figure(12, 7.5)
    axes = fig.subplots(2, 2, sharex=True)
    for j, name in enumerate(CHANNELS):
        ch = ident.channel(name)
        f = ch.average.frequencies_hz
        for member in ch.average.members:
            label = EXCITATION_WORDS.get(member.name.split(" ")[0], member.name)
            axes[0, j].loglog(f, np.abs(member.values), lw=0.5, alpha=0.6, label=f"FRF_EV, {label}")
            axes[1, j].semilogx(f, _unwrapped_deg(member.values), lw=0.5, alpha=0.6)
        axes[0, j].loglog(f, np.abs(ch.average.frf.values), "k", lw=1.4, label="FRF_EVa (their mean)")
        axes[1, j].semilogx(f, _unwrapped_deg(ch.average.frf.values), "k", lw=1.4)
        model = ch.fit.response(f)
        axes[0, j].loglog(f, np.abs(model), "r--", lw=1.4, label=f"fitted model, order {ch.fit.order}")
        axes[1, j].semilogx(f, _unwrapped_deg(model), "r--", lw=1.4)
        band = ident.settings.fit_band_hz or ident.settings.band_hz
        for ax in axes[:, j]:
            ax.axvspan(band[0], band[1], color="tab:green", alpha=0.07, lw=0,
                       label=f"fitted band {band[0]:g}-{band[1]:g} Hz" if ax is axes[0, j] else None)
            ax.grid(True, which="both", alpha=0.3)
        axes[0, j].set_title(f"{CHANNEL_WORDS[name]}\nrelative fit error {ch.fit.fit_error:.3f}", fontsize=10)
        axes[0, j].set_ylabel("acceleration per setpoint [m/s2 per m]")
        axes[1, j].set_ylabel("phase, unwrapped [deg]")
        axes[1, j].set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Identification on the plant FMU: four periodic excitations, {ident.settings.n_periods} "
                 f"periods each; sigma = U^T a over v = V^T u after the SVD decoupling")
    return fig


def write_identification(ident: Identification, folder: str | Path) -> list[Path]:
    """The identification's files in ``folder``: identified_model.json, identification.png (Fig. 2)
    and identification.md (summary and order tables)."""
    folder = Path(folder)
    return [write_json(folder / "identified_model.json", model_document(ident)),
            save_figure(identification_figure(ident), folder / "identification.png"),
            write_text(folder / "identification.md",
                       f"# Identification\n\n{summary_table(ident)}\n\n{order_tables(ident)}\n")]
