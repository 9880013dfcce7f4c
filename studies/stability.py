"""When a closed-loop run counts as stable: the criterion of gate (c) and of the validation.

Fixed with the design gates (maintainers' decision of 2026-12-15), before any result was seen.
A run with the controller on is judged beside the same run with the controller off (same track,
speed, plant), so that a track whose roughness changes along its length is not mistaken for a
growing oscillation:

* **no end-stop contact**: no rod beyond ``stroke/2 - stop_zone`` (where the end-stop spring
  starts), at any time;
* **no growth**: for each tip, each rod and each controller output, the RMS about the mean over
  the last third of the run (after settling) divided by that over the middle third, at most
  ``growth_limit`` (1.5) times the same ratio of the controller-off tip on that side where the
  track itself gets rougher (that ratio above 1), and at most 1.5 otherwise. A stationary
  excitation gives a ratio near 1 (a 20 s third of a 60 s run has a statistical spread of about
  10 %); an unstable loop grows exponentially. (The first form divided by the off ratio
  always; a test run on a track calmer in its last third, off ratio 0.61, then showed a stable
  controller, on ratio 0.98, as growing 1.61-fold: the excitation may excuse growth, never
  create it. Corrected before any Monte Carlo result was seen.);
* **no sustained clamp of u**: the controller output at its clamp ``u_max`` for at most
  ``clamp_share`` (1 %) of the time after settling, and never for longer than
  ``clamp_episode_s`` (0.2 s, about one period of the slowest boom mode's third harmonic) at a
  stretch; a limit cycle held by the clamp passes the growth test but not this one;
* finite signals and tips within ``tip_limit_m`` (0.5 m).

A run whose thirds (after settling) are shorter than ``min_third_s`` (5 s: a few periods of the
boom's slowest 0.6 Hz mode and of the track's content) cannot be judged: its RMS per third
varies by more than the growth limit allows, so :func:`assess_stability` refuses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from common.errors import StudyError

SIDES = ("left", "right")

#: Seconds at the start of a run left out of every figure (the loops settling from rest).
SETTLE_S = 5.0


class StabilityError(StudyError):
    """A run that the stability criterion cannot judge (too short)."""


@dataclass(frozen=True)
class StabilityRule:
    """The criterion's numbers (module docstring)."""

    growth_limit: float = 1.5
    clamp_share: float = 0.01
    clamp_episode_s: float = 0.2
    tip_limit_m: float = 0.5
    min_third_s: float = 5.0


def shortest_judged_run_s(rule: StabilityRule = StabilityRule(), settle_s: float = SETTLE_S) -> float:
    """The shortest run [s] that the criterion can judge: settling plus three thirds."""
    return settle_s + 3.0 * rule.min_third_s


@dataclass(frozen=True)
class Stability:
    """The verdict on one controller-on run.

    ``growth``: the largest normalised RMS growth (middle to last third) over tips, rods and
    outputs; ``clamp_share``: fraction of time at the clamp; ``clamp_episode_s``: longest stretch
    at the clamp [s]; ``end_stop``: a rod reached its end stop; ``reason``: why not stable ("").
    """

    stable: bool
    growth: float
    clamp_share: float
    clamp_episode_s: float
    end_stop: bool
    reason: str = ""


def third_rms(signal: np.ndarray) -> tuple[float, float]:
    """RMS about the mean of the middle and of the last third of ``signal`` (its units)."""
    x = np.asarray(signal, dtype=float)
    n = x.size // 3
    if n < 2:
        raise ValueError(f"a signal of {x.size} samples has no thirds to compare")
    return float(np.std(x[n:2 * n])), float(np.std(x[2 * n:3 * n]))


def third_rms_ratio(signal: np.ndarray) -> float:
    """RMS about the mean of the last third over that of the middle third of ``signal``."""
    return _ratio(*third_rms(signal))


def _ratio(rms_middle: float, rms_last: float) -> float:
    if rms_middle == 0.0:
        return 1.0 if rms_last == 0.0 else np.inf
    return rms_last / rms_middle


def longest_true_run(mask: np.ndarray) -> int:
    """Samples in the longest run of True (controller.robustness.longest_run does the same; not
    imported from there, which would load python-control into every campaign worker)."""
    m = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    d = np.diff(m)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return int(np.max(ends - starts)) if starts.size else 0


