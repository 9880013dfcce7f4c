"""The controller design (the paper's section 4) from an identification.

Per channel (translation, rotation): the identified model P, a washout H in series with the
accelerometers, the mixed-sensitivity synthesis of :func:`controller.hinf.mixed_sensitivity` on
H P with the band-stop S weight W, and the beta iteration of
:func:`controller.robustness.beta_iteration` against the four measured FRF_EV (times H). The
channel controllers k = k_d H are assembled into K = V diag(k_t, k_r) U^T and discretised by
Tustin (:mod:`controller.assemble`) into the design file of the BoomController FMU.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from controller.assemble import (DiscreteController, LoopCheck, channel_provenance, check_loop,
                                 discretise_controller, plant_mimo, to_controller_design)
from controller.hinf import ChannelDesign, sensitivity_weight
from controller.frf import FRF
from controller.identify import CHANNELS, Channel, Identification
from controller.robustness import (BetaIteration, SpikeRule, beta_iteration, fixed_beta, iteration_table_markdown,
                                   plot_robustness)
from fmubuild.controller_design import ControllerDesign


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
    rule : which crossings of the robustness bound are tolerated spikes.
    min_line_power : a line takes part in an excitation's robustness check only where that
        excitation carries at least this fraction of its mean line power (a tenth: 10 dB
        below the mean, where its FRF_EV is mostly distortion from the other lines; about 10 %
        of a periodic random sequence's lines, none of a multisine's).
    t_corner_hz : corner [Hz] of the T weight ``beta ((s + a) / s)^2`` that the plant's double
        zero at s = 0 needs (:func:`controller.hinf.mixed_sensitivity`); None: a decade below
        the band, where it leaves the scalar beta of the paper alone over the whole band.
    beta : (translation, rotation) to design at these betas instead of iterating (a study of
        the trade-off, see :mod:`sprayboom.tradeoff`); the robustness check is still run and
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
    rule: SpikeRule = field(default_factory=SpikeRule)
    min_line_power: float = 0.1
    t_corner_hz: float | None = None
    beta: tuple[float, float] | None = None

    @property
    def centre_hz(self) -> float:
        return float(np.sqrt(self.band_hz[0] * self.band_hz[1]))


@dataclass(frozen=True, eq=False)
class ChannelResult:
    """One channel's design: the model, the iteration (on H P, with the weight W) and k = k_d H."""

    name: str
    model: ct.TransferFunction  # identified P (setpoint -> acceleration, modal)
    iteration: BetaIteration
    controller: ct.StateSpace  # k = k_d H, paper convention u = -k y

    @property
    def design(self) -> ChannelDesign:
        return self.iteration.design

    def loop(self, f_hz: np.ndarray) -> dict[str, np.ndarray]:
        """|S|, |T| of the loop k P = k_d (H P) with the identified model on ``f_hz``."""
        return {"S": np.abs(self.design.S(f_hz)), "T": np.abs(self.design.T(f_hz))}


@dataclass(frozen=True, eq=False)
class Design:
    settings: DesignSettings
    translation: ChannelResult
    rotation: ChannelResult
    controller: DiscreteController
    loop_check: LoopCheck
    document: ControllerDesign

    def channel(self, name: str) -> ChannelResult:
        return {"translation": self.translation, "rotation": self.rotation}[name]


def washout_filter(corner_hz: float, order: int) -> ct.TransferFunction:
    """(s / (s + w))^order with w = 2 pi corner_hz; 1 for order 0."""
    if order < 0 or (order > 0 and not corner_hz > 0):
        raise ValueError(f"washout needs order >= 0 and corner_hz > 0, got {order}, {corner_hz}")
    h = ct.tf([1.0], [1.0])
    for _ in range(order):
        h = h * ct.tf([1.0, 0.0], [1.0, 2 * np.pi * corner_hz])
    return h


def informative_lines(frf: FRF, min_power: float) -> np.ndarray:
    """Lines where the excitation puts at least ``min_power`` times its mean line power.

    A periodic random sequence has random line amplitudes; on its weakest lines its FRF_EV is
    mostly the distortion of the other lines, so there it says little about the plant."""
    power = np.abs(np.asarray(frf.x_mean)) ** 2
    return power >= min_power * power.mean()


def design_channel(channel: Channel, settings: DesignSettings = DesignSettings()) -> ChannelResult:
    """Design one channel from its identification (see the module docstring)."""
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
    if settings.beta is None:
        iteration = beta_iteration(H * P, W, f, frfs, settings.beta_start, rule=settings.rule,
                                   beta_rtol=settings.beta_rtol, beta_min=settings.beta_min, design_kwargs=kwargs)
    else:
        beta = settings.beta[CHANNELS.index(channel.name)]
        iteration = fixed_beta(H * P, W, f, frfs, beta, rule=settings.rule, design_kwargs=kwargs)
    k = ct.ss(iteration.design.K) * ct.ss(H)
    return ChannelResult(channel.name, P, iteration, k)


