"""The main job behind ``sprayboom run --out DIR``: build, identify, design, validate.

Writes into DIR:

* ``fmus/fmi2/``, ``fmus/fmi3/``: all four FMUs (BoomController with the new design) and
  ``BoomSuspension.ssp`` of each FMI version; ``BoomSuspension.ssp``: the FMI 2 variant (the one
  libcosim and fmpy's SSP simulator load);
* ``identified_model.json``, ``identification.png`` (Fig. 2), ``identification.md``;
* ``design.json`` (the design file of ``build_fmu.py --controller``), ``robustness_*.png``
  (Fig. 4), ``sensitivity.png``, ``design.md``;
* ``validation_rough.png``, ``validation_smooth.png`` (Fig. 5);
* ``summary.json`` and ``summary.md`` with the tables.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from controller.design import (DesignSettings, design_controller, design_summary, design_table, iteration_tables,
                               plot_design)
from controller.identify import CHANNELS, IdentificationSettings, identify, summary_table, write_identification
from cosim.tracks import BUILTIN_TRACKS
from cosim.validation import SETTLE_S, comparison_table, compare, plot_tips, run_all, standard_runs
from fmubuild.build import build_fixed_models, build_model
from fmubuild.cli import write_system_files
from fmubuild.controller_design import write_design


def _log(stage: str, message: str, start: float) -> None:
    print(f"[{stage}] {message} ({time.perf_counter() - start:.1f} s)", flush=True)


def run_main_job(out_dir: str | Path, identification: IdentificationSettings = IdentificationSettings(),
                 design: DesignSettings = DesignSettings(), duration_s: float = 60.0, variants: bool = True,
                 progress: bool | None = None) -> dict[str, Any]:
    """Run every stage; returns the summary (also written as summary.json)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmus = out / "fmus"
    begin = time.perf_counter()

    start = time.perf_counter()
    build_fixed_models(fmus)
    _log("build", f"Track, Tractor, BoomPlant (FMI 2 and 3) in {fmus}", start)

    start = time.perf_counter()
    ident = identify(fmus / "fmi2" / "BoomPlant.fmu", identification, progress=progress)
    write_identification(ident, out)
    _log("identify", "identified_model.json, identification.png, identification.md", start)

    start = time.perf_counter()
    result = design_controller(ident, design)
    design_path = write_design(out / "design.json", result.document)
    plot_design(result, out)
    (out / "design.md").write_text(f"# Design\n\n{design_table(result)}\n\n{iteration_tables(result)}\n",
                                   encoding="utf-8")
    build_model("BoomController", fmus, controller_design=design_path)
    write_system_files(fmus, (2, 3))
    shutil.copy(fmus / "fmi2" / "BoomSuspension.ssp", out / "BoomSuspension.ssp")
    _log("design", f"design.json ({result.controller.order} states), BoomController FMUs, BoomSuspension.ssp", start)

    start = time.perf_counter()
    specs = standard_runs(duration_s, variants)
    runs = run_all(fmus, specs, progress=progress)
    comparisons = compare([m for m, _ in runs])
    by_spec = {(s.track, s.variant, s.enabled): r for s, (_, r) in zip(specs, runs)}
    for track in (2, 1):
        name = BUILTIN_TRACKS[track].name
        plot_tips(by_spec[(track, "nominal", False)], by_spec[(track, "nominal", True)], out / f"validation_{name}.png",
                  f"Boom tip displacement, {name} track, controller off and on")
    _log("validate", f"{len(runs)} runs of {duration_s:g} s on the nonlinear plant", start)

    summary = {
        "identification": {
            name: {"order": ident.channel(name).fit.order, "fit_error": ident.channel(name).fit.fit_error,
                   "poles_hz": sorted(abs(p) / 6.283185307179586 for p in ident.channel(name).fit.poles),
                   "spread_median": ident.channel(name).spread_median()}
            for name in CHANNELS},
        "decoupling_ratio_median_0.3_5_hz": ident.decoupling_ratio((0.3, 5.0)),
        "design": design_summary(result),
        "validation": [{"track": c.track, "variant": c.variant, "reduction": list(c.reduction),
                        "reduction_both_tips": c.reduction_mean, "off": asdict(c.off), "on": asdict(c.on)}
                       for c in comparisons],
        "settings": {"identification": asdict(identification), "design": asdict(design), "duration_s": duration_s},
        "wall_s": time.perf_counter() - begin,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n", encoding="utf-8")
    rough = next(c for c in comparisons if c.track == "rough" and c.variant == "nominal")
    text = [
        "# sprayboom main job",
        "",
        f"Tip RMS reduction on the rough track at {rough.off.speed_m_s * 3.6:.0f} km/h: "
        f"{rough.reduction[0]:.2f} (left), {rough.reduction[1]:.2f} (right), {rough.reduction_mean:.2f} both tips "
        f"(the paper: almost 3; {'reached' if min(rough.reduction) >= 3.0 else 'not reached'} here). "
        f"Robustness check of the design: {result.translation.iteration.check.verdict} (translation), "
        f"{result.rotation.iteration.check.verdict} (rotation); `sprayboom tradeoff` shows what lower betas give.",
        "",
        "## Identification",
        "",
        summary_table(ident),
        "",
        "## Design",
        "",
        design_table(result),
        "",
        "## Validation on the nonlinear plant",
        "",
        f"{duration_s:g} s per run; tip RMS and peak about the run's mean after {SETTLE_S:g} s; 'mean' is the static "
        "offset of the boom, which the accelerometer feedback does not act on.",
        "",
        comparison_table(comparisons),
        "",
        f"Wall time {summary['wall_s']:.0f} s.",
        "",
    ]
    (out / "summary.md").write_text("\n".join(text), encoding="utf-8")
    print("\n".join(text[2:3] + text[-6:-3]))
    return summary
