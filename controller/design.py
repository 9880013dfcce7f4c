"""The controller design (the paper's section 4) from an identification.

Per channel (translation, rotation): the identified model P, a washout H in series with the
accelerometers, the mixed-sensitivity synthesis of
:func:`sprayboom.controller.mixed_sensitivity.mixed_sensitivity` on H P with the band-stop S weight W, and
the beta iteration of :func:`sprayboom.controller.beta_iteration.beta_iteration` against the four measured
FRF_EV (times H). The channel controllers k = k_d H are assembled into K = V diag(k_t, k_r) U^T
and discretised by Tustin (:mod:`sprayboom.controller.assemble`) into the design file of the
BoomController FMU. :func:`design_controller` returns a :class:`SuspensionController`;
:mod:`sprayboom.reporting.design` writes its files.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Mapping

import control as ct
import numpy as np

from sprayboom.controller.assemble import (DiscreteController, LoopCheck, channel_provenance, check_loop,
                                           discretise_controller, plant_mimo, to_design_file)
from sprayboom.controller.mixed_sensitivity import ChannelSynthesis
from sprayboom.controller.gates import MarginRule, margin_check
from sprayboom.controller.beta_iteration import BetaIteration, beta_iteration, fixed_beta
from sprayboom.controller.robustness import PaperRule, SpikeRule
from sprayboom.controller.weights import sensitivity_weight, washout_filter
from sprayboom.cosim.parallel import run_parallel
from sprayboom.fmubuild.design_file import DesignFile
from sprayboom.identification.frf import LOW_POWER_FRACTION, informative_lines
from sprayboom.identification.identify import CHANNELS, Identification, IdentifiedChannel


@dataclass(frozen=True)
class DesignSettings:
    """The shaping of S, the washout and the iteration (defaults and their reasons).

    band_hz : band [Hz] where S is pushed down (band-stop of the loop). 0.3-4 Hz covers the
        boom's rotation mode on its position loops (0.5-0.8 Hz), the arms' first bending mode
        (1.5 Hz) and the tractor's body modes (1.2-2.7 Hz) that excite them; below 0.3 Hz lie
        the tractor's manoeuvres and the track's longest waves, which the boom must follow.
    depth : target |S| at the band centre; 0.2, a five-fold cut, so that the tips' three-fold
        reduction of the paper has room for the nonlinear plant.
    peak : allowed |S| outside the band (waterbed), 2: a modulus margin of 0.5.
    weight_order : 2 or 4, order of the band-stop weight (2: the simplest, fewest states).
    washout_hz, washout_order : high-pass in series with the accelerometers, (s / (s + w))^n.
        Accelerometers do not measure position and the seals' stick-slip rectifies
        (zero-mean setpoints leave a mean rod offset), so without it the controller's
        low-frequency gain makes the boom wander; its corner sits a decade below the band.
    Ts : sample period of the controller [s]; 1 ms, the communication step of the system.
    beta_start, beta_rtol : start and resolution of the beta iteration.
    beta_min : the iteration goes no lower: below it the T weight no longer keeps the loop gain
        down outside the measured band, where the robustness check has no lines to judge.
    rule : gate (a), which crossings of the robustness bound count: ``PaperRule()`` (default: the
        paper's argument, a trend of the median over the excitations and coincident crossings)
        or ``SpikeRule()`` (the former, conservative rule, which also counts one excitation's
        runs and trend).
    margins : gate (b), :class:`sprayboom.controller.gates.MarginRule` (modulus margin 0.5 on the model and
        the smoothed measurements, |T| <= 0.5 above the highest excited frequency); None: no
        gate (b).
    min_line_power : a line takes part in an excitation's robustness check only where that
        excitation carries at least this fraction of its mean line power (the identification's
        low-power mask, :data:`sprayboom.identification.frf.LOW_POWER_FRACTION`).
    t_corner_hz : corner [Hz] of the T weight ``beta ((s + a) / s)^2`` that the plant's double
        zero at s = 0 needs (:func:`sprayboom.controller.mixed_sensitivity.mixed_sensitivity`); None: a decade below
        the band, where it leaves the scalar beta of the paper alone over the whole band.
    beta : (translation, rotation) to design at these betas instead of iterating (a study of
        the trade-off, see :mod:`sprayboom.studies.tradeoff`); the robustness check is still run and
        reported, and it may say crossed. None (default): the beta iteration.
    """

    band_hz: tuple[float, float] = (0.3, 4.0)
    depth: float = 0.2
    peak: float = 2.0
    weight_order: int = 2
    washout_hz: float = 0.03
    washout_order: int = 1
    Ts: float = 1e-3
    beta_start: float = 1.0
    beta_rtol: float = 0.02
    beta_min: float = 0.1
    rule: PaperRule | SpikeRule = field(default_factory=PaperRule)
    margins: MarginRule | None = field(default_factory=MarginRule)
    min_line_power: float = LOW_POWER_FRACTION
    t_corner_hz: float | None = None
    beta: tuple[float, float] | None = None

    @property
    def centre_hz(self) -> float:
        return float(np.sqrt(self.band_hz[0] * self.band_hz[1]))


@dataclass(frozen=True, eq=False)
class ChannelController:
    """One channel's controller: the model, the iteration (on H P, with the weight W) and k = k_d H."""

    name: str
    model: ct.TransferFunction  # identified P (setpoint -> acceleration, modal)
    iteration: BetaIteration
    controller: ct.StateSpace  # k = k_d H, paper convention u = -k y

    @property
    def synthesis(self) -> ChannelSynthesis:
        """The chosen synthesis (the iteration's, at its beta)."""
        return self.iteration.synthesis

    def loop(self, f_hz: np.ndarray) -> dict[str, np.ndarray]:
        """|S|, |T| of the loop k P = k_d (H P) with the identified model on ``f_hz``."""
        return {"S": np.abs(self.synthesis.S(f_hz)), "T": np.abs(self.synthesis.T(f_hz))}


@dataclass(frozen=True, eq=False)
class SuspensionController:
    """The designed controller of the suspension: both channels, the discrete MIMO controller as
    the FMU runs it, its check on the identified 2x2 model, and the design file's content."""

    settings: DesignSettings
    translation: ChannelController
    rotation: ChannelController
    controller: DiscreteController
    loop_check: LoopCheck
    design_file: DesignFile

    def channel(self, name: str) -> ChannelController:
        return {"translation": self.translation, "rotation": self.rotation}[name]


def design_channel(channel: IdentifiedChannel, settings: DesignSettings = DesignSettings(),
                   f_measured_hz: float | None = None, note: Callable[[str], None] | None = None) -> ChannelController:
    """Design one channel from its identification (see the module docstring).

    ``f_measured_hz`` is the highest excited frequency (gate (b)'s unmeasured range starts there;
    default: the channel's last line); ``note`` hears of each design of the beta iteration."""
    fit = channel.fit
    P = ct.tf(fit.numerator, fit.denominator)
    H = washout_filter(settings.washout_hz, settings.washout_order)
    W = sensitivity_weight(settings.band_hz[0], settings.band_hz[1], settings.depth, settings.peak,
                           order=settings.weight_order)
    f = channel.average.frequencies_hz
    h_jw = np.asarray(H(2j * np.pi * f)).reshape(-1)
    frfs = {m.name.split(" ")[0]: np.where(informative_lines(m, settings.min_line_power), m.values * h_jw, np.nan)
            for m in channel.average.members}  # FRFs of H P; NaN: lines the excitation hardly drives
    kwargs = {} if settings.t_corner_hz is None else {"t_corner": 2 * np.pi * settings.t_corner_hz}
    f_top = f_measured_hz if f_measured_hz is not None else float(f[-1])

    def gate(synthesis: ChannelSynthesis):
        return margin_check(synthesis, f, frfs, f_top, 0.5 / settings.Ts, settings.margins)

    margins = gate if settings.margins is not None else None
    if settings.beta is None:
        def on_row(row):
            if note is not None:
                note(f"{channel.name}: design {row.iteration}, beta {row.beta:.3g}, "
                     f"{'accepted' if row.accepted else 'turned down by gate (' + row.failed_gate + ')'}")

        iteration = beta_iteration(H * P, W, f, frfs, settings.beta_start, rule=settings.rule, gate=margins,
                                   beta_rtol=settings.beta_rtol, beta_min=settings.beta_min, design_kwargs=kwargs,
                                   on_row=on_row)
    else:
        beta = settings.beta[CHANNELS.index(channel.name)]
        iteration = fixed_beta(H * P, W, f, frfs, beta, rule=settings.rule, design_kwargs=kwargs, gate=margins)
    k = ct.ss(iteration.synthesis.K) * ct.ss(H)
    return ChannelController(channel.name, P, iteration, k)


def design_controller(ident: Identification, settings: DesignSettings = DesignSettings(),
                      note: Callable[[str], None] | None = None) -> SuspensionController:
    """Both channels, assembled, discretised, checked on the identified 2x2 model; ``note`` hears
    of each design of the beta iterations (progress)."""
    results = {name: design_channel(ident.channel(name), settings, ident.settings.band_hz[1], note)
               for name in CHANNELS}
    return assemble_controller(ident, settings, results)


def _channel_task(ident: Identification, settings: DesignSettings, name: str) -> ChannelController:
    return design_channel(ident.channel(name), settings, ident.settings.band_hz[1])


def design_controllers(idents: Mapping[str, Identification], settings: DesignSettings = DesignSettings(),
                       client: Any = None, workers: int | None = None) -> dict[str, SuspensionController]:
    """:func:`design_controller` of several identifications, every channel's beta iteration a task
    of its own on the dask engine (:func:`sprayboom.cosim.parallel.run_parallel`; the same designs)."""
    jobs = [(ident, settings, name) for ident in idents.values() for name in CHANNELS]
    channels = iter(run_parallel(_channel_task, jobs, workers, unit="beta iteration", client=client))
    return {key: assemble_controller(ident, settings, {name: next(channels) for name in CHANNELS})
            for key, ident in idents.items()}


def assemble_controller(ident: Identification, settings: DesignSettings,
                        results: Mapping[str, ChannelController]) -> SuspensionController:
    """The channels' controllers assembled (``K = V diag(k_t, k_r) U^T``), discretised and checked
    on the identified 2x2 model, with the design file's provenance."""
    t, r = results["translation"], results["rotation"]
    controller = discretise_controller(t.controller, r.controller, settings.Ts, prewarp_hz=settings.centre_hz)
    loop = check_loop(controller, plant_mimo(t.model, r.model))
    provenance = {
        "summary": (f"H-infinity mixed sensitivity (paper section 4) on the identified plant: "
                    f"beta {t.iteration.beta:.3g} (translation), {r.iteration.beta:.3g} (rotation); "
                    f"{controller.order} states at Ts = {settings.Ts:g} s"),
        "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(settings).items()},
        "identification": {"settings": {k: (list(v) if isinstance(v, tuple) else v)
                                        for k, v in asdict(ident.settings).items()},
                           "plant_fmu": ident.fmu},
        **{name: {**channel_provenance(res.synthesis), "washout": {"corner_hz": settings.washout_hz,
                                                                "order": settings.washout_order},
                  "model_fit_error": ident.channel(name).fit.fit_error}
           for name, res in results.items()},
        "loop_check": {"stable": bool(loop.stable), "spectral_radius": float(loop.spectral_radius)},
    }
    compensation = ident.compensation  # identified through the compensation: the controller keeps it on
    if compensation is not None:
        provenance["friction_compensation"] = {
            "deadband_extend_m": compensation.deadband_extend, "deadband_retract_m": compensation.deadband_retract,
            "source": ("the smallest dead band over the corners of the Monte Carlo box (" +
                       ", ".join(f"{k} {lo:.4g}-{hi:.4g}" for k, (lo, hi) in ident.robust.box.items()) +
                       "), each measured by ramps on the rig at 20 and 40 mm/s, extrapolated to zero speed"
                       if ident.robust is not None else
                       "ramp experiments on the rig at 20 and 40 mm/s, extrapolated to zero speed"),
            **({} if ident.deadband is None else {"measured_extend_m": ident.deadband.extend_m,
                                                  "measured_retract_m": ident.deadband.retract_m})}
    return SuspensionController(settings, t, r, controller, loop, to_design_file(controller, provenance, compensation))
