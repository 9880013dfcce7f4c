"""The identification pipeline (the paper's section 3) run on the plant FMU as on the lab rig.

1. Four periodic excitations (:func:`sprayboom.identification.excitation.standard_excitations`): a periodic
   random sequence, a periodic swept sine, a random-phase and a Schroeder multisine.
2. Each in common mode (translation) and differential mode (rotation) on the plant with the
   mount at rest (:mod:`sprayboom.plant.rig`); transient periods are dropped by the steady-state test of
   :func:`sprayboom.identification.frf.measure_frf`, 15 steady periods are kept.
3. Per excitation and channel FRF_EV = mean Y / mean X (modal signals v = V^T u, sigma = U^T a);
   FRF_EVa = their mean, the spread between them the measure of nonlinear distortion.
4. The full 2x2 FRF of each excitation from its common and differential experiments, and the
   decoupling U^T G V with its off-diagonal ratio.
5. A rational fit per channel (:func:`sprayboom.identification.fit.fit_rational`: Levy, Sanathanan-Koerner,
   Levenberg-Marquardt), 5th order for translation and 4th for rotation, and an order table.

The pipeline sees only the FMU's inputs and outputs. It returns data (:class:`Identification`);
:mod:`sprayboom.reporting.identification` writes its files.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import IdentificationError
from sprayboom.identification.excitation import Excitation, standard_excitations
from sprayboom.identification.order import OrderRow, choose_order, order_table
from sprayboom.identification.rational import RationalFit, UnstableFitError
from sprayboom.identification.decoupling import Decoupled, coupling_summary, decouple, measure_frf_matrix, to_modal
from sprayboom.identification.frf import (FRF, LOW_POWER_FRACTION, AveragedFRF, average_frf, common_lines,
                                          distortion_summary, measure_frf, running_median)
from sprayboom.plant.parameters import check_parameters, default_parameters
from sprayboom.cosim.variables import describe_fmu
from sprayboom.fmubuild.build import build_model
from sprayboom.fmubuild.design_file import FrictionCompensation, pass_through_design, write_design_file
from sprayboom.identification.deadband import DeadBand, RobustDeadBand, identify_deadband, robust_deadband
from sprayboom.plant.rig import Experiment, run_experiments

CHANNELS = ("translation", "rotation")


@dataclass(frozen=True)
class IdentificationSettings:
    """How the plant is excited, measured and fitted (defaults and their reasons).

    band_hz : excited band [Hz]. From a decade below the boom's rotation mode (about 0.7 Hz)
        to 10 Hz, above the valves' 8 Hz; above that the setpoints barely move the boom and
        the lines would carry mostly distortion.
    fs_hz : sample rate = communication rate [Hz]; 1 kHz, the controller's rate.
    period_s : one period [s]; 20 s gives 0.05 Hz lines, enough to resolve the lightly damped
        rotation mode.
    rms_m : RMS of the setpoint excitation [m]; 15 mm, about twice the rough track's fore-aft
        mount motion (8 mm RMS), which the suspension's rods must counteract.
    n_periods : steady periods used (the paper's 15).
    n_extra_periods : periods simulated before them for the transient (about 5 time constants
        of the slowest lightly damped mode fit in one 20 s period).
    steady_tol : a period counts as steady when it differs from the last one by less than this
        fraction of its RMS (stick-slip keeps periods from repeating exactly).
    min_line_power : FRF_EVa pools, on each line, the FRF_EV of the excitations that carry at
        least this fraction of their mean line power there (the low-power mask of the robustness
        check, :data:`sprayboom.identification.frf.LOW_POWER_FRACTION`): a periodic random sequence's
        weakest lines are mostly distortion from its other lines and would pull the mean.
    order_selection : "mdl" (default): the order with the smallest MDL
        (:func:`sprayboom.identification.order.mdl`) among the stable, non-degenerate fits of orders 2-8
        (:func:`sprayboom.identification.order.choose_order`); "paper": the paper's orders ``fit_orders``.
    fit_orders : (translation, rotation), the paper's 5 and 4 (reported beside the chosen ones).
    fit_band_hz : band of the fit [Hz] (default: the excited band).
    weighting : "uncertainty" (default): each line weighted by the inverse standard deviation of
        FRF_EVa estimated from the spread of the four FRF_EV (smoothed over neighbouring
        lines); "none": the paper's unweighted eq. (2), which on acceleration FRFs (three
        decades of magnitude over the band) all but ignores the low lines where control acts.
    min_pole_damping : fitted poles must be damped at least this much; a pole on the imaginary
        axis is an artefact of the band edge, and the synthesis cannot take one.
    seed : seed of the random excitations.
    workers : processes of the local dask cluster for the experiments (default: the CPU count;
        1: in this process), when no client is given.
    """

    band_hz: tuple[float, float] = (0.1, 10.0)
    fs_hz: float = 1000.0
    period_s: float = 20.0
    rms_m: float = 0.015
    n_periods: int = 15
    n_extra_periods: int = 3
    steady_tol: float = 0.05
    min_line_power: float = LOW_POWER_FRACTION
    order_selection: str = "mdl"
    fit_orders: tuple[int, int] = (5, 4)
    fit_band_hz: tuple[float, float] | None = (0.1, 7.0)
    weighting: str = "uncertainty"
    min_pole_damping: float = 0.01
    seed: int = 2003
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.weighting not in ("uncertainty", "none"):
            raise IdentificationError(f"weighting must be 'uncertainty' or 'none', not {self.weighting!r}")
        if self.order_selection not in ("mdl", "paper"):
            raise IdentificationError(f"order_selection must be 'mdl' or 'paper', not {self.order_selection!r}")
        n = self.period_s * self.fs_hz
        if abs(n - round(n)) > 1e-9 or n < 16:
            raise IdentificationError(f"period_s * fs_hz = {n!r} must be an integer number of samples >= 16")

    @property
    def n_samples(self) -> int:
        return int(round(self.period_s * self.fs_hz))


@dataclass(frozen=True)
class IdentifiedChannel:
    """Translation or rotation: the four FRF_EV, FRF_EVa, the chosen fit, the order table and the
    paper's order for this channel."""

    name: str
    frfs: tuple[FRF, ...]
    average: AveragedFRF
    fit: RationalFit
    weights: np.ndarray
    orders: tuple[OrderRow, ...]
    paper_order: int = 0

    def spread_median(self, band_hz: tuple[float, float] | None = None) -> float:
        return distortion_summary(self.average, band_hz)


