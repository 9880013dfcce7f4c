"""Gate (c) of the design acceptance, and the beta per channel that passes all three gates.

The maintainers' decision of 2026-12-15 (DESIGN.md), fixed before any result was seen:

* gate (a), the paper's robustness check, and gate (b), the margins, act inside the beta
  iteration (:func:`sprayboom.controller.design.design_controller`): per channel the smallest beta that
  passes both, by bisection;
* gate (c) is a nonlinear Monte Carlo on the campaign engine (:mod:`sprayboom.studies.campaign`): at least
  40 samples at a fixed seed over the box below, each run with the controller off and on; every
  sample must be stable by the criterion of :mod:`sprayboom.studies.stability` (the decision of
  2026-12-21: 600 s runs judged in 30 s windows after 10 s). If one is not, both betas are
  raised by ``beta_step`` (1.25, fixed beforehand: four steps double beta) and the Monte Carlo
  runs again on the same samples, until it passes or ``max_steps`` is reached. The gate that
  binds is then (c) for both channels; otherwise whichever of (a) and (b) turned down the
  largest beta below the chosen one.

How it runs (:func:`gate_c`): the controller-off run of a sample does not depend on the design,
so it runs once per sample and serves every beta step of every variant (the variants share the
box, the seed and so the samples); the controller-on runs of one step of every variant still
judged, and in the first step the calibration controls of the criterion
(:mod:`sprayboom.studies.calibration`), are in flight together on the cluster; a run stops as soon as its
verdict is certain.

The box (``Component.variable``: range; the issue's box, and for the friction parameters that
the plant-realism work added, their stated ranges):

=================================  ===================  =========================================
BoomPlant.F_coulomb                x0.25 - x2           the issue's box
BoomPlant.EI_arm                   -20 % - +20 %        the issue's box (arm stiffness)
BoomPlant.m_frame, J_frame, m_arm  -20 % - +20 %        the issue's box (boom and arm masses)
BoomPlant.c_viscous                x0.3 - x3            the issue's box
BoomPlant.beta_oil                 0.3 - 1 GPa          the issue's box
BoomPlant.f_valve                  6 - 10 Hz            the issue's box
BoomPlant.Kp                       -30 % - +30 %        the issue's box
BoomPlant.static_ratio             1.1 - 1.8            breakaway 10-80 % above Coulomb, the range
                                                        reported for elastomer seals (ours: 1.4)
BoomPlant.mu_seal                  0.05 - 0.3           the range its source states
BoomPlant.x_presliding_seal        0.05 - 0.3 mm        "tens to hundreds of micrometres"
BoomPlant.x_presliding_guide       25 - 100 um          x0.5 - x2 of the stated 50 um
BoomPlant.v_stribeck               5 - 20 mm/s          x0.5 - x2 of the stated 10 mm/s
speed                              3 - 10 km/h          the issue's box
=================================  ===================  =========================================

Tracks, cycled through the samples: the built-in rough and smooth ones and ISO 8608 classes B, C
and D with per-sample seeds. The ranges are sampled as one Latin hypercube.

Each Monte Carlo leaves its design (``<label>.json``) and its campaign spec (``<label>.toml``)
in the work folder, so that ``sprayboom campaign <label>.toml --out DIR`` runs it again, row for
row, or with other settings (longer runs, more samples).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from sprayboom.common.errors import StudyError
from sprayboom.cosim.cluster import cluster_client
from sprayboom.controller.design import CHANNELS, DesignSettings, SuspensionController, design_controller
from sprayboom.controller.beta_iteration import BETA_MAX
from sprayboom.fmubuild.build import build_model, design_file_models
from sprayboom.fmubuild.design_file import DesignFile, write_design_file
from sprayboom.identification.identify import Identification
from sprayboom.models.suspension import COMPONENTS
from sprayboom.plant.parameters import default_parameters
from sprayboom.studies.calibration import ControlResult, control_designs, judge_control, loop_gain_margin, off_control
from sprayboom.studies.campaign import (CampaignFmus, CampaignRun, CampaignSpec, CampaignTable, read_campaign_fmus,
                                        run_campaigns, run_off_runs, sample_plan, write_campaign_spec)
from sprayboom.studies.stability import GATE_C_RUN_S

MONTE_CARLO_TRACKS = ("rough", "smooth", "ISO-B", "ISO-C", "ISO-D")
KMH = 1.0 / 3.6

#: Scale factors (low, high) of the box's parameters on their defaults.
SCALED = {"F_coulomb": (0.25, 2.0), "EI_arm": (0.8, 1.2), "m_frame": (0.8, 1.2), "J_frame": (0.8, 1.2),
          "m_arm": (0.8, 1.2), "c_viscous": (0.3, 3.0), "Kp": (0.7, 1.3), "x_presliding_guide": (0.5, 2.0),
          "v_stribeck": (0.5, 2.0)}
#: Ranges (low, high) of the box's parameters in their units.
ABSOLUTE = {"beta_oil": (0.3e9, 1.0e9), "f_valve": (6.0, 10.0), "static_ratio": (1.1, 1.8),
            "mu_seal": (0.05, 0.3), "x_presliding_seal": (5e-5, 3e-4)}


def plant_box(parameters: Mapping[str, Any] | None = None, speed_kmh: tuple[float, float] = (3.0, 10.0)
              ) -> dict[str, tuple[float, float]]:
    """The Monte Carlo's ranges (module docstring) about ``parameters`` (default: the plant's
    defaults), as campaign ``[ranges]``: ``"BoomPlant.<name>"`` and ``"speed"`` [m/s]."""
    p = {**default_parameters(), **dict(parameters or {})}
    box = {f"BoomPlant.{name}": (lo * p[name], hi * p[name]) for name, (lo, hi) in SCALED.items()}
    box.update({f"BoomPlant.{name}": r for name, r in ABSOLUTE.items()})
    box["speed"] = (speed_kmh[0] * KMH, speed_kmh[1] * KMH)
    return box


def plant_parameter_box(parameters: Mapping[str, Any] | None = None) -> dict[str, tuple[float, float]]:
    """:func:`plant_box`'s ranges of the plant's own parameters, by parameter name (no speed):
    the box the friction compensation must be safe over."""
    return {name.split(".", 1)[1]: r for name, r in plant_box(parameters).items() if name.startswith("BoomPlant.")}


@dataclass(frozen=True)
class MonteCarloSettings:
    """Gate (c)'s numbers (module docstring).

    samples, seed : at least 40 samples at a fixed seed
    duration_s : each run [s] (600 s, the decision of 2026-12-21)
    tracks : cycled through the samples
    speed_kmh : the speed range [km/h]
    beta_step : factor on both betas after a failed Monte Carlo
    max_steps : raises of beta before the gate is declared failed (6: beta x3.8)
    workers : local dask workers when no client is given (default: the CPU count)
    calibrate : run the criterion's calibration controls beside the first Monte Carlo
    early_stop : end a controller-on run as soon as its verdict is certain (unstable)
    """

    samples: int = 40
    seed: int = 2026
    duration_s: float = GATE_C_RUN_S
    tracks: tuple[str, ...] = MONTE_CARLO_TRACKS
    speed_kmh: tuple[float, float] = (3.0, 10.0)
    beta_step: float = 1.25
    max_steps: int = 6
    workers: int | None = None
    calibrate: bool = True
    early_stop: bool = True

    def __post_init__(self) -> None:
        if self.samples < 1 or self.beta_step <= 1.0 or self.max_steps < 0:
            raise StudyError(f"Monte Carlo settings need samples >= 1, beta_step > 1, max_steps >= 0; got "
                             f"{self.samples}, {self.beta_step}, {self.max_steps}")

    def spec(self, design: str | Path, parameters: Mapping[str, Any] | None = None) -> CampaignSpec:
        return CampaignSpec(samples=self.samples, seed=self.seed, duration_s=self.duration_s, design=design,
                            tracks=self.tracks, ranges=plant_box(parameters, self.speed_kmh),
                            source="the design gate (c)")


@dataclass(frozen=True)
class MonteCarloStep:
    """One Monte Carlo of gate (c): the betas it judged and its table."""

    betas: tuple[float, float]
    table: CampaignTable

    @property
    def passed(self) -> bool:
        return self.table.stable_count == len(self.table.rows)

    @property
    def spec_file(self) -> Path:
        """The campaign spec :func:`gate_c` wrote beside the design: ``sprayboom campaign`` reruns it."""
        return Path(self.table.spec.design).with_suffix(".toml")

    @property
    def unstable(self) -> list[Mapping[str, Any]]:
        return [r for r in self.table.rows if not r["stable"]]

    @property
    def unstable_without_control(self) -> int:
        """Samples whose controller-off run the criterion calls unstable (a negative control of
        the criterion: no controller can be blamed for those)."""
        return sum(1 for r in self.table.rows if not r["stable_off"])

    @property
    def stopped_early(self) -> int:
        """Controller-on runs that stopped before their end (their verdict was certain)."""
        return sum(1 for r in self.table.rows if not r["error"] and r["judged_s"] < self.table.spec.duration_s - 1e-9)


@dataclass(frozen=True)
class Acceptance:
    """A design that passed gates (a) and (b), and gate (c)'s verdict on it.

    ``design``: the final design; ``steps``: every Monte Carlo, in order; ``passed``: the last one
    passed (every sample stable); ``first``: the design at the betas of gates (a) and (b), the
    first that gate (c) judged (the same as ``design`` when it passed at once);
    ``calibration``: the criterion's calibration controls, run beside the first Monte Carlo.
    """

    design: SuspensionController
    steps: tuple[MonteCarloStep, ...]
    first: SuspensionController | None = None
    calibration: tuple[ControlResult, ...] = ()

    @property
    def passed(self) -> bool:
        return self.steps[-1].passed

    @property
    def monte_carlo(self) -> MonteCarloStep:
        return self.steps[-1]

    def binding_ab(self, channel: str) -> str:
        """The gate of (a) and (b) that set the first beta of the channel: "a", "b" or "beta_min"."""
        return (self.first or self.design).channel(channel).iteration.binding

    def binding(self, channel: str) -> str:
        """The gate that sets the channel's beta: "a", "b", "c" or "beta_min"; "c (failed)" if
        the Monte Carlo never passed."""
        if not self.passed:
            return "c (failed)"
        if len(self.steps) > 1:
            return "c"
        return self.design.channel(channel).iteration.binding


def controller_fmus(fixed_fmus: Path, design_path: Path, folder: Path) -> Path:
    """``folder`` (emptied first): the fixed FMUs (FMI 2) beside the models that take a design
    file (the controller), built with ``design_path``."""
    takes_design = design_file_models()
    shutil.rmtree(folder, ignore_errors=True)
    (folder / "fmi2").mkdir(parents=True)
    for model in COMPONENTS:
        if model not in takes_design:
            shutil.copy(fixed_fmus / "fmi2" / f"{model}.fmu", folder / "fmi2" / f"{model}.fmu")
    for model in takes_design:
        build_model(model, folder, (2,), design_file=design_path)
    return folder


def prepare_campaign(design: DesignFile, fixed_fmus: str | Path, work_dir: str | Path, settings: MonteCarloSettings,
                     parameters: Mapping[str, Any] | None, label: str) -> tuple[CampaignSpec, CampaignFmus]:
    """Gate (c)'s campaign of one design: its design file (``<label>.json``), its FMUs
    (``<label>/``, the controller built with it) and its spec (``<label>.toml``, which
    ``sprayboom campaign`` runs again, row for row) in ``work_dir``."""
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    design_path = write_design_file(work / f"{label}.json", design)
    folder = controller_fmus(Path(fixed_fmus), design_path, work / label)
    spec = settings.spec(design_path, parameters)
    write_campaign_spec(spec, design_path.with_suffix(".toml"))  # MonteCarloStep.spec_file
    return spec, read_campaign_fmus(folder, design_path)


def _raise_on_errors(table: CampaignTable, what: str) -> None:
    if table.failed_count:
        first = next(r for r in table.rows if r["error"])
        raise StudyError(f"gate (c), {what}: {table.failed_count} of {len(table.rows)} Monte Carlo samples could not "
                         f"run; sample {first['sample']}: {first['error']}")


def _raised(ident: Identification, settings: DesignSettings, betas: tuple[float, ...], step: float
            ) -> SuspensionController:
    """The design at both betas raised by ``step`` that passes gates (a) and (b) again."""
    raised = tuple(b * step for b in betas)
    stepped = design_controller(ident, replace(settings, beta=raised))
    # a fixed beta is reported by gates (a) and (b), not iterated: it must pass them too
    while not all(stepped.channel(n).iteration.rows[0].accepted for n in CHANNELS):
        if max(raised) > BETA_MAX:  # the beta iteration's own bound: a search upwards must end too
            raise StudyError(f"gate (c): no beta up to {BETA_MAX:g} passes gates (a) and (b) again "
                             f"(last tried {raised[0]:.3g} / {raised[1]:.3g})")
        raised = tuple(b * step for b in raised)
        stepped = design_controller(ident, replace(settings, beta=raised))
    return stepped


def _same_samples(specs: Sequence[CampaignSpec]) -> bool:
    plans = [[(s.track, s.speed_m_s, tuple(sorted(s.values.items())), s.seed) for s in sample_plan(spec)]
             for spec in specs]
    return all(p == plans[0] for p in plans) and len({(s.duration_s, s.step_s) for s in specs}) == 1


def gate_c(candidates: Mapping[str, tuple[Identification, SuspensionController]], fixed_fmus: str | Path,
           work_dir: str | Path, settings: DesignSettings = DesignSettings(),
           monte: MonteCarloSettings = MonteCarloSettings(), client: Any = None, progress: bool | None = None,
           note: Callable[[str], None] | None = None, labels: Mapping[str, str] | None = None
           ) -> dict[str, Acceptance]:
    """Gate (c) for every variant: the design that passes gates (a), (b) and (c) (module docstring).

    Parameters
    ----------
    candidates : variant key -> (its identification, its design at the betas of gates (a) and
        (b), :func:`sprayboom.controller.design.design_controller`); the calibration's gain-margin control
        uses the variant ``"without_compensation"``
    fixed_fmus : folder with ``fmi2/`` FMUs of the plant, track and tractor
    work_dir : folder for each variant's Monte Carlo designs, FMUs and specs (``<key>/gate_c/``)
        and the calibration's (``calibration/``)
    settings : the design settings the candidates were made with (beta None)
    monte : gate (c)'s settings
    client : a dask Client (None: one local cluster for all its runs)
    progress : the runs' progress bar (None: only on a terminal)
    note : hears what is being done
    labels : variant key -> its name in words

    Raises
    ------
    StudyError
        A sample could not run at all (an FMU refused a value of the box): the box, not the
        design, is wrong.
    """
    if settings.beta is not None:
        raise StudyError("gate (c) iterates beta: give DesignSettings with beta = None")
    if client is None:  # one local cluster for the off runs and every beta step (none for one worker)
        with cluster_client(None, monte.workers) as local:
            if local is not None:
                return gate_c(candidates, fixed_fmus, work_dir, settings, monte, local, progress, note, labels)
    say = note or (lambda text: None)
    labels = labels or {key: key for key in candidates}
    work = Path(work_dir)
    designs = {key: design for key, (_, design) in candidates.items()}
    prepared = {key: prepare_campaign(d.design_file, fixed_fmus, work / key / "gate_c", monte,
                                      candidates[key][0].plant_parameters, "gate_c_step_0")
                for key, d in designs.items()}
    shared = _same_samples([spec for spec, _ in prepared.values()])
    first_key = next(iter(prepared))
    say(f"gate (c): {monte.samples} runs of {monte.duration_s:g} s with the controller off"
        + ("" if shared else " per variant"))
    off_runs = {key: run_off_runs(spec, fmus, client, workers=monte.workers, progress=progress)
                for key, (spec, fmus) in (prepared.items() if not shared else [(first_key, prepared[first_key])])}
    off_of = {key: off_runs[key if key in off_runs else first_key] for key in prepared}

    controls = []
    if monte.calibrate:
        margin = loop_gain_margin([designs["without_compensation"].channel(n).synthesis.margins for n in CHANNELS]) \
            if "without_compensation" in designs else math.inf
        controls = control_designs({k: d.design_file for k, d in designs.items()}, margin, monte.seed,
                                   monte.samples, labels)
    control_runs = [prepare_campaign(c.design, fixed_fmus, work / "calibration", monte,
                                     candidates[first_key][0].plant_parameters, f"control_{i}")
                    for i, c in enumerate(controls)]

    steps: dict[str, list[MonteCarloStep]] = {key: [] for key in designs}
    active = dict(prepared)
    calibration: list[ControlResult] = []
    for k in range(monte.max_steps + 1):
        keys = list(active)
        runs = [CampaignRun(spec, fmus, off_runs=off_of[key], early_stop=monte.early_stop)
                for key, (spec, fmus) in active.items()]
        if k == 0:
            runs += [CampaignRun(spec, fmus, c.samples, off_of[first_key], monte.early_stop)
                     for c, (spec, fmus) in zip(controls, control_runs)]
        say(f"gate (c): Monte Carlo {k + 1}, " + ", ".join(
            f"{labels[key]} at beta {designs[key].translation.iteration.beta:.3g} / "
            f"{designs[key].rotation.iteration.beta:.3g}" for key in keys)
            + (f", and {len(controls)} calibration controls" if k == 0 and controls else ""))
        tables = run_campaigns(runs, client, workers=monte.workers, progress=progress)
        for key, table in zip(keys, tables):
            _raise_on_errors(table, labels[key])
            betas = tuple(designs[key].channel(n).iteration.beta for n in CHANNELS)
            steps[key].append(MonteCarloStep(betas, table))
        if k == 0:
            plan = {s.index: s.track for s in sample_plan(prepared[first_key][0])}
            calibration = [off_control(off_of[first_key], plan)]
            calibration += [judge_control(c, t.rows) for c, t in zip(controls, tables[len(keys):])]
        active = {}
        for key in keys:
            if steps[key][-1].passed or k == monte.max_steps:
                continue
            ident = candidates[key][0]
            designs[key] = _raised(ident, settings, steps[key][-1].betas, monte.beta_step)
            active[key] = prepare_campaign(designs[key].design_file, fixed_fmus, work / key / "gate_c", monte,
                                           ident.plant_parameters, f"gate_c_step_{k + 1}")
        if not active:
            break
    return {key: Acceptance(designs[key], tuple(steps[key]), candidates[key][1], tuple(calibration))
            for key in candidates}


def accept_design(ident: Identification, fixed_fmus: str | Path, work_dir: str | Path,
                  settings: DesignSettings = DesignSettings(), monte: MonteCarloSettings = MonteCarloSettings(),
                  client: Any = None, progress: bool | None = None,
                  note: Callable[[str], None] | None = None, key: str = "without_compensation") -> Acceptance:
    """The design of one identification that passes gates (a), (b) and (c): its beta iteration
    (:func:`sprayboom.controller.design.design_controller`), then :func:`gate_c` on it alone."""
    if settings.beta is not None:
        raise StudyError("accept_design iterates beta: give DesignSettings with beta = None")
    first = design_controller(ident, settings, note)
    return gate_c({key: (ident, first)}, fixed_fmus, work_dir, settings, monte, client, progress, note)[key]


def quantile_summary(step: MonteCarloStep) -> dict[str, Any]:
    """JSON-ready numbers of one Monte Carlo."""
    return {"betas": list(step.betas), "samples": len(step.table.rows), "stable": step.table.stable_count,
            "unstable_without_control": step.unstable_without_control, "stopped_early": step.stopped_early,
            **step.table.quantiles(), "wall_s": step.table.wall_s,
            "unstable": [{"sample": r["sample"], "track": r["track"], "reason": r["stability_reason"]}
                         for r in step.unstable]}


def calibration_summary(controls: Sequence[ControlResult]) -> list[dict[str, Any]]:
    """JSON-ready calibration controls."""
    return [{"control": c.name, "kind": c.kind, "expected": c.expected, "samples": c.samples, "flagged": c.flagged,
             "passed": c.passed, "note": c.note,
             "flagged_samples": c.flagged_samples} for c in controls]
