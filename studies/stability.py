"""When a closed-loop run counts as stable: the criterion of gate (c) and of the validation.

The maintainers' decision of 2026-12-21 (DESIGN.md, the gate-(c) issue), fixed before any run of
it. A controller-on run is judged beside the controller-off run of the same sample (same plant,
track and speed), in consecutive windows of ``window_s`` (30 s) after ``settle_s`` (10 s) of
settling; in each window, each tip's RMS about the window's mean, on and off. The run is
unstable if any of these holds:

(a) a signal is not finite, a tip goes beyond ``tip_limit_m`` (0.5 m), or a rod enters its
    end-stop zone (beyond ``stroke/2 - stop_zone``, where the end-stop spring starts), at any
    time of the run;
(b) **harm**: in some window a tip's RMS with the controller on exceeds ``harm_factor`` (2) x
    its RMS off + ``harm_offset_m`` (2 mm);
(c) **growth**: for a tip, the median of the on/off RMS ratio over the last ``growth_windows``
    (5) windows exceeds ``growth_limit`` (1.5) x the median over the first 5, and the median
    on RMS of the last 5 exceeds ``growth_min_rms_m`` (2 mm);
(d) **the clamp**: a controller output at its clamp ``u_max`` for more than ``clamp_share``
    (1 %) of the judged time (after settling), or for more than ``clamp_episode_s`` (0.2 s) at a
    stretch.

Rods and outputs are not growth-tested: a stuck rod that slips now and then is friction, not
instability, and the tips are what sprays. A run with fewer than ``2 growth_windows`` (10)
windows is judged on (a), (b) and (d) only, and its verdict says so (:attr:`Stability.judged_on`);
a run without one whole window after settling (shorter than 40 s) cannot be judged and is
refused (:class:`StabilityError`). The 600 s runs of gate (c) have 19 windows.

(a), (b) and (d) can only become true as a run goes on, and nothing that follows clears them,
so a run may stop as soon as one holds (:class:`StabilityMonitor`, handed to the master as its
``monitor``); its verdict is that of the full run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from sprayboom.common.errors import StudyError

SIDES = ("left", "right")

#: The length of gate (c)'s runs [s] (the decision of 2026-12-21).
GATE_C_RUN_S = 600.0
#: Seconds at the start of a run that the figures (tip RMS, reductions, the dose) leave out.
SETTLE_S = 5.0

TIPS = tuple(f"BoomPlant.tip_{s}" for s in SIDES)
RODS = tuple(f"BoomPlant.rod_{s}" for s in SIDES)
OUTPUTS = tuple(f"BoomController.u_{s}" for s in SIDES)
#: What the criterion reads of a controller-on run (an off run needs the tips only).
JUDGED = TIPS + RODS + OUTPUTS


class StabilityError(StudyError):
    """A run that the stability criterion cannot judge (too short), or a reference of another run."""


@dataclass(frozen=True)
class StabilityRule:
    """The criterion's numbers (module docstring)."""

    settle_s: float = 10.0
    window_s: float = 30.0
    harm_factor: float = 2.0
    harm_offset_m: float = 0.002
    growth_limit: float = 1.5
    growth_windows: int = 5
    growth_min_rms_m: float = 0.002
    clamp_share: float = 0.01
    clamp_episode_s: float = 0.2
    tip_limit_m: float = 0.5

    def windows(self, duration_s: float) -> int:
        """Whole windows after settling in a run of ``duration_s`` [s]."""
        return max(0, math.floor((duration_s - self.settle_s) / self.window_s + 1e-9))

    def tests_growth(self, duration_s: float) -> bool:
        """Whether a run of ``duration_s`` [s] has the windows of the growth test (c)."""
        return self.windows(duration_s) >= 2 * self.growth_windows

    @property
    def shortest_run_s(self) -> float:
        """The shortest run [s] the criterion can judge: settling and one window."""
        return self.settle_s + self.window_s

    @property
    def growth_run_s(self) -> float:
        """The shortest run [s] whose verdict includes the growth test (c)."""
        return self.settle_s + 2 * self.growth_windows * self.window_s


