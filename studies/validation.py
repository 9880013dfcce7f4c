"""Validation of a controller on the nonlinear plant (the paper's section 5), in the master.

Each run is the four-FMU system on a built-in track at its test speed, with the controller off
(``BoomController.enabled = false``: the boom on its position loops alone) or on. The tip
motion is judged as the paper judges it, by its vibration: RMS and peak of the tip displacement
about its mean over the run (after a settling time), left and right; the mean (the static
offset of the boom from the tractor, which the accelerometer feedback cannot see) is reported
apart. Rod travel, chamber pressures and end-stop contact show what the hydraulics had to do.
Whether the controller-on run is stable is the stated criterion of :mod:`sprayboom.studies.stability`
(no end stop, no window where a tip moves much more than with the controller off, no growth
over the run, no sustained clamp of u), judged beside the controller-off run of the same track
and plant; the validation's 60 s runs have one window and are judged without the growth test.

Plant variants the design never saw (:data:`PLANT_VARIANTS`) are run the same way. The runs
return data; :mod:`sprayboom.reporting.validation` writes the tables and figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.parallel import run_parallel
from sprayboom.cosim.variables import describe_fmu
from sprayboom.models.suspension import boom_suspension
from sprayboom.models.tracks import BUILTIN_TRACKS
from sprayboom.plant.parameters import default_parameters
from sprayboom.studies.dose import DEFLECTION_COLUMNS, DOSE_COLUMNS
from sprayboom.studies.stability import SETTLE_S, Stability, StabilityRule, assess_stability

_SIGNALS = ("BoomPlant.tip_left", "BoomPlant.tip_right", "BoomPlant.rod_left", "BoomPlant.rod_right",
          "BoomPlant.pA_left", "BoomPlant.pB_left", "BoomPlant.pA_right", "BoomPlant.pB_right",
          "BoomController.u_left", "BoomController.u_right", "Tractor.x_mount", "Tractor.psi_mount")
#: what a validation run records: its figures' signals and what the dose model needs
RECORD = tuple(dict.fromkeys(_SIGNALS + DOSE_COLUMNS + DEFLECTION_COLUMNS))


def _variants() -> dict[str, dict[str, float]]:
    p = default_parameters()
    masses = ("m_frame", "m_arm", "J_frame")
    return {
        "Coulomb friction x0.5": {"F_coulomb": 0.5 * p["F_coulomb"]},
        "Coulomb friction x2": {"F_coulomb": 2.0 * p["F_coulomb"]},
        "seal pressure friction x3": {"mu_seal": 3.0 * p["mu_seal"]},
        "presliding ranges x0.5": {"x_presliding_seal": 0.5 * p["x_presliding_seal"],
                                   "x_presliding_guide": 0.5 * p["x_presliding_guide"]},
        "arm stiffness +20 %": {"EI_arm": 1.2 * p["EI_arm"]},
        "arm stiffness -20 %": {"EI_arm": 0.8 * p["EI_arm"]},
        "boom mass +20 %": {m: 1.2 * p[m] for m in masses},
        "boom mass -20 %": {m: 0.8 * p[m] for m in masses},
    }


#: Plant parameter changes the design never saw (the boom mass scales frame, arms and inertia; the
#: friction ones stay within DESIGN's 150-400 N with dither and the stated ranges of mu_seal).
PLANT_VARIANTS: dict[str, dict[str, float]] = _variants()


@dataclass(frozen=True)
class RunSpec:
    track: int
    enabled: bool
    variant: str = "nominal"
    plant: Mapping[str, float] = field(default_factory=dict)
    duration_s: float = 60.0
    step_s: float = 1e-3


@dataclass(frozen=True)
class RunMetrics:
    """Figures of one run; displacements in m, pressures in Pa."""

    track: str
    speed_m_s: float
    enabled: bool
    variant: str
    tip_rms: tuple[float, float]  # about the mean, left and right
    tip_peak: tuple[float, float]  # largest deviation from the mean
    tip_mean: tuple[float, float]
    rod_max: float
    pressure_max: float
    end_stop_contact: bool
    stroke_m: float = 0.297
    stop_zone_m: float = 0.0
    u_max_m: float = 0.0  # the controller's output clamp in this run


def metrics(spec: RunSpec, result: np.ndarray, u_max_m: float = 0.0) -> RunMetrics:
    p = {**default_parameters(), **spec.plant}
    t = result["time"]
    after = t >= SETTLE_S
    rms, peak, mean = [], [], []
    for side in ("left", "right"):
        tip = result[f"BoomPlant.tip_{side}"][after]
        m = float(tip.mean())
        rms.append(float(np.sqrt(np.mean((tip - m) ** 2))))
        peak.append(float(np.max(np.abs(tip - m))))
        mean.append(m)
    rod_max = float(max(np.abs(result["BoomPlant.rod_left"]).max(), np.abs(result["BoomPlant.rod_right"]).max()))
    pressure = max(float(result[f"BoomPlant.{c}_{s}"].max()) for c in ("pA", "pB") for s in ("left", "right"))
    contact = rod_max > 0.5 * p["stroke"] - p["stop_zone"]
    return RunMetrics(BUILTIN_TRACKS[spec.track].name, BUILTIN_TRACKS[spec.track].speed_m_s,
                      spec.enabled, spec.variant, tuple(rms), tuple(peak), tuple(mean), rod_max, pressure,
                      bool(contact), float(p["stroke"]), float(p["stop_zone"]), float(u_max_m))


def run(fmu_dir: str | Path, spec: RunSpec) -> tuple[RunMetrics, np.ndarray]:
    """One closed-loop run; returns its metrics and its recorded signals."""
    system = boom_suspension(fmu_dir, 2, track=spec.track, controller_enabled=spec.enabled,
                             parameters={f"BoomPlant.{k}": v for k, v in spec.plant.items()})
    result = simulate_system(system, spec.duration_s, spec.step_s, outputs=list(RECORD), progress=False)
    controller = system.component("BoomController")
    u_max = float(controller.parameters.get("u_max", describe_fmu(controller.fmu).variables["u_max"].start))
    return metrics(spec, result, u_max), result


def standard_runs(duration_s: float = 60.0, variants: bool = True) -> list[RunSpec]:
    """Both tracks with the controller off and on, and the plant variants on the rough track."""
    specs = [RunSpec(track, enabled, duration_s=duration_s) for track in (2, 1) for enabled in (False, True)]
    if variants:
        specs += [RunSpec(2, enabled, name, values, duration_s) for name, values in PLANT_VARIANTS.items()
                  for enabled in (False, True)]
    return specs


def run_all(fmu_dir: str | Path, specs: Sequence[RunSpec], workers: int | None = None,
            progress: bool | None = False, client: Any = None) -> list[tuple[RunMetrics, np.ndarray]]:
    """The runs in parallel processes (on ``client`` if given), in the order of ``specs``."""
    jobs = [(str(fmu_dir), s) for s in specs]
    return run_parallel(run, jobs, workers, progress, unit="run", client=client)


@dataclass(frozen=True)
class Comparison:
    """Controller off against on for one track and plant, and whether the on run is stable."""

    track: str
    variant: str
    off: RunMetrics
    on: RunMetrics
    stability: Stability

    @property
    def stable(self) -> bool:
        return self.stability.stable

    @property
    def reduction(self) -> tuple[float, float]:
        """Tip RMS off / on, left and right."""
        return tuple(a / b for a, b in zip(self.off.tip_rms, self.on.tip_rms))

    @property
    def reduction_mean(self) -> float:
        """Off / on of the tip RMS taken over both tips."""
        off = np.sqrt(np.mean(np.square(self.off.tip_rms)))
        on = np.sqrt(np.mean(np.square(self.on.tip_rms)))
        return float(off / on)


def compare(runs: Sequence[tuple[RunMetrics, np.ndarray]], rule: StabilityRule = StabilityRule()
            ) -> list[Comparison]:
    """Pair the controller-off and -on runs of each track and plant (in the order met) and judge
    the on run's stability beside the off run (:func:`sprayboom.studies.stability.assess_stability`)."""
    pairs: dict[tuple[str, str], dict[bool, tuple[RunMetrics, np.ndarray]]] = {}
    for m, result in runs:
        pairs.setdefault((m.track, m.variant), {})[m.enabled] = (m, result)
    out = []
    for (track, variant), d in pairs.items():
        if False in d and True in d:
            (off, off_result), (on, on_result) = d[False], d[True]
            stability = assess_stability(off_result, on_result, stroke_m=on.stroke_m, stop_zone_m=on.stop_zone_m,
                                         u_max_m=on.u_max_m, rule=rule)
            out.append(Comparison(track, variant, off, on, stability))
    return out
