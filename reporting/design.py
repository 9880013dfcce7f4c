"""Reports of the controller design: its tables, Fig. 4 of the paper (the robustness check) per
channel, the sensitivity figure and the JSON summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from sprayboom.common.tables import markdown_table
from sprayboom.controller.design import CHANNELS, SuspensionController
from sprayboom.controller.beta_iteration import iteration_table_markdown
from sprayboom.controller.robustness import RobustnessCheck
from sprayboom.reporting.files import new_figure, save_figure, write_text


def design_table(design: SuspensionController) -> str:
    """Markdown: beta, gamma, orders, margins and |S| in the band per channel."""
    f = np.logspace(-2, 1.5, 600)
    inside = (f >= design.settings.band_hz[0]) & (f <= design.settings.band_hz[1])
    rows = []
    for name in CHANNELS:
        res = design.channel(name)
        d = res.synthesis
        m = d.margins
        loop = res.loop(f)
        rows.append((name, f"{res.iteration.beta:.3g}", res.iteration.check.verdict, f"{d.gamma:.3g}",
                     f"{d.gamma_verified:.3g}", res.controller.nstates, f"{m.phase_margin:.1f}",
                     f"{m.modulus_margin:.2f}", f"{loop['S'][inside].min():.3f}", f"{loop['S'].max():.2f}"))
    table = markdown_table(("channel", "beta", "robustness check", "gamma", "verified norm", "controller order",
                            "phase margin [deg]", "modulus margin", "min S in band", "max S"), rows)
    return (f"{table}\n\nMIMO controller: {design.controller.order} states, Tustin at Ts = {design.settings.Ts:g} s "
            f"(prewarped at {design.settings.centre_hz:.2f} Hz); sampled loop with the identified 2x2 model "
            f"{'stable' if design.loop_check.stable else 'UNSTABLE'} "
            f"(spectral radius {design.loop_check.spectral_radius:.6f}).")


def iteration_tables(design: SuspensionController) -> str:
    return "\n\n".join(f"Beta iteration, {name}:\n\n{iteration_table_markdown(design.channel(name).iteration.rows)}"
                       for name in CHANNELS)


def robustness_figure(check: RobustnessCheck, title: str | None = None) -> Figure:
    """Fig. 4 of the paper: |Delta_M,i| of each excitation and the bound 1/|T| against frequency
    (log-log), one panel per excitation, with the paper's trend (gate (A): the running median of
    the median over the excitations of |Delta_M,i| |T|, drawn as the |Delta| it allows, trend / |T|),
    crossings that the rule counts (:attr:`RobustnessCheck.counted`) as filled red markers,
    tolerated ones as open markers, and the lines the low-power mask leaves out of that
    excitation's check as grey ticks."""
    names = list(check.delta)
    n = len(names)
    ncol = 2 if n > 1 else 1
    nrow = int(np.ceil(n / ncol))
    fig = new_figure(5.2 * ncol, 3.6 * nrow)
    axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True, sharey=True)
    f = check.f_hz
    trend_delta = None if check.median_trend is None else check.median_trend * check.bound
    for idx, name in enumerate(names):
        ax = axes[idx // ncol][idx % ncol]
        d = np.abs(check.delta[name])
        cross, counted = check.crossing[name], check.counted[name]
        st = check.stats[idx]
        ax.loglog(f, d, lw=0.8, color="tab:blue", label=r"$|\Delta_{M}|$ of this excitation")
        ax.loglog(f, check.bound, lw=1.6, color="k", label=r"bound $1/|T|$")
        if trend_delta is not None:
            ax.loglog(f, trend_delta, lw=1.2, color="tab:orange", label="trend of the median over excitations")
        masked = ~np.isfinite(d)
        if np.any(masked):
            ax.plot(f[masked], np.full(masked.sum(), np.nanmin(check.bound) * 0.5), "|", color="0.6", ms=6,
                    label="left out: under 10 % of the mean line power")
        if np.any(cross & ~counted):
            ax.loglog(f[cross & ~counted], d[cross & ~counted], "o", mfc="none", mec="tab:red",
                      ms=5, label="crossing, tolerated")
        if np.any(counted):
            ax.loglog(f[counted], d[counted], "o", color="tab:red", ms=4, label="crossing that counts")
        ax.set_title(f"{name.replace('_', ' ')}: {st.n_cross} lines above the bound, longest run {st.longest_run}",
                     fontsize=9)
        ax.grid(True, which="both", lw=0.3)
        if idx % ncol == 0:
            ax.set_ylabel(r"$|\Delta_M|$, $1/|T|$ [-]")
        if idx // ncol == nrow - 1:
            ax.set_xlabel("frequency [Hz]")
        ax.legend(fontsize=6.5, loc="best")
    for idx in range(n, nrow * ncol):
        axes[idx // ncol][idx % ncol].set_visible(False)
    fig.suptitle(title or f"Robustness check: {_verdict_words(check.verdict)}", fontsize=11)
    return fig


def _verdict_words(verdict: str) -> str:
    return {"crossed": "the check fails", "robust": "the check passes",
            "far_below": "the check passes with room", "synthesis_failed": "no synthesis"}.get(verdict, verdict)


def sensitivity_figure(design: SuspensionController) -> Figure:
    """|S| and |T| of both channels on the identified model, with the target 1/|W|."""
    fig = new_figure(10, 4)
    axes = fig.subplots(1, 2, sharey=True)
    f = np.logspace(-2, 1.5, 800)
    for ax, name in zip(axes, CHANNELS):
        res = design.channel(name)
        loop = res.loop(f)
        target = 1 / np.abs(np.asarray(res.synthesis.W(2j * np.pi * f)).reshape(-1))
        ax.loglog(f, loop["S"], label="|S|")
        ax.loglog(f, loop["T"], label="|T|")
        ax.loglog(f, target, "k--", lw=0.8, label="1/|W| (target for |S|)")
        ax.set_title(f"{name} channel, beta = {res.iteration.beta:.3g}")
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(1e-3, 10)
    axes[0].set_ylabel("magnitude [-]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Sensitivity S and complementary sensitivity T on the identified model", fontsize=11)
    return fig


def design_summary(design: SuspensionController) -> dict[str, Any]:
    """JSON-ready numbers of the design."""
    out: dict[str, Any] = {"controller_states": design.controller.order, "Ts": design.settings.Ts,
                           "loop_stable_on_model": bool(design.loop_check.stable)}
    for name in CHANNELS:
        res = design.channel(name)
        m = res.synthesis.margins
        out[name] = {"beta": res.iteration.beta, "gamma": res.synthesis.gamma,
                     "gamma_verified": res.synthesis.gamma_verified, "order": res.controller.nstates,
                     "phase_margin_deg": m.phase_margin, "modulus_margin": m.modulus_margin,
                     "beta_crossing": res.iteration.beta_crossing, "iterations": len(res.iteration.rows),
                     "robustness_check": res.iteration.check.verdict,
                     "max_trend": res.iteration.check.max_trend}
    return out


def write_design_report(design: SuspensionController, folder: str | Path) -> list[Path]:
    """robustness_<channel>.png (Fig. 4), sensitivity.png and design.md in ``folder``."""
    folder = Path(folder)
    paths = [save_figure(robustness_figure(design.channel(name).iteration.check,
                                           f"Robustness check, {name} channel, beta = "
                                           f"{design.channel(name).iteration.beta:.3g}: "
                                           f"{_verdict_words(design.channel(name).iteration.check.verdict)}"),
                         folder / f"robustness_{name}.png", dpi=120) for name in CHANNELS]
    paths.append(save_figure(sensitivity_figure(design), folder / "sensitivity.png"))
    paths.append(write_text(folder / "design.md", f"# Design\n\n{design_table(design)}\n\n{iteration_tables(design)}\n"))
    return paths