RULE = StabilityRule()


def shortest_judged_run_s(rule: StabilityRule = RULE) -> float:
    """The shortest run [s] that the criterion can judge (settling and one window)."""
    return rule.shortest_run_s


def _check_length(duration_s: float, rule: StabilityRule) -> int:
    n = rule.windows(duration_s)
    if n < 1:
        raise StabilityError(f"a run of {duration_s:g} s cannot be judged: the stability criterion needs one "
                             f"{rule.window_s:g} s window after {rule.settle_s:g} s of settling; run at least "
                             f"{rule.shortest_run_s:g} s")
    return n


def window_bounds(time: np.ndarray, n_windows: int, rule: StabilityRule = RULE) -> np.ndarray:
    """Index bounds (n_windows + 1) of the windows in the sample times ``time`` [s]: window k holds
    the samples with ``settle + k window <= t < settle + (k + 1) window`` (within half a sample)."""
    t = np.asarray(time, dtype=float)
    half = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    edges = rule.settle_s + rule.window_s * np.arange(n_windows + 1)
    return np.searchsorted(t, edges - half, side="left")


def rms(x: np.ndarray) -> float:
    """RMS about the mean (its units)."""
    return float(np.std(np.ascontiguousarray(x, dtype=float)))


def window_rms(time: np.ndarray, signal: np.ndarray, n_windows: int, rule: StabilityRule = RULE) -> np.ndarray:
    """RMS about each window's mean of ``signal`` (its units) over the first ``n_windows`` windows."""
    bounds = window_bounds(time, n_windows, rule)
    x = np.asarray(signal, dtype=float)
    return np.array([rms(x[a:b]) for a, b in zip(bounds[:-1], bounds[1:])])


@dataclass(frozen=True)
class OffReference:
    """What the criterion keeps of a controller-off run: each tip's window RMS [m] (one row per
    tip, left and right) and the run's length [s]. One per sample, whatever the design."""

    duration_s: float
    window_rms: np.ndarray
    rule: StabilityRule = RULE

    @property
    def windows(self) -> int:
        return int(self.window_rms.shape[1])


def off_reference(off: Mapping[str, np.ndarray] | np.ndarray, rule: StabilityRule = RULE,
                  duration_s: float | None = None) -> OffReference:
    """The reference of a recorded controller-off run (``time`` and ``BoomPlant.tip_<side>``).

    ``duration_s``: the run's planned length (default: its last time)."""
    t = np.asarray(off["time"], dtype=float)
    duration = float(t[-1]) if duration_s is None else float(duration_s)
    n = _check_length(min(duration, float(t[-1])), rule)
    return OffReference(duration, np.array([window_rms(t, off[name], n, rule) for name in TIPS]), rule)


@dataclass(frozen=True)
class Stability:
    """The verdict on one controller-on run.

    stable : no test holds
    reason : why not ("" when stable), each test's finding with its figures
    judged_on : the tests the run was long enough for: "a, b, c, d" or "a, b, d" (fewer than
        10 windows)
    windows : whole windows judged
    harm : largest ratio over windows and tips of the on RMS to ``2 x off RMS + 2 mm`` (> 1: harm)
    growth : largest ratio over the tips of the late to the early median on/off ratio (NaN when
        not tested)
    clamp_share : fraction of the judged time an output sat at its clamp (of the planned run)
    clamp_episode_s : longest stretch at the clamp [s]
    end_stop : a rod entered its end-stop zone
    judged_until_s : the last time judged [s] (before the planned end when the run stopped early)
    """

    stable: bool
    reason: str
    judged_on: str
    windows: int
    harm: float
    growth: float
    clamp_share: float
    clamp_episode_s: float
    end_stop: bool
    judged_until_s: float