def assess_stability(off: Mapping[str, np.ndarray] | np.ndarray, on: Mapping[str, np.ndarray] | np.ndarray, *,
                     stroke_m: float, stop_zone_m: float, u_max_m: float, settle_s: float = SETTLE_S,
                     rule: StabilityRule = StabilityRule()) -> Stability:
    """Judge the controller-on run ``on`` beside the controller-off run ``off``.

    Parameters
    ----------
    off, on : recorded runs (structured arrays or mappings of arrays) with ``time`` [s],
        ``BoomPlant.tip_<side>`` and ``BoomPlant.rod_<side>`` [m]; ``on`` also
        ``BoomController.u_<side>`` [m]
    stroke_m, stop_zone_m : the plant's cylinder stroke and end-stop zone [m]
    u_max_m : the controller's output clamp [m]
    settle_s : start of the judged part of the run [s]
    rule : the criterion's numbers
    """
    t = np.asarray(on["time"], dtype=float)
    judged = float(t[-1]) - settle_s
    if judged < 3.0 * rule.min_third_s:
        raise StabilityError(f"a run of {t[-1] - t[0]:g} s cannot be judged: its thirds after the {settle_s:g} s "
                             f"settling are {judged / 3:.2g} s, under {rule.min_third_s:g} s; run at least "
                             f"{shortest_judged_run_s(rule, settle_s):g} s")
    after = t >= settle_s
    t_off = np.asarray(off["time"], dtype=float)
    after_off = t_off >= settle_s
    signals = [np.asarray(on[f"BoomPlant.{q}_{s}"], dtype=float) for q in ("tip", "rod") for s in SIDES]
    u = [np.asarray(on[f"BoomController.u_{s}"], dtype=float) for s in SIDES]
    if not all(np.all(np.isfinite(x)) for x in signals + u):
        return Stability(False, np.inf, 1.0, float(t[-1] - t[0]), False, "a signal is not finite")
    reasons = []
    tips = max(float(np.max(np.abs(x))) for x in signals[:2])
    if tips >= rule.tip_limit_m:
        reasons.append(f"tip {tips:.3f} m >= {rule.tip_limit_m} m")
    rod_max = max(float(np.max(np.abs(x))) for x in signals[2:])
    end_stop = rod_max > 0.5 * stroke_m - stop_zone_m
    if end_stop:
        reasons.append(f"rod at {rod_max * 1e3:.1f} mm reached the end stop ({(0.5 * stroke_m - stop_zone_m) * 1e3:.1f} mm)")
    growth, worst, worst_rms = 0.0, "", (0.0, 0.0)
    for i, side in enumerate(SIDES):
        # growth the track itself shows is excused; a track that calms down excuses nothing
        reference = max(1.0, third_rms_ratio(np.asarray(off[f"BoomPlant.tip_{side}"], dtype=float)[after_off]))
        for name, x in ((f"tip_{side}", signals[i]), (f"rod_{side}", signals[2 + i]), (f"u_{side}", u[i])):
            rms = third_rms(x[after])
            g = _ratio(*rms) / reference
            if g > growth:
                growth, worst, worst_rms = g, name, rms
    if growth > rule.growth_limit:
        # the RMS themselves tell a growing oscillation from a stuck rod that slipped once
        reasons.append(f"{worst} RMS grows {growth:.2f}x from the middle to the last third (limit {rule.growth_limit}; "
                       f"{worst_rms[0] * 1e3:.3g} to {worst_rms[1] * 1e3:.3g} mm)")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    at_clamp = [np.abs(x[after]) >= u_max_m * (1.0 - 1e-9) for x in u]
    share = max(float(np.mean(m)) for m in at_clamp) if after.any() else 0.0
    episode = max(longest_true_run(m) for m in at_clamp) * dt
    if share > rule.clamp_share:
        reasons.append(f"u at its clamp {share * 100:.1f} % of the time (limit {rule.clamp_share * 100:g} %)")
    if episode > rule.clamp_episode_s:
        reasons.append(f"u at its clamp for {episode:.2f} s at a stretch (limit {rule.clamp_episode_s} s)")
    return Stability(not reasons, growth, share, episode, bool(end_stop), "; ".join(reasons))