def design_controller(ident: Identification, settings: DesignSettings = DesignSettings()) -> Design:
    """Both channels, assembled, discretised, checked on the identified 2x2 model."""
    results = {name: design_channel(ident.channel(name), settings) for name in CHANNELS}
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
        **{name: {**channel_provenance(res.design), "washout": {"corner_hz": settings.washout_hz,
                                                                "order": settings.washout_order},
                  "model_fit_error": ident.channel(name).fit.fit_error}
           for name, res in results.items()},
        "loop_check": {"stable": bool(loop.stable), "spectral_radius": float(loop.spectral_radius)},
    }
    return Design(settings, t, r, controller, loop, to_controller_design(controller, provenance))


# ---------------------------------------------------------------- reporting


def design_table(design: Design) -> str:
    """Markdown: beta, gamma, orders, margins and |S| in the band per channel."""
    lines = ["| channel | beta | robustness check | gamma | verified norm | controller order | phase margin [deg] | "
             "modulus margin | min S in band | max S |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    f = np.logspace(-2, 1.5, 600)
    inside = (f >= design.settings.band_hz[0]) & (f <= design.settings.band_hz[1])
    for name in CHANNELS:
        res = design.channel(name)
        d = res.design
        m = res.design.margins
        loop = res.loop(f)
        lines.append(f"| {name} | {res.iteration.beta:.3g} | {res.iteration.check.verdict} | {d.gamma:.3g} | "
                     f"{d.gamma_verified:.3g} | "
                     f"{res.controller.nstates} | {m.phase_margin:.1f} | {m.modulus_margin:.2f} | "
                     f"{loop['S'][inside].min():.3f} | {loop['S'].max():.2f} |")
    lines.append("")
    lines.append(f"MIMO controller: {design.controller.order} states, Tustin at Ts = {design.settings.Ts:g} s "
                 f"(prewarped at {design.settings.centre_hz:.2f} Hz); sampled loop with the identified 2x2 model "
                 f"{'stable' if design.loop_check.stable else 'UNSTABLE'} "
                 f"(spectral radius {design.loop_check.spectral_radius:.6f}).")
    return "\n".join(lines)


def iteration_tables(design: Design) -> str:
    return "\n\n".join(f"Beta iteration, {name}:\n\n{iteration_table_markdown(design.channel(name).iteration.rows)}"
                       for name in CHANNELS)


def plot_design(design: Design, folder: Path) -> list[Path]:
    """Fig. 4 of the paper per channel (robustness check of the final design), and |S|, |T|."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    paths = []
    for name in CHANNELS:
        res = design.channel(name)
        paths.append(plot_robustness(res.iteration.check, folder / f"robustness_{name}.png",
                                     title=f"Robustness check, {name} (beta = {res.iteration.beta:.3g})"))
    fig = Figure(figsize=(10, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    f = np.logspace(-2, 1.5, 800)
    for ax, name in zip(axes, CHANNELS):
        res = design.channel(name)
        loop = res.loop(f)
        target = 1 / np.abs(np.asarray(res.design.W(2j * np.pi * f)).reshape(-1))
        ax.loglog(f, loop["S"], label="|S|")
        ax.loglog(f, loop["T"], label="|T|")
        ax.loglog(f, target, "k--", lw=0.8, label="1/|W| (target for |S|)")
        ax.set_title(f"{name}: beta = {res.iteration.beta:.3g}")
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(1e-3, 10)
    axes[0].legend(fontsize=8)
    path = folder / "sensitivity.png"
    fig.savefig(path, dpi=110)
    paths.append(path)
    return paths


def design_summary(design: Design) -> dict[str, Any]:
    """JSON-ready numbers of the design."""
    out: dict[str, Any] = {"controller_states": design.controller.order, "Ts": design.settings.Ts,
                           "loop_stable_on_model": bool(design.loop_check.stable)}
    for name in CHANNELS:
        res = design.channel(name)
        m = res.design.margins
        out[name] = {"beta": res.iteration.beta, "gamma": res.design.gamma,
                     "gamma_verified": res.design.gamma_verified, "order": res.controller.nstates,
                     "phase_margin_deg": m.phase_margin, "modulus_margin": m.modulus_margin,
                     "beta_crossing": res.iteration.beta_crossing, "iterations": len(res.iteration.rows),
                     "robustness_check": res.iteration.check.verdict,
                     "max_trend": res.iteration.check.max_trend}
    return out
