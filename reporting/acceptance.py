"""Reports of the design acceptance: the gates per channel and the Monte Carlo of gate (c)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from sprayboom.common.tables import markdown_table
from sprayboom.controller.design import CHANNELS
from sprayboom.reporting.campaign import write_campaign
from sprayboom.reporting.files import write_text
from sprayboom.reporting.stability import calibration_lines, criterion_text
from sprayboom.studies.acceptance import Acceptance, calibration_summary, quantile_summary

GATE_NAMES = {"a": "(a) robustness check", "b": "(b) margins", "c": "(c) Monte Carlo",
              "c (failed)": "(c) Monte Carlo, not passed", "beta_min": "none (beta_min reached)",
              "fixed": "none (fixed beta)", "": "none"}


def gates_table(acceptance: Acceptance) -> str:
    """Markdown: per channel beta, the binding gate, gamma, controller order, the check's verdicts
    and the margins of gate (b)."""
    rows = []
    design = acceptance.design
    for name in CHANNELS:
        res = design.channel(name)
        it, syn = res.iteration, res.synthesis
        gate = it.gate
        rows.append((name, f"{it.beta:.3g}", GATE_NAMES.get(acceptance.binding(name), acceptance.binding(name)),
                     f"{syn.gamma:.3g}", str(res.controller.nstates), it.check.paper_verdict,
                     f"{it.check.max_median_trend:.2f}", it.check.conservative_verdict,
                     f"{syn.margins.modulus_margin:.2f}",
                     "-" if gate is None else f"{gate.worst_measured_modulus:.2f}",
                     "-" if gate is None else f"{gate.T_unmeasured:.2f}"))
    return markdown_table(("channel", "beta", "binding gate", "gamma", "controller order", "check (a)",
                           "median trend (A)", "conservative rule", "modulus margin, model",
                           "modulus margin, measured", "max |T| unmeasured"), rows)


def monte_carlo_table(acceptance: Acceptance) -> str:
    """Markdown: every Monte Carlo of gate (c), its betas, stable count and reduction quantiles."""
    rows = []
    for i, step in enumerate(acceptance.steps):
        q = step.table.quantiles()
        rows.append((str(i + 1), f"{step.betas[0]:.3g}", f"{step.betas[1]:.3g}",
                     f"{step.table.stable_count} / {len(step.table.rows)}",
                     f"{step.unstable_without_control} / {len(step.table.rows)}", str(step.stopped_early),
                     f"{q['p10']:.2f}", f"{q['p50']:.2f}", f"{q['p90']:.2f}", f"{step.table.wall_s:.0f}"))
    return markdown_table(("run", "beta translation", "beta rotation", "stable",
                           "unstable by the criterion with the controller off", "runs stopped early",
                           "reduction p10", "p50", "p90", "wall [s]"), rows)


def _monte_carlo_settings(acceptance: Acceptance, folder: Path) -> str:
    spec = acceptance.monte_carlo.table.spec
    files = [f"`{os.path.relpath(step.spec_file, folder)}`" for step in acceptance.steps]
    where = files[0] if len(files) == 1 else f"{files[0]} to {files[-1]}"
    return (f"{spec.samples} samples (seed {spec.seed}) of {spec.duration_s:g} s runs with the controller off and on; "
            f"the runs' campaign specs: {where} (`sprayboom campaign` runs one again).")


def unstable_lines(acceptance: Acceptance) -> list[str]:
    """One line per unstable sample of each Monte Carlo."""
    return [f"- run {i + 1}, sample {r['sample']} ({r['track']}): {r['stability_reason']}"
            + ("" if r["stable_off"] else f"; controller off: {r['stability_reason_off']}")
            for i, step in enumerate(acceptance.steps) for r in step.unstable]


def acceptance_document(acceptance: Acceptance) -> dict[str, Any]:
    """JSON-ready numbers of the acceptance."""
    return {"passed": acceptance.passed, "binding": {name: acceptance.binding(name) for name in CHANNELS},
            "monte_carlo": [quantile_summary(step) for step in acceptance.steps],
            "calibration": calibration_summary(acceptance.calibration)}


def write_acceptance(acceptance: Acceptance, folder: str | Path) -> list[Path]:
    """acceptance.md and the last Monte Carlo's table and figure (monte_carlo/campaign.*) in ``folder``."""
    folder = Path(folder)
    unstable = unstable_lines(acceptance)
    text = "\n".join([
        "# Design acceptance", "", gates_table(acceptance), "",
        "## Gate (c): the nonlinear Monte Carlo", "", _monte_carlo_settings(acceptance, Path(folder)), "",
        criterion_text(acceptance.monte_carlo.table.spec.duration_s), "",
        monte_carlo_table(acceptance), "",
        *(["Unstable samples:", "", *unstable, ""] if unstable else ["Every sample of the last run is stable.", ""]),
        "## Calibration of the stability criterion", "", *calibration_lines(acceptance.calibration),
    ])
    paths = [write_text(folder / "acceptance.md", text)]
    (folder / "monte_carlo").mkdir(parents=True, exist_ok=True)
    paths += write_campaign(acceptance.monte_carlo.table, folder / "monte_carlo")
    return paths