@dataclass(frozen=True)
class Identification:
    settings: IdentificationSettings
    plant_parameters: Mapping[str, Any]
    excitations: tuple[Excitation, ...]
    translation: IdentifiedChannel
    rotation: IdentifiedChannel
    decoupled: tuple[Decoupled, ...]  # per excitation
    decoupled_average: Decoupled  # of the mean 2x2 FRF
    wall_s: float = 0.0
    fmu: str = ""
    #: the position loops' dead band at the plant's parameters, when the experiments ran through
    #: the friction compensation
    deadband: DeadBand | None = None
    #: the dead-band inverse the experiments ran through (the controller keeps it)
    compensation: FrictionCompensation | None = None
    #: the smallest dead band over the box, when the compensation is the robust one
    robust: RobustDeadBand | None = None

    def channel(self, name: str) -> IdentifiedChannel:
        return {"translation": self.translation, "rotation": self.rotation}[name]

    def decoupling_ratio(self, band_hz: tuple[float, float], statistic: str = "median") -> float:
        """Off-diagonal over diagonal of U^T G V of the mean 2x2 FRF, over ``band_hz``."""
        return coupling_summary(self.decoupled_average, band_hz, statistic)


def fit_weights(average: AveragedFRF, half_width: int = 5) -> np.ndarray:
    """1 / standard deviation of FRF_EVa per line, from the spread of its members.

    The standard deviation of a mean of M values is their RMS deviation / sqrt(M - 1). A line's
    spread is taken as at least the running median of its neighbours' (so that a line where the
    members agree by chance does not take all the weight) and at least its own (so that a line
    where one member spikes does not pull the fit).
    """
    m = average.n_members if average.n_members is not None else len(average.members)
    own = np.asarray(average.spread, dtype=float)
    spread = np.maximum.reduce([own, running_median(own, 2 * half_width + 1), np.asarray(average.noise_spread)])
    std = np.abs(average.frf.values) * spread / np.sqrt(np.maximum(m, 2) - 1)
    return 1.0 / np.maximum(std, 1e-12 * np.abs(average.frf.values).max())


