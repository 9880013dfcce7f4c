"""One sample of a campaign: its plan, its controller-off run, its controller-on run, its row.

A sample (:class:`Sample`) is a point of the campaign's space with its own seed, track and speed
(:func:`sample_plan`). It runs the four-FMU closed loop twice on the same plant, track and speed:

* with the controller off (:func:`run_off`): the boom on its position loops alone. This run does
  not depend on the controller's design (a switched-off BoomController outputs zero whatever its
  matrices), so it runs once per sample and its :class:`OffRun` serves every design judged on
  that sample (gate (c)'s beta steps and both variants);
* with the controller on (:func:`run_on`), judged beside the off run by the stability criterion
  (:mod:`sprayboom.studies.stability`). With ``early_stop`` the run ends as soon as a test that nothing can
  clear holds (its verdict is the full run's).

:func:`run_sample` does both and gives the sample's row (:data:`sprayboom.studies.campaign_spec.METRIC_COLUMNS`).
Any failure (a refused parameter, an FMU error) becomes the row's ``error``.

Figures (tip RMS, reductions) are about the mean after :data:`sprayboom.studies.stability.SETTLE_S`
(5 s) over the whole run; for a run stopped early, over the whole seconds it ran, for the off
run too (from its per-second sums), so that the two are compared over the same span.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.stats import qmc

from sprayboom.common.errors import StudyError, one_line
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.variables import describe_fmu
from sprayboom.models.suspension import COMPONENTS, boom_suspension
from sprayboom.models.profiles import write_profile_csv
from sprayboom.models.tracks import ARTIFICIAL_TRACK_N_MIN, ISO8608_CLASSES, ROUGH, SMOOTH, TrackSpec, generate_track
from sprayboom.studies.campaign_spec import (BUILTIN_NAMES, ISO_LENGTH_UNIT_M, ISO_NAMES, METRIC_COLUMNS, SPEED, CampaignSpec,
                                             track_kind)
from sprayboom.studies.stability import (JUDGED, RULE, SETTLE_S, Limits, OffReference, StabilityMonitor, assess_stability,
                                         off_reference)

FMI_VERSION = 2
SIDES = ("left", "right")
#: What every run records: the criterion's signals first (the monitor reads them), then the pressures.
RECORD = JUDGED + tuple(f"BoomPlant.{q}_{s}" for q in ("pA", "pB") for s in SIDES)
#: Length [s] of the chunks a monitored run is judged after (a stop lands on a multiple of it).
MONITOR_INTERVAL_S = 5.0
#: Blocks [s] of the per-second sums that give the RMS over a part of a run.
BLOCK_S = 1.0


@dataclass(frozen=True)
class SampleFiles:
    """Where a sample's files are: each model's FMU (archive or extracted folder) and the folder
    that the samples' CSV profile paths (:attr:`Sample.profile`) are relative to."""

    fmus: Mapping[str, Path]
    profiles: Path
    #: a folder to keep the generated ISO tracks in, so that a sample's runs on one worker
    #: generate its track once (None: each run generates it into a temporary folder)
    tracks: Path | None = None

    @classmethod
    def of(cls, root: "str | Path | SampleFiles") -> "SampleFiles":
        """``root`` as is, or the files of a folder with ``fmi2/<Model>.fmu`` and the profiles."""
        if isinstance(root, SampleFiles):
            return root
        root = Path(root)
        return cls({m: root / f"fmi{FMI_VERSION}" / f"{m}.fmu" for m in COMPONENTS}, root)


@dataclass(frozen=True)
class Sample:
    """One sample: its index, seed, track, speed [m/s] and the varied values (without speed).

    ``profile`` is the CSV profile's path inside the task's file set (CSV tracks only).
    """

    index: int
    seed: int
    track: str
    speed_m_s: float
    values: Mapping[str, Any]
    profile: str | None = None


def sample_seed(campaign_seed: int, index: int) -> int:
    """The seed of sample ``index`` (:mod:`sprayboom.studies.campaign`, Seeds)."""
    return int(np.random.SeedSequence(campaign_seed, spawn_key=(index,)).generate_state(1)[0])


def default_speed(track: str) -> float:
    """A track's test speed [m/s]: rough 5 km/h, smooth 12 km/h, ISO and CSV tracks 5 km/h."""
    return SMOOTH.speed_m_s if track == "smooth" else ROUGH.speed_m_s