def longest_true_run(mask: np.ndarray) -> int:
    """Samples in the longest run of True (sprayboom.controller.robustness.longest_run does the same; not
    imported from there, which would load python-control into every campaign worker)."""
    m = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    d = np.diff(m)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return int(np.max(ends - starts)) if starts.size else 0


@dataclass(frozen=True)
class Limits:
    """The run's own limits: its cylinder stroke and end-stop zone, its output clamp [m]."""

    stroke_m: float
    stop_zone_m: float
    u_max_m: float

    @property
    def free_travel_m(self) -> float:
        return 0.5 * self.stroke_m - self.stop_zone_m


def _bounds_findings(tip_max: float, rod_max: float, limits: Limits, rule: StabilityRule) -> list[str]:
    """Test (a) for the largest excursions of the tips and rods [m] (finiteness apart)."""
    found = []
    if tip_max >= rule.tip_limit_m:
        found.append(f"tip {tip_max:.3f} m >= {rule.tip_limit_m} m")
    if rod_max > limits.free_travel_m:
        found.append(f"rod at {rod_max * 1e3:.1f} mm reached the end stop ({limits.free_travel_m * 1e3:.1f} mm)")
    return found


def _harm(on_rms: np.ndarray, off_rms: np.ndarray, rule: StabilityRule) -> tuple[float, str]:
    """Test (b) over the windows given (rows: tips): the largest ratio and its finding ("" if none)."""
    allowed = rule.harm_factor * off_rms + rule.harm_offset_m
    ratio = on_rms / allowed
    if ratio.size == 0:
        return 0.0, ""
    side, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    worst = float(ratio[side, k])
    if worst <= 1.0:
        return worst, ""
    return worst, (f"tip_{SIDES[side]} RMS {on_rms[side, k] * 1e3:.3g} mm in window {k + 1} "
                   f"({rule.settle_s + k * rule.window_s:g}-{rule.settle_s + (k + 1) * rule.window_s:g} s) exceeds "
                   f"{rule.harm_factor:g} x its {off_rms[side, k] * 1e3:.3g} mm off + {rule.harm_offset_m * 1e3:g} mm")