def _channel(name: str, frfs: list[FRF], paper_order: int, settings: IdentificationSettings) -> IdentifiedChannel:
    average = average_frf(frfs, name=f"FRF_EVa {name}", min_power=settings.min_line_power)
    f, sigma = average.frequencies_hz, average.frf.values
    weights = fit_weights(average) if settings.weighting == "uncertainty" else np.ones(f.size)
    orders = range(2, 9) if settings.order_selection == "mdl" else sorted({*range(2, 9), paper_order})
    rows = order_table(f, sigma, orders=orders, excited_band_hz=settings.band_hz, weights=weights,
                       band_hz=settings.fit_band_hz, min_damping=settings.min_pole_damping)
    if settings.order_selection == "mdl":
        row = choose_order(rows, settings.min_pole_damping)
    else:
        row = next(r for r in rows if r.order == paper_order)
        fit = row.fit
        bad = fit.poles[(fit.poles.real >= 0) | (-fit.poles.real < settings.min_pole_damping * np.abs(fit.poles))]
        if bad.size:
            raise UnstableFitError(fit, f"{name}: the paper's order-{paper_order} fit has poles unstable or damped "
                                        f"less than {settings.min_pole_damping}: "
                                        f"{', '.join(f'{p:.4g} rad/s' for p in bad)}")
    return IdentifiedChannel(name, tuple(frfs), average, row.fit, weights, tuple(rows), paper_order)


def run_identification_experiments(fmu_path: str | Path, settings: IdentificationSettings,
                                   parameters: Mapping[str, Any] | None = None, progress: bool | None = False,
                                   compensator: str | Path | None = None, client: Any = None
                                   ) -> tuple[list[Excitation], list[Experiment]]:
    excitations = standard_excitations(settings.band_hz, settings.n_samples, settings.fs_hz, settings.rms_m,
                                       settings.seed)
    experiments = run_experiments(fmu_path, [(e.name, e.signal) for e in excitations], settings.fs_hz,
                                  ("common", "differential"), settings.n_periods + settings.n_extra_periods,
                                  parameters, settings.workers, progress, compensator, client)
    return excitations, experiments