def profile_name(position: int, entry: str | Path) -> str:
    """Where the CSV profile of ``tracks[position]`` lies in a task's file set."""
    return f"profiles/{position}-{Path(entry).name}"


def sample_plan(spec: CampaignSpec, values: Mapping[str, Sequence[Any]] | None = None) -> list[Sample]:
    """The samples of a campaign, in order.

    Parameters
    ----------
    spec : a checked spec
    values : the [values] typed by their variables (:func:`sprayboom.studies.campaign_spec.check_variables`;
        default: as given)
    """
    values = dict(spec.values if values is None else values)
    names = list(spec.ranges)
    low = np.array([spec.ranges[n][0] for n in names], dtype=float)
    high = np.array([spec.ranges[n][1] for n in names], dtype=float)
    if names and spec.sampling == "lhs":
        unit = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(spec.seed)).random(spec.samples)
    plan = []
    for i in range(spec.samples):
        seed = sample_seed(spec.seed, i)
        chosen: dict[str, Any] = {}
        if names:
            u = unit[i] if spec.sampling == "lhs" else np.random.default_rng(
                np.random.SeedSequence(spec.seed, spawn_key=(i,))).random(len(names))
            chosen.update({n: float(x) for n, x in zip(names, low + u * (high - low))})
        chosen.update({n: items[i % len(items)] for n, items in values.items()})
        position = i % len(spec.tracks)
        track = str(spec.tracks[position])
        speed = float(chosen.pop(SPEED)) if SPEED in chosen else default_speed(track)
        profile = profile_name(position, track) if track_kind(track) == "csv" else None
        plan.append(Sample(i, seed, track, speed, chosen, profile))
    return plan


def iso_track(letter: str, seed: int, speed_m_s: float, distance_m: float) -> TrackSpec:
    """The ISO 8608 class ``letter`` track of a sample: the built-in tracks' band and spacing, the
    class's geometric-mean level, at least ``distance_m`` long (a multiple of 100 m)."""
    length = ISO_LENGTH_UNIT_M * max(1, math.ceil(distance_m / ISO_LENGTH_UNIT_M - 1e-9))
    return TrackSpec(name=f"ISO-{letter}", length_m=length, spacing_m=ROUGH.spacing_m, road_class=letter,
                     gd_n0=ISO8608_CLASSES[letter][1], n_min=ARTIFICIAL_TRACK_N_MIN, n_max=ROUGH.n_max,
                     seed=seed, speed_m_s=speed_m_s)


# ----------------------------------------------------------------------------- figures over spans


