"""The performance/robustness trade-off of the design, judged on the nonlinear plant.

``sprayboom tradeoff --out DIR`` identifies the plant once, then designs the controller at a
list of fixed betas (the same beta for both channels) next to the beta iteration's own design,
and runs each on the nonlinear plant (rough track, controller off and on, and the plant
variants). For every design it gives what the paper's robustness check says (verdict, largest
trend of ``|Delta_M| |T|``) next to what the nonlinear plant does (tip RMS reduction, stability
on every variant); :mod:`sprayboom.reporting.tradeoff` writes ``tradeoff.md``, ``tradeoff.json`` and
``tradeoff.png``.

It answers the question the main job's numbers raise: how much tip reduction the robustness
rule costs, and whether designs the rule rejects are in fact unstable on the plant (the
small-gain check is sufficient, not necessary, for stability).
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from sprayboom.common.errors import StudyError
from sprayboom.controller.design import CHANNELS, DesignSettings, SuspensionController, design_controller
from sprayboom.fmubuild.build import build_all, build_model, design_file_models
from sprayboom.fmubuild.design_file import write_design_file
from sprayboom.fmubuild.variables import discover_models
from sprayboom.identification.identify import IdentificationSettings, identify
from sprayboom.studies.validation import RunMetrics, RunSpec, compare, run_all, standard_runs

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


def _row(label: str, design: SuspensionController, fmu_dir: Path, off: list[tuple[RunMetrics, np.ndarray]],
         duration_s: float, variants: bool) -> TradeoffRow:
    """Validate one design, built into ``fmu_dir``, against the controller-off runs ``off``."""
    on = run_all(fmu_dir, _rough_runs(duration_s, variants, True))
    comparisons = compare(off + on)
    nominal = next(c for c in comparisons if c.variant == "nominal")
    others = [min(c.reduction) for c in comparisons if c.variant != "nominal"]
    iterations = [design.channel(name).iteration for name in CHANNELS]
    return TradeoffRow(label, tuple(it.beta for it in iterations), tuple(it.check.verdict for it in iterations),
                       tuple(it.check.max_trend for it in iterations), design.controller.order,
                       nominal.reduction, nominal.reduction_mean, min(others) if others else float("nan"),
                       all(c.stable for c in comparisons), max(c.on.rod_max for c in comparisons))


def beta_tradeoff(work_dir: str | Path, betas: Sequence[float] = DEFAULT_BETAS,
                  identification: IdentificationSettings = IdentificationSettings(),
                  design: DesignSettings = DesignSettings(), duration_s: float = 60.0,
                  variants: bool = True, on_row: Callable[[TradeoffRow, float], None] | None = None,
                  note: Callable[[str], None] | None = None) -> list[TradeoffRow]:
    """Designs at ``betas`` and the iterated one, each validated on the nonlinear plant.

    Parameters
    ----------
    work_dir : folder for the FMUs, one sub-folder per design
    betas : fixed betas [-], each used for both channels
    identification, design : settings of the identification and of every design (their
        ``beta`` field is replaced)
    duration_s : length of each validation run [s]
    variants : also run the plant variants of :data:`sprayboom.studies.validation.PLANT_VARIANTS`
    on_row : called with each row and the seconds since the start, as soon as it is done
    note : hears what is being done (the identification, each design and its validation)

    Returns
    -------
    list of TradeoffRow
        The beta iteration's design first, then one per beta.
    """
    if not betas or any(not (b > 0 and np.isfinite(b)) for b in betas):
        raise StudyError(f"betas must be finite numbers > 0, got {list(betas)!r}")
    out = Path(work_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = note or (lambda text: None)
    begin = time.perf_counter()
    base = out / "fmus"
    takes_design = design_file_models()
    build_all(base, (2,), models=[m for m in discover_models() if m not in takes_design])
    say("identifying the plant")
    ident = identify(base / "fmi2" / "BoomPlant.fmu", identification)
    off: list[tuple[RunMetrics, np.ndarray]] = []
    cases = [("beta iteration", replace(design, beta=None))]
    cases += [(f"beta {b:g}", replace(design, beta=(float(b), float(b)))) for b in betas]
    rows = []
    for i, (label, settings) in enumerate(cases):
        folder = out / f"design_{i}" / "fmus"
        shutil.rmtree(folder.parent, ignore_errors=True)
        shutil.copytree(base, folder)
        say(f"{label}: designing")
        result = design_controller(ident, settings, say)
        design_path = write_design_file(folder.parent / "design.json", result.design_file)
        for model in takes_design:
            build_model(model, folder, (2,), design_file=design_path)
        say(f"{label}: validating on the nonlinear plant")
        if not off:  # switched off, a controller outputs zero whatever its matrices: run these once
            off = run_all(folder, _rough_runs(duration_s, variants, False))
        rows.append(_row(label, result, folder, off, duration_s, variants))
        if on_row:
            on_row(rows[-1], time.perf_counter() - begin)
    return rows