def identify(fmu_path: str | Path, settings: IdentificationSettings = IdentificationSettings(),
             parameters: Mapping[str, Any] | None = None, progress: bool | None = False,
             compensator: str | Path | None = None, deadband: DeadBand | None = None,
             client: Any = None) -> Identification:
    """Run the experiments on the plant FMU and identify both channels.

    Parameters
    ----------
    fmu_path : BoomPlant.fmu (FMI 2 or 3)
    settings : see :class:`IdentificationSettings`
    parameters : plant parameter overrides (the "rig" the pipeline is run on)
    progress : progress bar of the experiments (None: only on a terminal)
    compensator : a pass-through BoomController FMU with the friction compensation on, in front
        of the plant (:mod:`sprayboom.plant.rig`); None: the plant alone. :func:`identify_compensated`
        makes one.
    deadband : the dead band that ``compensator`` inverts, recorded with the result
    client : a dask Client to run the experiments on (default: a local cluster of
        ``settings.workers`` processes for them)
    """
    start = time.perf_counter()
    parameters = check_parameters(parameters or {})
    excitations, experiments = run_identification_experiments(fmu_path, settings, parameters, progress,
                                                              compensator, client)
    by_key = {(x.excitation, x.mode): x for x in experiments}
    n, fs = settings.n_samples, settings.fs_hz
    frfs: dict[str, list[FRF]] = {"translation": [], "rotation": []}
    decoupled = []
    matrices = []
    for e in excitations:
        common, differential = by_key[(e.name, "common")], by_key[(e.name, "differential")]
        for channel, experiment, column in (("translation", common, 0), ("rotation", differential, 1)):
            v = to_modal(experiment.u)[:, column]  # v = V^T u: sqrt(2) times the excitation
            sigma = to_modal(experiment.a)[:, column]  # sigma = U^T a
            frfs[channel].append(measure_frf(v, sigma, n, e.lines, fs, tol=settings.steady_tol,
                                             min_periods=settings.n_periods, max_periods=settings.n_periods,
                                             name=f"{e.name} {channel}"))
        g = measure_frf_matrix([common.u, differential.u], [common.a, differential.a], n, e.lines, fs,
                               tol=settings.steady_tol, min_periods=settings.n_periods,
                               max_periods=settings.n_periods, name=f"G {e.name}")
        matrices.append(g)
        decoupled.append(decouple(g))
    lines = common_lines(matrices)
    mean_g = np.mean([g.values[np.isin(g.lines, lines)] for g in matrices], axis=0)
    average_decoupled = replace(decouple(mean_g), frequencies_hz=lines * fs / n, lines=lines, name="mean G")
    translation = _channel("translation", frfs["translation"], settings.fit_orders[0], settings)
    rotation = _channel("rotation", frfs["rotation"], settings.fit_orders[1], settings)
    return Identification(settings, {**default_parameters(), **parameters}, tuple(excitations), translation,
                          rotation, tuple(decoupled), average_decoupled, time.perf_counter() - start, str(fmu_path),
                          deadband)


def identify_compensated(fmu_path: str | Path, work_dir: str | Path,
                         settings: IdentificationSettings = IdentificationSettings(),
                         parameters: Mapping[str, Any] | None = None, progress: bool | None = False,
                         client: Any = None, box: Mapping[str, Sequence[float]] | None = None) -> Identification:
    """The identification of a controller with friction compensation: the dead band from ramps on
    the rig (:func:`sprayboom.identification.deadband.identify_deadband`), then the experiments through a
    pass-through BoomController FMU (built in ``work_dir``) that inverts it, so that the model is
    that of the compensated actuator.

    ``box``: plant parameter ranges the compensation must be safe over; it then inverts the
    smallest dead band of the box (:func:`sprayboom.identification.deadband.robust_deadband`) rather than
    the one measured at the plant's parameters."""
    start = time.perf_counter()
    parameters = check_parameters(parameters or {})
    deadband = identify_deadband(fmu_path, parameters=parameters)
    robust = None if box is None else robust_deadband(fmu_path, box, parameters, client, nominal=deadband)
    inverted = (deadband.extend_m, deadband.retract_m) if robust is None else (robust.extend_m, robust.retract_m)
    compensation = FrictionCompensation(True, *inverted)
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    design = pass_through_design(1.0 / settings.fs_hz, compensation)
    design_path = write_design_file(work_dir / "compensator.json", design)
    (compensator,) = build_model("BoomController", work_dir, (describe_fmu(fmu_path).fmi_version,),
                                 design_file=design_path)
    result = identify(fmu_path, settings, parameters, progress, compensator, deadband, client)
    return replace(result, wall_s=time.perf_counter() - start, compensation=compensation, robust=robust)