def block_sums(time: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Count, sum and sum of squares of ``x`` per block of :data:`BLOCK_S` from :data:`SETTLE_S`
    (rows; block j holds ``SETTLE_S + j <= t < SETTLE_S + j + 1``, within half a sample)."""
    t = np.asarray(time, dtype=float)
    half = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    keep = t >= SETTLE_S - half
    block = np.floor((t[keep] - SETTLE_S + half) / BLOCK_S).astype(np.int64)
    v = np.asarray(x, dtype=float)[keep]
    return np.stack([np.bincount(block).astype(float), np.bincount(block, v), np.bincount(block, v * v)])


def span_rms(sums: np.ndarray, blocks: int) -> float:
    """RMS about the mean over the first ``blocks`` blocks of :func:`block_sums` (NaN for none)."""
    n, s1, s2 = sums[:, :blocks].sum(axis=1) if blocks > 0 else (0.0, 0.0, 0.0)
    if n <= 0:
        return math.nan
    mean = s1 / n
    return math.sqrt(max(s2 / n - mean * mean, 0.0))


def _rms_after_settling(run: np.ndarray, name: str) -> float:
    return float(np.std(run[name][run["time"] >= SETTLE_S]))


# ----------------------------------------------------------------------------- the runs


@dataclass(frozen=True)
class OffRun:
    """What a sample's controller-off run leaves for the controller-on runs judged beside it.

    ``reference``: the criterion's windows; ``tip_rms``: each tip's RMS after settling [m];
    ``sums``: each tip's :func:`block_sums`; ``stable_off``, ``stability_reason_off``: the
    criterion applied to the off run as if it were the on run (a negative control of the
    criterion); ``error``: why the run failed ("" if it did not); ``wall_s``: its wall time.
    """

    sample: int
    duration_s: float
    reference: OffReference | None
    tip_rms: tuple[float, float]
    sums: tuple[np.ndarray, np.ndarray]
    stable_off: bool
    stability_reason_off: str
    wall_s: float
    error: str = ""

    @classmethod
    def failed(cls, sample: int, duration_s: float, error: str, wall_s: float = 0.0) -> "OffRun":
        """The off run of a sample that could not run (``error`` says why)."""
        return cls(sample, duration_s, None, (math.nan, math.nan), (), False, "", wall_s, error)


def _limits(files: SampleFiles, sample: Sample) -> Limits:
    plant, controller = files.fmus["BoomPlant"], files.fmus["BoomController"]

    def value(name: str, fmu: Path) -> float:
        return float(sample.values.get(name, describe_fmu(fmu).variables[name.split(".", 1)[1]].start))

    return Limits(value("BoomPlant.stroke", plant), value("BoomPlant.stop_zone", plant),
                  value("BoomController.u_max", controller))


def _iso_profile(spec: TrackSpec, folder: Path) -> Path:
    """The CSV profile of an ISO track in ``folder``, written there once (under the spec's
    digest; written whole, then renamed)."""
    digest = hashlib.sha256(repr(spec).encode()).hexdigest()[:20]
    path = folder / f"{spec.name}-{digest}.csv"
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f"{path.name}.{os.getpid()}.part")
        write_profile_csv(partial, generate_track(spec))
        os.replace(partial, path)
    return path


def _simulate(files: SampleFiles, sample: Sample, duration_s: float, step_s: float, enabled: bool,
              monitor: StabilityMonitor | None = None) -> np.ndarray:
    """One run of the sample's system, the controller on or off."""
    with tempfile.TemporaryDirectory(prefix="sprayboom-sample-") as tmp:
        parameters = dict(sample.values)
        kind = track_kind(sample.track)
        if kind == "builtin":
            track = BUILTIN_NAMES[sample.track]
        else:
            track = 0
            if kind == "csv":
                profile = files.profiles / sample.profile
            else:
                spec = iso_track(ISO_NAMES[sample.track], sample.seed, sample.speed_m_s, sample.speed_m_s * duration_s)
                profile = _iso_profile(spec, Path(tmp) if files.tracks is None else files.tracks)
            parameters["Track.profile"] = str(profile)
        system = boom_suspension(files.profiles, FMI_VERSION, track=track, speed_m_s=sample.speed_m_s,
                                 controller_enabled=enabled, parameters=parameters, fmus=files.fmus)
        return simulate_system(system, duration_s, step_s, outputs=list(RECORD), progress=False, engine="auto",
                               monitor=monitor, monitor_interval=MONITOR_INTERVAL_S if monitor else None)


def run_off(root: "str | Path | SampleFiles", sample: Sample, duration_s: float, step_s: float) -> OffRun:
    """The sample's controller-off run (module docstring); a failure is the result's ``error``.

    ``root``: a folder with ``fmi2/<Model>.fmu`` (and the CSV profiles), or :class:`SampleFiles`."""
    began = time.perf_counter()
    try:
        root = SampleFiles.of(root)
        off = _simulate(root, sample, duration_s, step_s, enabled=False)
        _check_finite(off, "off")
        reference = off_reference(off, RULE, duration_s)
        limits = _limits(root, sample)
        null = assess_stability(reference, off, stroke_m=limits.stroke_m, stop_zone_m=limits.stop_zone_m,
                                u_max_m=limits.u_max_m, duration_s=duration_s)
        return OffRun(sample.index, duration_s, reference,
                      tuple(_rms_after_settling(off, f"BoomPlant.tip_{s}") for s in SIDES),
                      tuple(block_sums(off["time"], off[f"BoomPlant.tip_{s}"]) for s in SIDES),
                      null.stable, null.reason, time.perf_counter() - began)
    except Exception as exc:  # any failure is this sample's, never the campaign's
        return OffRun.failed(sample.index, duration_s, error_text(exc), time.perf_counter() - began)


def _check_finite(run: np.ndarray, label: str) -> None:
    for name in RECORD[len(JUDGED):]:  # the criterion judges its own signals; the others must be finite
        bad = ~np.isfinite(run[name])
        if bad.any():
            raise StudyError(f"{name} is not finite from t = {run['time'][np.argmax(bad)]:g} s (controller {label})")


def run_on(root: "str | Path | SampleFiles", sample: Sample, off: OffRun, duration_s: float, step_s: float,
           early_stop: bool = True) -> dict[str, Any]:
    """The sample's controller-on run judged beside ``off``: the figures of its row."""
    root = SampleFiles.of(root)
    if off.error:
        raise StudyError(f"the controller-off run failed: {off.error}")
    if off.duration_s != duration_s or off.sample != sample.index:
        raise StudyError(f"the controller-off run given is of sample {off.sample}, {off.duration_s:g} s; this is "
                         f"sample {sample.index}, {duration_s:g} s")
    limits = _limits(root, sample)
    monitor = StabilityMonitor(off.reference, limits, duration_s, step_s) if early_stop else None
    on = _simulate(root, sample, duration_s, step_s, enabled=True, monitor=monitor)
    _check_finite(on, "on")
    verdict = assess_stability(off.reference, on, stroke_m=limits.stroke_m, stop_zone_m=limits.stop_zone_m,
                               u_max_m=limits.u_max_m, duration_s=duration_s)
    t_end = float(on["time"][-1])
    out: dict[str, Any] = {"stable": verdict.stable, "stability_reason": verdict.reason,
                           "judged_on": verdict.judged_on, "judged_s": t_end, "harm": float(verdict.harm),
                           "growth": float(verdict.growth), "clamp_share": verdict.clamp_share,
                           "stable_off": off.stable_off, "stability_reason_off": off.stability_reason_off}
    rms = {}
    if t_end >= duration_s - 0.5 * step_s:
        for i, side in enumerate(SIDES):
            rms["off", side], rms["on", side] = off.tip_rms[i], _rms_after_settling(on, f"BoomPlant.tip_{side}")
    else:  # stopped early: both over the whole seconds it ran
        blocks = int(math.floor((t_end - SETTLE_S) / BLOCK_S + 1e-9))
        for i, side in enumerate(SIDES):
            rms["off", side] = span_rms(off.sums[i], blocks)
            rms["on", side] = span_rms(block_sums(on["time"], on[f"BoomPlant.tip_{side}"]), blocks)
    for label in ("off", "on"):
        for side in SIDES:
            out[f"tip_rms_{label}_{side}"] = rms[label, side]
    for side in SIDES:
        out[f"reduction_{side}"] = rms["off", side] / rms["on", side]
    out["reduction"] = float(np.sqrt(np.mean([rms["off", s] ** 2 for s in SIDES]))
                             / np.sqrt(np.mean([rms["on", s] ** 2 for s in SIDES])))
    out["rod_max_on"] = max(float(np.max(np.abs(on[f"BoomPlant.rod_{s}"]))) for s in SIDES)
    out["p_max_on"] = max(float(np.max(on[f"BoomPlant.{c}_{s}"])) for c in ("pA", "pB") for s in SIDES)
    return out


def run_sample(root: "str | Path | SampleFiles", sample: Sample, duration_s: float, step_s: float, off: OffRun | None = None,
               early_stop: bool = True) -> dict[str, Any]:
    """Run one sample with the controller off (unless ``off`` is given) and on; its row.

    Parameters
    ----------
    root : folder with ``fmi2/<Model>.fmu`` (and the CSV profiles of the file set), or
        :class:`SampleFiles`
    sample : what to run
    duration_s, step_s : run length and communication step [s]
    off : the sample's controller-off run, when it ran already (:func:`run_off`)
    early_stop : end the controller-on run as soon as its verdict is certain (unstable)

    Any failure becomes the row's ``error``; only Ctrl-C (KeyboardInterrupt) propagates.
    """
    began = time.perf_counter()
    row = blank_row(sample)
    try:
        off = off if off is not None else run_off(root, sample, duration_s, step_s)
        if off.error:  # the sample's own failure, as the off run met it
            row["error"] = off.error
        else:
            row.update(run_on(root, sample, off, duration_s, step_s, early_stop))
    except Exception as exc:  # any failure is this sample's, never the campaign's
        row["error"] = error_text(exc)
    row["wall_s"] = time.perf_counter() - began
    return row


def blank_row(sample: Sample, error: str = "") -> dict[str, Any]:
    """A sample's row without figures: what a sample that fails reports."""
    row: dict[str, Any] = {"sample": sample.index, "seed": sample.seed, **sample.values, "track": sample.track,
                           SPEED: sample.speed_m_s}
    row.update({c: math.nan for c in METRIC_COLUMNS if c not in row})
    row.update(stable=False, stability_reason="", judged_on="", stable_off=False, stability_reason_off="",
               error=error)
    return row


def error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {one_line(exc)}"
