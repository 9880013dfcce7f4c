"""The main job behind ``sprayboom run --out DIR``: build, identify, design through the three
gates, validate, with and without the friction compensation.

Two controllers are designed by the same pipeline: one on the plant as it is (the paper's), one
with the friction compensation in front of the plant (identified through it, the dead band
measured on the rig). Each passes gates (a) and (b) in its beta iteration and gate (c), the
nonlinear Monte Carlo, on the campaign engine (:mod:`sprayboom.studies.acceptance`); each is validated on
the built-in tracks and the plant variants. The compensated one ships only if it passes all
three gates and beats the other on the smooth track and in the Monte Carlo's median reduction
(the decision of the design-gates issue); otherwise the one without ships.

Writes into DIR:

* ``fmus/fmi2/``, ``fmus/fmi3/``: all four FMUs (BoomController with the shipped design) and
  ``BoomSuspension.ssp`` of each FMI version; ``BoomSuspension.ssp``: the FMI 2 variant (the one
  libcosim and fmpy's SSP simulator load);
* ``identified_model.json``, ``identification.png`` (Fig. 2), ``identification.md``: the plant's;
* ``design.json`` (the shipped design file, for ``build_fmu.py --controller``), ``design.md``,
  ``robustness_*.png`` (Fig. 4), ``sensitivity.png``, ``monte_carlo.*``: the shipped design's;
* ``variants/<with|without>_compensation/``: each variant's design, reports, Monte Carlo and
  (with compensation) identification; ``variants/calibration/``: the designs and campaign specs
  of the stability criterion's calibration controls;
* ``validation_rough.png``, ``validation_smooth.png`` (Fig. 5) of the shipped design;
* ``summary.json`` and ``summary.md`` with the tables of both variants.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from sprayboom.common.progress import Progress
from sprayboom.controller.design import DesignSettings, design_controllers
from sprayboom.cosim.cluster import cluster_client
from sprayboom.fmubuild.build import build_all, build_model, design_file_models
from sprayboom.fmubuild.design_file import write_design_file
from sprayboom.fmubuild.platforms import default_platforms
from sprayboom.fmubuild.variables import discover_models
from sprayboom.identification.identify import IdentificationSettings, identify, identify_compensated
from sprayboom.models.suspension import SYSTEM_FILE, write_system_files
from sprayboom.models.tracks import BUILTIN_TRACKS
from sprayboom.reporting.acceptance import acceptance_document, write_acceptance
from sprayboom.reporting.design import write_design_report
from sprayboom.reporting.files import output_folder, save_figure, write_json, write_text
from sprayboom.reporting.identification import write_identification
from sprayboom.reporting.summary import summary_document, summary_markdown
from sprayboom.reporting.validation import tips_figure
from sprayboom.studies.acceptance import Acceptance, MonteCarloSettings, controller_fmus, gate_c, plant_parameter_box
from sprayboom.studies.design_variant import VARIANTS, DesignVariant, choose_shipped
from sprayboom.studies.dose import compare_dose
from sprayboom.studies.isolation import isolation_bound
from sprayboom.studies.validation import compare, run_all, standard_runs

def run_main_job(out_dir: str | Path, identification: IdentificationSettings = IdentificationSettings(),
                 design: DesignSettings = DesignSettings(), duration_s: float = 60.0, variants: bool = True,
                 monte_carlo: MonteCarloSettings = MonteCarloSettings(), progress: Progress | None = None,
                 workers: int | None = None) -> dict[str, Any]:
    """Run every stage; returns the summary (also written as summary.json).

    Parameters
    ----------
    out_dir : output folder (module docstring)
    identification, design, monte_carlo : the settings of the stages
    duration_s : length of each validation run [s]
    variants : also validate on the plant variants
    progress : where the stages report (default: stderr, live on a terminal)
    workers : local dask workers for the experiments, the Monte Carlo and the validation runs
    """
    progress = progress or Progress()
    bars = progress.bars
    out = output_folder(out_dir)
    fmus = out / "fmus"
    begin = time.perf_counter()

    with progress.stage("build") as stage:
        takes_design = design_file_models()  # built once the design exists
        fixed = [m for m in discover_models() if m not in takes_design]
        platforms = default_platforms()[0]  # what ships: every platform whose compiler is installed here
        stage.note(f"{', '.join(fixed)}, FMI 2 and 3, for {', '.join(p.name for p in platforms)}")
        build_all(fmus, models=fixed, platforms=platforms)
        stage.summary = f"{', '.join(fixed)} (FMI 2 and 3) in {fmus}"
    plant = fmus / "fmi2" / "BoomPlant.fmu"

    with cluster_client(None, workers) as client:
        with progress.stage("identify") as stage:
            stage.note("the plant: 4 periodic excitations x 2 modes")
            idents = {"without_compensation": identify(plant, identification, progress=bars, client=client)}
            write_identification(idents["without_compensation"], out)
            folder = out / "variants" / "with_compensation"
            stage.note("the dead band, then the plant behind the friction compensation")
            idents["with_compensation"] = identify_compensated(  # safe over gate (c)'s box
                plant, folder / "rig", identification, progress=bars, client=client, box=plant_parameter_box())
            write_identification(idents["with_compensation"], folder)
            deadband, inverse = idents["with_compensation"].deadband, idents["with_compensation"].compensation
            stage.summary = (f"the plant, and the plant behind the friction compensation (dead band "
                             f"{deadband.extend_m * 1e3:.2f} mm extending, {deadband.retract_m * 1e3:.2f} mm retracting; "
                             f"inverted: the box's smallest, {inverse.deadband_extend * 1e3:.2f} and "
                             f"{inverse.deadband_retract * 1e3:.2f} mm)")

        with progress.stage("design") as stage:
            stage.note(f"{2 * len(idents)} beta iterations (both channels of both variants) on the cluster")
            designs = design_controllers(idents, design, client)
            candidates = {key: (idents[key], designs[key]) for key in idents}
            stage.summary = "; ".join(
                f"{VARIANTS[key]}: beta {c.translation.iteration.beta:.3g} / {c.rotation.iteration.beta:.3g} after "
                f"gates (a), (b)" for key, (_, c) in candidates.items())

        with progress.stage("gate (c)") as stage:
            acceptances = gate_c(candidates, fmus, out / "variants", design, monte_carlo, client, bars, stage.note,
                                 VARIANTS)
            controls = next(iter(acceptances.values())).calibration
            stage.summary = "; ".join(
                f"{VARIANTS[key]}: beta {acc.design.translation.iteration.beta:.3g} / "
                f"{acc.design.rotation.iteration.beta:.3g}, {acc.monte_carlo.table.stable_count}/"
                f"{len(acc.monte_carlo.table.rows)} stable after {len(acc.steps)} Monte Carlo(s)"
                for key, acc in acceptances.items()) + (
                f"; calibration: {sum(c.passed for c in controls)} of {len(controls)} controls as expected"
                if controls else "")

        with progress.stage("validate") as stage:
            folders = {key: fmus_for(fmus, acc, out / "variants" / key) for key, acc in acceptances.items()}
            specs = standard_runs(duration_s, variants)
            off_specs, on_specs = [s for s in specs if not s.enabled], [s for s in specs if s.enabled]
            stage.note(f"{len(off_specs)} runs with the controller off")
            # switched off, a controller outputs zero whatever its matrices: these runs serve both
            off_runs = run_all(folders["without_compensation"], off_specs, progress=bars, client=client)
            off_by = _by_track(off_specs, off_runs)
            results: dict[str, DesignVariant] = {}
            on_by: dict[str, dict[tuple[str, str], Any]] = {}
            nominal_off = [(m, r) for s, (m, r) in zip(off_specs, off_runs) if s.variant == "nominal"]
            nominal_on = [s for s in on_specs if s.variant == "nominal"]
            for key, acc in acceptances.items():
                stage.note(f"{len(on_specs)} runs {VARIANTS[key]}")
                on_runs = run_all(folders[key], on_specs, progress=bars, client=client)
                nominal_results = _by_track(on_specs, on_runs)
                first, first_dose = (), ()
                if acc.first is not None and len(acc.steps) > 1:  # what gate (c)'s raise of beta cost
                    from_first = fmus_for(fmus, Acceptance(acc.first, acc.steps[:1]),
                                          out / "variants" / key / "gates_a_b")
                    first_runs = run_all(from_first, nominal_on, progress=bars, client=client)
                    first = tuple(compare(nominal_off + first_runs))
                    first_dose = _dose(off_by, _by_track(nominal_on, first_runs))
                results[key] = DesignVariant(key, idents[key], acc, tuple(compare(off_runs + on_runs)),
                                             out / "variants" / key / "design.json", first,
                                             _dose(off_by, nominal_results), first_dose)
                on_by[key] = nominal_results
            stage.summary = f"{len(off_runs) + 2 * len(on_specs)} runs of {duration_s:g} s on the nonlinear plant"

    with progress.stage("report") as stage:
        shipped, reason = choose_shipped(results)
        chosen = results[shipped]
        shutil.copy(chosen.design_path, out / "design.json")
        for model in takes_design:
            build_model(model, fmus, design_file=out / "design.json", platforms=platforms)
        write_system_files(fmus, (2, 3))
        shutil.copy(fmus / "fmi2" / SYSTEM_FILE, out / SYSTEM_FILE)
        for key, variant in results.items():
            folder = out / "variants" / key
            write_design_report(variant.acceptance.design, folder)
            write_acceptance(variant.acceptance, folder)
            if variant.first_comparisons:  # the design at the betas of gates (a) and (b), its iteration
                write_design_report(variant.acceptance.first, folder / "gates_a_b")
        write_design_report(chosen.acceptance.design, out)
        write_acceptance(chosen.acceptance, out)
        for track in (2, 1):
            name = BUILTIN_TRACKS[track].name
            save_figure(tips_figure(off_by[(name, "nominal")], on_by[shipped][(name, "nominal")],
                                    f"Boom tip displacement, {name} track, controller off and on ({chosen.label})",
                                    BUILTIN_TRACKS[track].speed_m_s),
                        out / f"validation_{name}.png")
        bound = isolation_bound(off_by[("rough", "nominal")], design.band_hz)
        wall = time.perf_counter() - begin
        summary = summary_document(results, shipped, reason, bound, identification, design, monte_carlo,
                                   duration_s, wall)
        write_json(out / "summary.json", summary)
        text = summary_markdown(results, shipped, reason, bound, duration_s, wall)
        write_text(out / "summary.md", text)
        stage.summary = f"summary.md, summary.json, design.json, figures, fmus/, variants/ in {out}"
    print(text.split("\n")[2])
    return summary


def _dose(off_by: dict, on_by: dict) -> tuple:
    """The spray deposit of the nominal rough and smooth runs, controller off against on."""
    return tuple((BUILTIN_TRACKS[t].name, compare_dose(off_by[(BUILTIN_TRACKS[t].name, "nominal")],
                                                        on_by[(BUILTIN_TRACKS[t].name, "nominal")],
                                                        BUILTIN_TRACKS[t].speed_m_s)) for t in (2, 1))


def _by_track(specs: Any, runs: Any) -> dict[tuple[str, str], Any]:
    """The recorded runs by (track name, plant variant)."""
    return {(BUILTIN_TRACKS[s.track].name, s.variant): r for s, (_, r) in zip(specs, runs)}


def fmus_for(fixed_fmus: Path, acceptance: Acceptance, folder: Path) -> Path:
    """``folder/fmus``: the fixed FMUs (FMI 2) and the variant's controller; writes the variant's
    design.json beside it, its provenance telling how the three gates judged it."""
    folder.mkdir(parents=True, exist_ok=True)
    design_file = acceptance.design.design_file
    provenance = {**design_file.provenance, "variant": folder.name, "acceptance": acceptance_document(acceptance)}
    design_path = write_design_file(folder / "design.json", replace(design_file, provenance=provenance))
    return controller_fmus(fixed_fmus, design_path, folder / "fmus")