def _ratio(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(off > 0.0, on / np.where(off > 0.0, off, 1.0), np.where(on > 0.0, np.inf, 1.0))


def _growth(on_rms: np.ndarray, off_rms: np.ndarray, rule: StabilityRule) -> tuple[float, str]:
    """Test (c) (rows: tips): the largest late-to-early ratio of the median on/off ratios and its finding."""
    n = rule.growth_windows
    worst, finding = 0.0, ""
    for side in range(on_rms.shape[0]):
        ratio = _ratio(on_rms[side], off_rms[side])
        early, late = float(np.median(ratio[:n])), float(np.median(ratio[-n:]))
        growth = late / early if early > 0.0 else (np.inf if late > 0.0 else 1.0)
        late_rms = float(np.median(on_rms[side, -n:]))
        if growth > worst:
            worst = growth
        if growth > rule.growth_limit and late_rms > rule.growth_min_rms_m and not finding:
            finding = (f"tip_{SIDES[side]} on/off RMS ratio grows {growth:.2f}x from the first {n} windows to the "
                       f"last {n} (median {early:.2f} to {late:.2f}; limit {rule.growth_limit:g}x), its last RMS "
                       f"{late_rms * 1e3:.3g} mm (limit {rule.growth_min_rms_m * 1e3:g} mm)")
    return worst, finding


def _clamp_findings(share: float, episode_s: float, rule: StabilityRule, at_least: bool) -> list[str]:
    found = []
    if share > rule.clamp_share:
        found.append(f"u at its clamp {'at least ' if at_least else ''}{share * 100:.1f} % of the judged time "
                     f"(limit {rule.clamp_share * 100:g} %)")
    if episode_s > rule.clamp_episode_s:
        found.append(f"u at its clamp for {episode_s:.2f} s at a stretch (limit {rule.clamp_episode_s:g} s)")
    return found


def _judged_samples(duration_s: float, dt: float, rule: StabilityRule) -> int:
    """Samples after settling in the planned run (the clamp share's denominator)."""
    return max(1, int(round((duration_s - rule.settle_s) / dt)) + 1)


def assess_stability(off: OffReference | Mapping[str, np.ndarray] | np.ndarray,
                     on: Mapping[str, np.ndarray] | np.ndarray, *, stroke_m: float, stop_zone_m: float,
                     u_max_m: float, rule: StabilityRule = RULE, duration_s: float | None = None) -> Stability:
    """Judge the controller-on run ``on`` beside the controller-off run ``off``.

    Parameters
    ----------
    off : the controller-off run of the same sample (recorded signals with ``time`` and
        ``BoomPlant.tip_<side>``, or its :class:`OffReference`)
    on : the controller-on run: ``time`` [s], ``BoomPlant.tip_<side>``, ``BoomPlant.rod_<side>``
        and ``BoomController.u_<side>`` [m]; it may end before ``duration_s`` (a run stopped by
        :class:`StabilityMonitor`)
    stroke_m, stop_zone_m : the plant's cylinder stroke and end-stop zone [m]
    u_max_m : the controller's output clamp [m]
    rule : the criterion's numbers
    duration_s : the run's planned length [s] (default: the on run's last time)

    Raises
    ------
    StabilityError
        for a run too short to judge, or a reference from a run of another length.
    """
    limits = Limits(stroke_m, stop_zone_m, u_max_m)
    t = np.asarray(on["time"], dtype=float)
    t_end = float(t[-1])
    duration = t_end if duration_s is None else float(duration_s)
    planned = _check_length(duration, rule)
    reference = off if isinstance(off, OffReference) else off_reference(off, rule, duration)
    if reference.windows < planned or reference.rule != rule:
        raise StabilityError(f"the controller-off reference has {reference.windows} windows of its rule, the "
                             f"{duration:g} s run {planned}")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    n = min(planned, rule.windows(t_end))  # the whole windows the run reached
    growth_tested = rule.tests_growth(duration)
    judged_on = "a, b, c, d" if growth_tested else "a, b, d"
    tips = [np.asarray(on[name], dtype=float) for name in TIPS]
    rods = [np.asarray(on[name], dtype=float) for name in RODS]
    u = [np.asarray(on[name], dtype=float) for name in OUTPUTS]
    if not all(np.all(np.isfinite(x)) for x in tips + rods + u):
        return Stability(False, "a signal is not finite", judged_on, n, math.inf, math.nan, 1.0, t_end, False, t_end)
    rod_max = max(float(np.max(np.abs(x))) for x in rods)
    findings = _bounds_findings(max(float(np.max(np.abs(x))) for x in tips), rod_max, limits, rule)
    end_stop = rod_max > limits.free_travel_m
    on_rms = np.array([window_rms(t, x, n, rule) for x in tips]).reshape(2, n)
    off_rms = reference.window_rms[:, :n]
    harm, found = _harm(on_rms, off_rms, rule)
    findings += [found] if found else []
    growth = math.nan
    if growth_tested and n == planned:
        growth, found = _growth(on_rms, off_rms, rule)
        findings += [found] if found else []
    after = t >= rule.settle_s - 0.5 * dt
    at_clamp = [np.abs(x[after]) >= u_max_m * (1.0 - 1e-9) for x in u]
    share = max(int(np.count_nonzero(m)) for m in at_clamp) / _judged_samples(duration, dt, rule)
    episode = max(longest_true_run(m) for m in at_clamp) * dt
    findings += _clamp_findings(share, episode, rule, at_least=t_end < duration - 0.5 * dt)
    return Stability(not findings, "; ".join(findings), judged_on, n, harm, growth, share, episode, end_stop, t_end)


@dataclass
class StabilityMonitor:
    """Stops a controller-on run as soon as test (a), (b) or (d) holds (module docstring).

    Give it to :func:`sprayboom.cosim.master.simulate_system` as ``monitor`` with ``outputs`` starting
    with :data:`JUDGED`: it is called with each chunk's times and rows and returns True to end
    the run. Judge what was recorded with :func:`assess_stability` (same ``duration_s``): the
    verdict is the full run's, since these tests cannot clear once they hold. ``stopped_at``
    [s] is the time it stopped the run (None: it ran to its end).
    """

    reference: OffReference
    limits: Limits
    duration_s: float
    dt: float
    rule: StabilityRule = RULE
    stopped_at: float | None = None
    _clamped: list[int] = field(default_factory=lambda: [0, 0])
    _streak: list[int] = field(default_factory=lambda: [0, 0])
    _longest: int = 0
    _tips: list[list[np.ndarray]] = field(default_factory=lambda: [[], []])
    _times: list[np.ndarray] = field(default_factory=list)
    _window: int = 0

    def __post_init__(self) -> None:
        self._planned = _check_length(self.duration_s, self.rule)
        self._edges = self.rule.settle_s + self.rule.window_s * np.arange(self._planned + 1) - 0.5 * self.dt
        self._samples = _judged_samples(self.duration_s, self.dt, self.rule)

    def __call__(self, times: np.ndarray, rows: np.ndarray) -> bool:
        if self.stopped_at is not None:
            return True
        if self._holds(np.asarray(times, dtype=float), np.asarray(rows, dtype=float)):
            self.stopped_at = float(times[-1])
            return True
        return False

    def _holds(self, t: np.ndarray, rows: np.ndarray) -> bool:
        tips, rods, u = rows[:, 0:2], rows[:, 2:4], rows[:, 4:6]
        if not np.all(np.isfinite(rows[:, :6])):
            return True
        if _bounds_findings(float(np.max(np.abs(tips))), float(np.max(np.abs(rods))), self.limits, self.rule):
            return True
        judged = t >= self.rule.settle_s - 0.5 * self.dt
        for side in range(2):
            mask = np.abs(u[judged, side]) >= self.limits.u_max_m * (1.0 - 1e-9)
            self._clamped[side] += int(np.count_nonzero(mask))
            # the longest stretch, carried across chunks
            if mask.size:
                if mask.all():
                    self._streak[side] += mask.size
                    self._longest = max(self._longest, self._streak[side])
                else:
                    first_off = int(np.argmin(mask))
                    self._longest = max(self._longest, self._streak[side] + first_off, longest_true_run(mask))
                    last_off = mask.size - 1 - int(np.argmin(mask[::-1]))
                    self._streak[side] = mask.size - 1 - last_off
        share = max(self._clamped) / self._samples
        if _clamp_findings(share, self._longest * self.dt, self.rule, at_least=True):
            return True
        return self._harm_in_windows(t, tips)

    def _harm_in_windows(self, t: np.ndarray, tips: np.ndarray) -> bool:
        self._times.append(t)
        for side in range(2):
            self._tips[side].append(tips[:, side])
        while self._window < self._planned and t[-1] >= self._edges[self._window + 1]:
            times = np.concatenate(self._times)
            k = self._window
            inside = (times >= self._edges[k]) & (times < self._edges[k + 1])
            on = np.array([[rms(np.concatenate(self._tips[side])[inside])] for side in range(2)])
            later = times >= self._edges[k + 1]
            self._times = [times[later]]
            self._tips = [[np.concatenate(self._tips[side])[later]] for side in range(2)]
            self._window += 1
            if _harm(on, self.reference.window_rms[:, k:k + 1], self.rule)[1]:
                return True
        return False


def judged_outputs(extra: Sequence[str] = ()) -> list[str]:
    """The outputs to record for a judged on run, :data:`JUDGED` first (what the monitor reads)."""
    return list(JUDGED) + [name for name in extra if name not in JUDGED]
