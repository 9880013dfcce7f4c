"""The performance/robustness trade-off of the design, judged on the nonlinear plant.

``sprayboom tradeoff --out DIR`` identifies the plant once, then designs the controller at a
list of fixed betas (the same beta for both channels) next to the beta iteration's own design,
and runs each on the nonlinear plant (rough track, controller off and on, and the plant
variants). For every design it reports what the paper's robustness check says (verdict, largest
trend of ``|Delta_M| |T|``) next to what the nonlinear plant does (tip RMS reduction, stability
on every variant), as ``tradeoff.md``, ``tradeoff.json`` and ``tradeoff.png``.

It answers the question the main job's numbers raise: how much tip reduction the robustness
rule costs, and whether designs the rule rejects are in fact unstable on the plant (the
small-gain check is sufficient, not necessary, for stability).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from controller.design import CHANNELS, Design, DesignSettings, design_controller
from controller.identify import IdentificationSettings, identify
from cosim.validation import RunMetrics, RunSpec, compare, run_all, standard_runs
from fmubuild.build import build_fixed_models, build_model
from fmubuild.controller_design import write_design

DEFAULT_BETAS = (0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)


@dataclass(frozen=True)
class TradeoffRow:
    """One design: its betas, what the robustness check says and what the plant does."""

    label: str
    beta: tuple[float, float]  # translation, rotation
    verdict: tuple[str, str]
    max_trend: tuple[float, float]  # largest running median of |Delta_M| |T| per channel
    controller_states: int
    reduction: tuple[float, float]  # rough track, nominal plant, left and right
    reduction_both_tips: float
    min_variant_reduction: float  # nan without variants
    stable_everywhere: bool
    rod_max_m: float


def _rough_runs(duration_s: float, variants: bool, enabled: bool) -> list[RunSpec]:
    return [s for s in standard_runs(duration_s, variants) if s.track == 2 and s.enabled == enabled]


def _row(label: str, design: Design, fmu_dir: Path, off: list[RunMetrics], duration_s: float,
         variants: bool) -> TradeoffRow:
    """Validate one design, built into ``fmu_dir``, against the controller-off runs ``off``."""
    on = [m for m, _ in run_all(fmu_dir, _rough_runs(duration_s, variants, True))]
    comparisons = compare(off + on)
    nominal = next(c for c in comparisons if c.variant == "nominal")
    others = [min(c.reduction) for c in comparisons if c.variant != "nominal"]
    iterations = [design.channel(name).iteration for name in CHANNELS]
    return TradeoffRow(label, tuple(it.beta for it in iterations), tuple(it.check.verdict for it in iterations),
                       tuple(it.check.max_trend for it in iterations), design.controller.order,
                       nominal.reduction, nominal.reduction_mean, min(others) if others else float("nan"),
                       all(c.on.stable for c in comparisons), max(c.on.rod_max for c in comparisons))


def beta_tradeoff(out_dir: str | Path, betas: Sequence[float] = DEFAULT_BETAS,
                  identification: IdentificationSettings = IdentificationSettings(),
                  design: DesignSettings = DesignSettings(), duration_s: float = 60.0,
                  variants: bool = True) -> list[TradeoffRow]:
    """Designs at ``betas`` and the iterated one, each validated; writes the report into out_dir.

    Parameters
    ----------
    out_dir : folder for ``tradeoff.md``, ``tradeoff.json``, ``tradeoff.png`` and one
        sub-folder of FMUs per design
    betas : fixed betas [-], each used for both channels
    identification, design : settings of the identification and of every design (their
        ``beta`` field is replaced)
    duration_s : length of each validation run [s]
    variants : also run the plant variants of :data:`cosim.validation.PLANT_VARIANTS`
    """
    if not betas or any(not (b > 0 and np.isfinite(b)) for b in betas):
        raise ValueError(f"betas must be finite numbers > 0, got {list(betas)!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    begin = time.perf_counter()
    base = out / "fmus"
    build_fixed_models(base, (2,))
    ident = identify(base / "fmi2" / "BoomPlant.fmu", identification)
    off: list[RunMetrics] = []
    cases = [("beta iteration", replace(design, beta=None))]
    cases += [(f"beta {b:g}", replace(design, beta=(float(b), float(b)))) for b in betas]
    rows = []
    for i, (label, settings) in enumerate(cases):
        folder = out / f"design_{i}" / "fmus"
        shutil.rmtree(folder.parent, ignore_errors=True)
        shutil.copytree(base, folder)
        result = design_controller(ident, settings)
        build_model("BoomController", folder, (2,), controller_design=write_design(folder.parent / "design.json",
                                                                                    result.document))
        if not off:  # switched off, a controller outputs zero whatever its matrices: run these once
            off = [m for m, _ in run_all(folder, _rough_runs(duration_s, variants, False))]
        rows.append(_row(label, result, folder, off, duration_s, variants))
        r = rows[-1]
        print(f"[tradeoff] {label}: beta {r.beta[0]:.3g}/{r.beta[1]:.3g}, check {r.verdict[0]}/{r.verdict[1]}, "
              f"reduction {r.reduction_both_tips:.2f}, stable everywhere: {r.stable_everywhere} "
              f"({time.perf_counter() - begin:.0f} s)", flush=True)
    (out / "tradeoff.json").write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n", encoding="utf-8")
    (out / "tradeoff.md").write_text(tradeoff_table(rows, duration_s, variants) + "\n", encoding="utf-8")
    plot_tradeoff(rows, out / "tradeoff.png")
    return rows


def tradeoff_table(rows: Sequence[TradeoffRow], duration_s: float, variants: bool) -> str:
    """Markdown table of :func:`beta_tradeoff`."""
    lines = [f"Rough track, {duration_s:g} s per run; reduction = tip RMS off / on (about the mean). "
             "Check: the paper's robustness check with the spike rule of controller.robustness.SpikeRule "
             "(translation / rotation); trend = largest running median of |Delta_M| |T|.",
             "",
             "| design | beta t / r | check t / r | trend t / r | states | reduction L / R | both tips | "
             "min over variants | stable on all runs | rod max [mm] |",
             "|---|---|---|---|---:|---|---:|---:|---|---:|"]
    for r in rows:
        lines.append(f"| {r.label} | {r.beta[0]:.3g} / {r.beta[1]:.3g} | {r.verdict[0]} / {r.verdict[1]} | "
                     f"{r.max_trend[0]:.2f} / {r.max_trend[1]:.2f} | {r.controller_states} | "
                     f"{r.reduction[0]:.2f} / {r.reduction[1]:.2f} | {r.reduction_both_tips:.2f} | "
                     + (f"{r.min_variant_reduction:.2f}" if variants else "-")
                     + f" | {'yes' if r.stable_everywhere else 'NO'} | {1e3 * r.rod_max_m:.1f} |")
    return "\n".join(lines)


def plot_tradeoff(rows: Sequence[TradeoffRow], path: str | Path) -> Path:
    """Tip reduction against beta; filled markers where the robustness check passes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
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
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return Path(path)
