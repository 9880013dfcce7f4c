"""Campaigns: many closed-loop runs over a declared parameter space, on dask.distributed.

A campaign is a :class:`CampaignSpec` (in Python, or a TOML file read by
:func:`read_campaign_spec`). Each of its samples runs the four-FMU closed loop
(:func:`models.suspension.boom_suspension`) twice on the same plant, track and speed, with the
controller off and on (:func:`run_sample`), and becomes one row of the table
(:data:`METRIC_COLUMNS`). :func:`run_campaign` runs the samples on a dask cluster
(:mod:`cosim.cluster`: a local one, or an existing one), each task carrying the FMUs as bytes.

The spec (TOML)
---------------
::

    [campaign]
    samples = 8              # number of samples (int >= 1)
    seed = 2026              # campaign seed (int >= 0)
    duration = 20.0          # length of each run [s] (at least 20 s: 5 s settling, then three thirds of 5 s
                             # for the stability criterion)
    step = 1e-3              # communication step [s] (default 1e-3)
    design = "design.json"   # controller design file (default: the shipped controller)
    tracks = ["rough", "smooth", "ISO-C", "profiles/field.csv"]   # default ["rough"]
    sampling = "lhs"         # "lhs" (default) or "uniform"

    [ranges]                 # "Component.variable" = [low, high], real parameters
    "BoomPlant.F_coulomb" = [100.0, 400.0]
    speed = [0.83, 2.78]     # forward speed [m/s]: Track.speed and Tractor.speed alike

    [values]                 # "Component.variable" = [v1, v2, ...], cycled through the samples
    "BoomController.u_max" = [0.08, 0.12]

* ``[ranges]`` are sampled uniformly over [low, high]: by default as one Latin hypercube of
  ``samples`` points over all ranges (``scipy.stats.qmc.LatinHypercube`` seeded with the
  campaign seed), so each range is covered evenly; ``sampling = "uniform"`` draws each sample's
  point independently from its own seed instead, so that sample i does not depend on the number
  of samples (a campaign can then be extended with ``--resume``).
* ``[values]`` are cycled: sample i takes entry ``i mod len`` of each list (not crossed); the
  ``tracks`` list is cycled the same way.
* tracks: ``"rough"`` and ``"smooth"`` are the built-in tracks (Track.track 2 and 1, at their test
  speeds 5 and 12 km/h); ``"ISO-A"`` .. ``"ISO-H"`` an ISO 8608 profile of that class
  (:func:`models.tracks.generate_track`, the built-in tracks' band and spacing) generated on the
  worker from the sample's seed, as long as the run's distance (a multiple of 100 m), so it
  does not repeat; anything else is a CSV profile file (header ``distance,z_left,z_right``, the
  path relative to the spec file), whose bytes travel with the tasks. ISO and CSV tracks run at
  5 km/h unless ``speed`` is given.
* A ``Component.variable`` must be a parameter of that component's FMU; its values are typed by
  the variable (:func:`common.values.parse_value`). ``BoomController.enabled``, ``Track.track``,
  ``Track.profile``, ``Track.speed`` and ``Tractor.speed`` are set by the campaign itself (use
  ``tracks`` and ``speed``). Values are not range-checked here: the FMU judges them, and a value
  it refuses makes that sample an error row.
* In TOML a dotted key must be quoted (``"BoomPlant.F_coulomb" = ...``); an unquoted one
  (``BoomPlant.F_coulomb = ...``) is a nested table, which is read the same way.

Every mistake raises :class:`CampaignSpecError` naming the file and the key.

Seeds
-----
Sample i has its own seed (the ``seed`` column): ``numpy.random.SeedSequence(seed,
spawn_key=(i,))``'s first 32-bit word. It is the seed of the sample's ISO track, and with
``sampling = "uniform"`` its point in the ranges comes from ``default_rng`` of the same
SeedSequence. A sample is therefore the same wherever and whenever it runs.

Results
-------
One row per sample (:data:`METRIC_COLUMNS`; displacements in m, pressures in Pa): the tip RMS
about the mean after :data:`studies.stability.SETTLE_S`, off and on, left and right, their ratios,
``reduction`` = the RMS over both tips off / on (``sqrt(mean(off_l^2, off_r^2)) /
sqrt(mean(on_l^2, on_r^2))``, the figure of the quantiles), the largest rod excursion and chamber
pressure with the controller on, and the verdict of :func:`studies.stability.assess_stability`
(``stable``, ``stability_reason``, ``growth``, ``clamp_share``) with the run's own stroke,
end-stop zone and clamp; ``stable_off`` and ``stability_reason_off`` are the same criterion
applied to the controller-off run on its own (no control at all), a diagnostic of the criterion. A sample that cannot be run (a refused parameter, an FMU error, a
non-finite signal, a worker that keeps dying) gives a row with ``error`` set, ``stable`` false and
no figures; it never stops the campaign.

With an output folder the rows go to ``DIR/campaign.csv`` as they finish (each row written whole
and flushed, so Ctrl-C leaves a valid partial file), beside ``DIR/campaign.spec.json`` (what the
campaign is: spec, design and FMU identity); at the end the file is rewritten sorted by sample.
``resume=True`` keeps the rows of a file written by the same campaign and runs only the rest.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import tempfile
import time
import tomllib
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import tomli_w
from scipy.stats import qmc

from common.errors import InputError, SprayboomError, StudyError, one_line
from common.values import parse_value, value_kind
from cosim.cluster import FileSet, cluster_client, map_completed
from cosim.master import simulate_system
from cosim.variables import FmuVariable, describe_fmu
from fmubuild.build import build_all
from fmubuild.design_file import read_design_file
from models.suspension import COMPONENTS, boom_suspension
from models.tracks import (ARTIFICIAL_TRACK_N_MIN, ISO8608_CLASSES, ROUGH, SMOOTH, TrackSpec,
                           generate_track, read_profile_csv, write_profile_csv)
from studies.stability import SETTLE_S, assess_stability, shortest_judged_run_s

if TYPE_CHECKING:
    from distributed import Client

#: The pseudo-variable of the forward speed [m/s] (Track.speed and Tractor.speed alike).
SPEED = "speed"
#: Sampling schemes of the ranges; the first is the default.
SAMPLINGS = ("lhs", "uniform")
#: Built-in track names -> Track.track.
BUILTIN_NAMES = {"rough": 2, "smooth": 1}
#: ISO 8608 class tracks generated per sample.
ISO_NAMES = {f"ISO-{letter}": letter for letter in ISO8608_CLASSES}
#: Variables the campaign sets itself, and what to use instead.
RESERVED = {
    "BoomController.enabled": "each sample runs with the controller off and on",
    "Track.track": "give the track in campaign.tracks",
    "Track.profile": "give a CSV profile's path in campaign.tracks",
    "Track.speed": f"use {SPEED!r}, which sets Track.speed and Tractor.speed alike",
    "Tractor.speed": f"use {SPEED!r}, which sets Track.speed and Tractor.speed alike",
}
#: ISO 8608 tracks are a multiple of this long [m], so that a run does not repeat its track.
ISO_LENGTH_UNIT_M = 100.0

CSV_NAME = "campaign.csv"
SPEC_NAME = "campaign.spec.json"
FMI_VERSION = 2

#: Columns after the sample, seed and varied ones (units: m, Pa, s).
METRIC_COLUMNS = ("track", SPEED, "stable", "stability_reason", "growth", "clamp_share", "stable_off",
                  "stability_reason_off",
                  "tip_rms_off_left", "tip_rms_off_right", "tip_rms_on_left", "tip_rms_on_right",
                  "reduction_left", "reduction_right", "reduction", "rod_max_on", "p_max_on", "wall_s", "error")
_TEXT_COLUMNS = ("track", "stability_reason", "stability_reason_off", "error")
_SIDES = ("left", "right")
RECORD = tuple(f"BoomPlant.{q}_{s}" for q in ("tip", "rod", "pA", "pB") for s in _SIDES) + tuple(
    f"BoomController.u_{s}" for s in _SIDES)


class CampaignSpecError(StudyError):
    """A campaign spec is wrong; the message starts with the file (or ``CampaignSpec``) and the key."""

    def __init__(self, source: str | Path, key: str, message: str) -> None:
        self.source, self.key = str(source), key
        super().__init__(f"{source}: {key}: {message}")


class CampaignFileError(StudyError):
    """A campaign's output folder holds files this campaign cannot resume from."""


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs (module docstring).

    Parameters
    ----------
    samples : number of samples
    seed : campaign seed
    duration_s : length of each run [s]
    step_s : communication step [s]
    design : controller design file (None: the shipped controller)
    tracks : track names or CSV profile paths, cycled through the samples
    ranges : ``Component.variable`` (or ``speed``) -> (low, high), sampled uniformly
    values : ``Component.variable`` (or ``speed``) -> values, cycled through the samples
    sampling : ``"lhs"`` (Latin hypercube, default) or ``"uniform"``
    source : where the spec came from, for messages
    """

    samples: int
    seed: int
    duration_s: float
    step_s: float = 1e-3
    design: str | Path | None = None
    tracks: Sequence[str | Path] = ("rough",)
    ranges: Mapping[str, Sequence[float]] = field(default_factory=dict)
    values: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    sampling: str = "lhs"
    source: str = "CampaignSpec"

    @property
    def varied(self) -> tuple[str, ...]:
        """The varied names, ranges first, in the spec's order (``speed`` included)."""
        return tuple(self.ranges) + tuple(k for k in self.values if k not in self.ranges)

    @property
    def columns(self) -> tuple[str, ...]:
        """The table's columns: sample, seed, the varied variables, then :data:`METRIC_COLUMNS`."""
        return ("sample", "seed", *[k for k in self.varied if k != SPEED], *METRIC_COLUMNS)


# ----------------------------------------------------------------------------- the spec


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _quoted(section: str, name: str) -> str:
    return f'{section}."{name}"' if "." in name else f"{section}.{name}"


def _check_name(spec: CampaignSpec, section: str, name: Any) -> None:
    if not isinstance(name, str):
        raise CampaignSpecError(spec.source, f"{section}.{name!r}", "names must be text")
    key = _quoted(section, name)
    if name == SPEED:
        return
    component, dot, variable = name.partition(".")
    if not dot or not variable:
        raise CampaignSpecError(spec.source, key, f"give 'Component.variable' (components: {', '.join(COMPONENTS)}) "
                                              f"or {SPEED!r}")
    if component not in COMPONENTS:
        raise CampaignSpecError(spec.source, key, f"no component {component!r} (components: {', '.join(COMPONENTS)})")
    if name in RESERVED:
        raise CampaignSpecError(spec.source, key, f"set by the campaign: {RESERVED[name]}")


def track_kind(entry: str | Path) -> str:
    """``"builtin"``, ``"iso"`` or ``"csv"`` for a ``tracks`` entry."""
    if str(entry) in BUILTIN_NAMES:
        return "builtin"
    if str(entry) in ISO_NAMES:
        return "iso"
    return "csv"


def check_spec(spec: CampaignSpec) -> None:
    """Check everything of a spec that needs no FMU (:func:`check_variables` does the rest).

    Raises
    ------
    CampaignSpecError
        naming the spec's source and the key.
    """
    src = spec.source
    if not _is_int(spec.samples) or spec.samples < 1:
        raise CampaignSpecError(src, "campaign.samples", f"{spec.samples!r} must be an integer >= 1")
    if not _is_int(spec.seed) or spec.seed < 0:
        raise CampaignSpecError(src, "campaign.seed", f"{spec.seed!r} must be an integer >= 0")
    if not (_is_number(spec.step_s) and math.isfinite(spec.step_s) and spec.step_s > 0):
        raise CampaignSpecError(src, "campaign.step", f"{spec.step_s!r} must be a number > 0 [s]")
    shortest = shortest_judged_run_s()
    if not (_is_number(spec.duration_s) and math.isfinite(spec.duration_s) and spec.duration_s >= shortest):
        raise CampaignSpecError(src, "campaign.duration", f"{spec.duration_s!r} must be a number >= {shortest:g} [s] "
                                                          f"(the stability criterion judges three thirds of at least "
                                                          f"5 s after {SETTLE_S:g} s of settling)")
    steps = round(spec.duration_s / spec.step_s)
    if abs(steps * spec.step_s - spec.duration_s) > 1e-9 * spec.duration_s:
        raise CampaignSpecError(src, "campaign.duration", f"{spec.duration_s!r} s is not a multiple of the step "
                                                          f"{spec.step_s!r} s")
    if spec.sampling not in SAMPLINGS:
        raise CampaignSpecError(src, "campaign.sampling", f"{spec.sampling!r} must be one of {', '.join(SAMPLINGS)}")
    if spec.design is not None:
        try:
            read_design_file(spec.design)
        except (SprayboomError, OSError) as exc:
            raise CampaignSpecError(src, "campaign.design", one_line(exc)) from exc
    if isinstance(spec.tracks, (str, Path)) or not len(spec.tracks):
        raise CampaignSpecError(src, "campaign.tracks", "give a non-empty list of tracks (rough, smooth, "
                                                        "ISO-A..ISO-H or CSV profile paths)")
    for i, entry in enumerate(spec.tracks):
        key = f"campaign.tracks[{i}]"
        if not isinstance(entry, (str, Path)):
            raise CampaignSpecError(src, key, f"{entry!r} must be a track name or a CSV path")
        if track_kind(entry) == "csv":
            if not str(entry).lower().endswith(".csv"):
                raise CampaignSpecError(src, key, f"{str(entry)!r} is no track: give rough, smooth, ISO-A..ISO-H "
                                                  "or the path of a .csv profile")
            try:
                read_profile_csv(entry)
            except SprayboomError as exc:
                raise CampaignSpecError(src, key, one_line(exc)) from exc
    for name, bounds in spec.ranges.items():
        _check_name(spec, "ranges", name)
        key = _quoted("ranges", name)
        if (isinstance(bounds, (str, bytes)) or not hasattr(bounds, "__len__") or len(bounds) != 2
                or not all(_is_number(b) and math.isfinite(b) for b in bounds)):
            raise CampaignSpecError(src, key, f"{bounds!r} must be [low, high], two finite numbers")
        if not bounds[0] < bounds[1]:
            raise CampaignSpecError(src, key, f"low {bounds[0]!r} must be below high {bounds[1]!r}")
        if name == SPEED and not bounds[0] > 0:
            raise CampaignSpecError(src, key, f"speeds must be > 0 [m/s], not {bounds[0]!r}")
    for name, items in spec.values.items():
        _check_name(spec, "values", name)
        key = _quoted("values", name)
        if name in spec.ranges:
            raise CampaignSpecError(src, key, "given in [ranges] too; vary it in one of them")
        if isinstance(items, (str, bytes, Mapping)) or not hasattr(items, "__len__") or not len(items):
            raise CampaignSpecError(src, key, f"{items!r} must be a non-empty list of values")
        if any(isinstance(v, (list, tuple, dict, Mapping)) for v in items):
            raise CampaignSpecError(src, key, "the values must be single numbers, booleans or texts")
        if name == SPEED and not all(_is_number(v) and math.isfinite(v) and v > 0 for v in items):
            raise CampaignSpecError(src, key, f"speeds must be numbers > 0 [m/s], not {list(items)!r}")


def check_variables(spec: CampaignSpec, variables: Mapping[str, Mapping[str, FmuVariable]]) -> dict[str, Any]:
    """Check the varied names against the FMUs' model descriptions; type the values.

    Parameters
    ----------
    spec : a spec that passed :func:`check_spec`
    variables : component -> its FMU's variables (:func:`cosim.variables.describe_fmu`)

    Returns
    -------
    dict
        ``"types"``: name -> FMI type of each varied name (Real for ``speed``) and
        ``"values"``: name -> the [values] typed by their variable.

    Raises
    ------
    CampaignSpecError
        for a variable the FMU lacks, one that is not a parameter, a range over a variable
        that is not real, or a value the variable's type does not accept.
    """
    types, typed = {}, {}
    for section, table in (("ranges", spec.ranges), ("values", spec.values)):
        for name in table:
            key = _quoted(section, name)
            if name == SPEED:
                types[name] = "Real"
            else:
                component, variable = name.split(".", 1)
                known = variables[component]
                if variable not in known:
                    close = [v for v in known if v.lower() == variable.lower()]
                    hint = f" (did you mean {close[0]!r}?)" if close else ""
                    raise CampaignSpecError(spec.source, key, f"the {component} FMU has no variable {variable!r}{hint}")
                v = known[variable]
                if v.causality != "parameter":
                    raise CampaignSpecError(spec.source, key, f"{name} is an {v.causality}, not a parameter")
                types[name] = v.type
                if section == "ranges" and not v.is_real:
                    raise CampaignSpecError(spec.source, key, f"{name} is of type {v.type}: ranges are for real "
                                                              "parameters, give its values in [values]")
            if section == "values":
                try:
                    typed[name] = tuple(parse_value(x, types[name], name) for x in table[name])
                except InputError as exc:
                    raise CampaignSpecError(spec.source, key, str(exc)) from exc
    return {"types": types, "values": typed}


def _flatten(section: str, table: Mapping[str, Any], source: Path) -> dict[str, Any]:
    """``[ranges]``/``[values]`` with nested tables (unquoted dotted keys) as ``Component.variable``."""
    out: dict[str, Any] = {}
    for name, value in table.items():
        if isinstance(value, Mapping):
            for inner, item in value.items():
                if isinstance(item, Mapping):
                    raise CampaignSpecError(source, _quoted(section, f"{name}.{inner}"),
                                            "give 'Component.variable' = [...] (one dot)")
                out[f"{name}.{inner}"] = item
        else:
            out[name] = value
    return out


_CAMPAIGN_KEYS = {"samples": "samples", "seed": "seed", "duration": "duration_s", "step": "step_s",
                  "design": "design", "tracks": "tracks", "sampling": "sampling"}
_REQUIRED = ("samples", "seed", "duration")


def read_campaign_spec(path: str | Path) -> CampaignSpec:
    """Read and check a TOML campaign spec (format in the module docstring).

    Relative paths (design, CSV tracks) are taken from the spec file's folder. The variables are
    checked against the FMUs by :func:`run_campaign`, before any sample runs.

    Raises
    ------
    CampaignSpecError
        naming the file and the key, for any unknown, missing or wrong entry.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CampaignSpecError(path, "(file)", f"cannot read: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CampaignSpecError(path, "(file)", f"not valid TOML: {exc}") from exc
    unknown = set(doc) - {"campaign", "ranges", "values"}
    if unknown:
        raise CampaignSpecError(path, sorted(unknown)[0], "unknown section (sections: campaign, ranges, values)")
    for section in ("campaign", "ranges", "values"):
        if section in doc and not isinstance(doc[section], Mapping):
            raise CampaignSpecError(path, section, "must be a table ([" + section + "])")
    campaign = doc.get("campaign")
    if campaign is None:
        raise CampaignSpecError(path, "campaign", "missing: the [campaign] table gives samples, seed and duration")
    for key in campaign:
        if key not in _CAMPAIGN_KEYS:
            raise CampaignSpecError(path, f"campaign.{key}", f"unknown key (keys: {', '.join(_CAMPAIGN_KEYS)})")
    for key in _REQUIRED:
        if key not in campaign:
            raise CampaignSpecError(path, f"campaign.{key}", "missing")
    fields = {_CAMPAIGN_KEYS[k]: v for k, v in campaign.items()}
    base = path.resolve().parent
    if "design" in fields:
        if not isinstance(fields["design"], str):
            raise CampaignSpecError(path, "campaign.design", f"{fields['design']!r} must be the path of a design file")
        fields["design"] = str(base / fields["design"])
    if "tracks" in fields:
        tracks = fields["tracks"]
        if not isinstance(tracks, list):
            raise CampaignSpecError(path, "campaign.tracks", f"{tracks!r} must be a list, e.g. [\"rough\", \"ISO-C\"]")
        fields["tracks"] = tuple(str(base / t) if isinstance(t, str) and track_kind(t) == "csv" else t for t in tracks)
    spec = CampaignSpec(**fields, ranges=_flatten("ranges", doc.get("ranges", {}), path),
                        values=_flatten("values", doc.get("values", {}), path), source=str(path))
    check_spec(spec)
    return spec


def write_campaign_spec(spec: CampaignSpec, path: str | Path) -> Path:
    """Write ``spec`` as a TOML file that :func:`read_campaign_spec` reads back to the same spec.

    The design and CSV track paths are written relative to the file's folder when they lie
    below it, absolute otherwise. Returns ``path``.
    """
    check_spec(spec)
    path = Path(path)
    base = path.resolve().parent

    def where(p: str | Path) -> str:
        p = Path(p).resolve()
        return p.relative_to(base).as_posix() if p.is_relative_to(base) else str(p)

    campaign: dict[str, Any] = {"samples": spec.samples, "seed": spec.seed, "duration": float(spec.duration_s),
                                "step": float(spec.step_s), "sampling": spec.sampling,
                                "tracks": [where(t) if track_kind(t) == "csv" else str(t) for t in spec.tracks]}
    if spec.design is not None:
        campaign["design"] = where(spec.design)
    doc: dict[str, Any] = {"campaign": campaign}
    if spec.ranges:
        doc["ranges"] = {k: [float(v) for v in r] for k, r in spec.ranges.items()}
    if spec.values:
        doc["values"] = {k: list(v) for k, v in spec.values.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# campaign spec written by sprayboom ({spec.source})\n" + tomli_w.dumps(doc), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- samples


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
    """The seed of sample ``index`` (module docstring)."""
    return int(np.random.SeedSequence(campaign_seed, spawn_key=(index,)).generate_state(1)[0])


def default_speed(track: str) -> float:
    """A track's test speed [m/s]: rough 5 km/h, smooth 12 km/h, ISO and CSV tracks 5 km/h."""
    return SMOOTH.speed_m_s if track == "smooth" else ROUGH.speed_m_s


def _profile_name(position: int, entry: str | Path) -> str:
    return f"profiles/{position}-{Path(entry).name}"


def sample_plan(spec: CampaignSpec, values: Mapping[str, Sequence[Any]] | None = None) -> list[Sample]:
    """The samples of a campaign, in order.

    Parameters
    ----------
    spec : a checked spec
    values : the [values] typed by their variables (:func:`check_variables`; default: as given)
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
        profile = _profile_name(position, track) if track_kind(track) == "csv" else None
        plan.append(Sample(i, seed, track, speed, chosen, profile))
    return plan


def iso_track(letter: str, seed: int, speed_m_s: float, distance_m: float) -> TrackSpec:
    """The ISO 8608 class ``letter`` track of a sample: the built-in tracks' band and spacing, the
    class's geometric-mean level, at least ``distance_m`` long (a multiple of 100 m)."""
    length = ISO_LENGTH_UNIT_M * max(1, math.ceil(distance_m / ISO_LENGTH_UNIT_M - 1e-9))
    return TrackSpec(name=f"ISO-{letter}", length_m=length, spacing_m=ROUGH.spacing_m, road_class=letter,
                     gd_n0=ISO8608_CLASSES[letter][1], n_min=ARTIFICIAL_TRACK_N_MIN, n_max=ROUGH.n_max,
                     seed=seed, speed_m_s=speed_m_s)


def _start(fmu: Path, name: str) -> float:
    return float(describe_fmu(fmu).variables[name].start)


def _rms(x: np.ndarray) -> float:
    """RMS about the mean."""
    return float(np.std(x))


def run_sample(root: str | Path, sample: Sample, duration_s: float, step_s: float) -> dict[str, Any]:
    """Run one sample with the controller off and on; its row (module docstring).

    Parameters
    ----------
    root : folder with ``fmi2/<Model>.fmu`` (and the CSV profiles of the file set)
    sample : what to run
    duration_s, step_s : run length and communication step [s]

    Any failure becomes the row's ``error``; only Ctrl-C (KeyboardInterrupt) propagates.
    """
    began = time.perf_counter()
    root = Path(root)
    row = _blank_row(sample)
    try:
        with tempfile.TemporaryDirectory(prefix="sprayboom-sample-") as tmp:
            parameters = dict(sample.values)
            kind = track_kind(sample.track)
            if kind == "builtin":
                track = BUILTIN_NAMES[sample.track]
            else:
                track = 0
                profile = root / sample.profile if kind == "csv" else Path(tmp) / "track.csv"
                if kind == "iso":
                    spec = iso_track(ISO_NAMES[sample.track], sample.seed, sample.speed_m_s,
                                     sample.speed_m_s * duration_s)
                    write_profile_csv(profile, generate_track(spec))
                parameters["Track.profile"] = str(profile)
            runs = {}
            for enabled in (False, True):
                system = boom_suspension(root, FMI_VERSION, track=track, speed_m_s=sample.speed_m_s,
                                         controller_enabled=enabled, parameters=parameters)
                runs[enabled] = simulate_system(system, duration_s, step_s, outputs=list(RECORD), progress=False,
                                                engine="auto")
        row.update(_metrics(root, sample, runs[False], runs[True]))
    except Exception as exc:  # any failure is this sample's, never the campaign's
        row["error"] = _error_text(exc)
    row["wall_s"] = time.perf_counter() - began
    return row


def _metrics(root: Path, sample: Sample, off: np.ndarray, on: np.ndarray) -> dict[str, Any]:
    for run, label in ((off, "off"), (on, "on")):
        for name in RECORD:
            bad = ~np.isfinite(run[name])
            if bad.any():
                raise StudyError(f"{name} is not finite from t = {run['time'][np.argmax(bad)]:g} s "
                                 f"(controller {label})")
    plant, controller = root / "fmi2" / "BoomPlant.fmu", root / "fmi2" / "BoomController.fmu"

    def value(name: str, fmu: Path) -> float:
        return float(sample.values.get(name, _start(fmu, name.split(".", 1)[1])))

    verdict = assess_stability(off, on, stroke_m=value("BoomPlant.stroke", plant),
                               stop_zone_m=value("BoomPlant.stop_zone", plant),
                               u_max_m=value("BoomController.u_max", controller))
    # the criterion applied to the controller-off run itself (u = 0): what it says of no control at
    # all, so that a report can tell the loop's instabilities from the plant's own stick-slip
    null = assess_stability(off, off, stroke_m=value("BoomPlant.stroke", plant),
                            stop_zone_m=value("BoomPlant.stop_zone", plant),
                            u_max_m=value("BoomController.u_max", controller))
    out: dict[str, Any] = {"stable": verdict.stable, "stability_reason": verdict.reason,
                           "growth": float(verdict.growth), "clamp_share": verdict.clamp_share,
                           "stable_off": null.stable, "stability_reason_off": null.reason}
    rms = {}
    for label, run in (("off", off), ("on", on)):
        after = run["time"] >= SETTLE_S
        for side in _SIDES:
            rms[label, side] = out[f"tip_rms_{label}_{side}"] = _rms(run[f"BoomPlant.tip_{side}"][after])
    for side in _SIDES:
        out[f"reduction_{side}"] = rms["off", side] / rms["on", side]
    out["reduction"] = float(np.sqrt(np.mean([rms["off", s] ** 2 for s in _SIDES]))
                             / np.sqrt(np.mean([rms["on", s] ** 2 for s in _SIDES])))
    out["rod_max_on"] = max(float(np.max(np.abs(on[f"BoomPlant.rod_{s}"]))) for s in _SIDES)
    out["p_max_on"] = max(float(np.max(on[f"BoomPlant.{c}_{s}"])) for c in ("pA", "pB") for s in _SIDES)
    return out


def _blank_row(sample: Sample, error: str = "") -> dict[str, Any]:
    """A sample's row without figures: what a sample that fails reports."""
    row: dict[str, Any] = {"sample": sample.index, "seed": sample.seed, **sample.values, "track": sample.track,
                           SPEED: sample.speed_m_s}
    row.update({c: math.nan for c in METRIC_COLUMNS if c not in row})
    row.update(stable=False, stability_reason="", stable_off=False, stability_reason_off="", error=error)
    return row


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {one_line(exc)}"


# ----------------------------------------------------------------------------- the FMUs


@dataclass(frozen=True)
class CampaignFmus:
    """The FMI 2 FMUs a campaign ships to its workers.

    ``files``: ``fmi2/<Model>.fmu`` -> bytes; ``variables``: component -> its variables;
    ``tokens``: model -> instantiation token (what the FMU was built from); ``design``: the
    design file the controller was built with (None: the shipped one).
    """

    files: Mapping[str, bytes]
    variables: Mapping[str, Mapping[str, FmuVariable]]
    tokens: Mapping[str, str]
    design: str | None = None


def read_campaign_fmus(folder: str | Path, design: str | Path | None = None) -> CampaignFmus:
    """The FMUs of ``folder/fmi2/<Model>.fmu`` (e.g. a build_fmu.py output folder) for a campaign.

    Parameters
    ----------
    folder : the build's output folder
    design : the design file its BoomController was built with (None: the shipped one); a
        campaign with another spec.design refuses these FMUs
    """
    paths = {m: Path(folder) / f"fmi{FMI_VERSION}" / f"{m}.fmu" for m in COMPONENTS}
    described = {m: describe_fmu(p) for m, p in paths.items()}
    return CampaignFmus({f"fmi{FMI_VERSION}/{m}.fmu": p.read_bytes() for m, p in paths.items()},
                        {m: d.variables for m, d in described.items()},
                        {m: d.model_description.guid for m, d in described.items()},
                        _design_name(design))


def _design_name(design: str | Path | None) -> str | None:
    return None if design is None else str(Path(design).resolve())


def build_campaign_fmus(design: str | Path | None = None) -> CampaignFmus:
    """Build the four FMUs (FMI 2) into a temporary folder and keep their bytes.

    Parameters
    ----------
    design : controller design file (None: the shipped controller)
    """
    with tempfile.TemporaryDirectory(prefix="sprayboom-campaign-fmus-") as tmp:
        build_all(tmp, (FMI_VERSION,), {"BoomController": design} if design is not None else None, COMPONENTS)
        return read_campaign_fmus(tmp, design)


# ----------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class CampaignTable:
    """A campaign's rows, sorted by sample (column order: :attr:`CampaignSpec.columns`).

    ``resumed``: rows taken from an earlier, interrupted run of the campaign; ``ran``: rows run
    now; ``wall_s``: wall time of this call [s].
    """

    spec: CampaignSpec
    rows: tuple[Mapping[str, Any], ...]
    resumed: int = 0
    ran: int = 0
    wall_s: float = 0.0

    @property
    def columns(self) -> tuple[str, ...]:
        return self.spec.columns

    @property
    def varied(self) -> tuple[str, ...]:
        return self.spec.varied

    @property
    def failed_count(self) -> int:
        """Samples that could not be run (``error`` set)."""
        return sum(1 for r in self.rows if r["error"])

    @property
    def stable_count(self) -> int:
        return sum(1 for r in self.rows if r["stable"])

    def column(self, name: str) -> np.ndarray:
        """One column over the rows without error, as an array."""
        return np.array([r[name] for r in self.rows if not r["error"]])

    def quantiles(self, which: Sequence[float] = (0.1, 0.5, 0.9), column: str = "reduction") -> dict[str, float]:
        """``{"p10": ..., "p50": ..., "p90": ...}`` of ``column`` (default: ``reduction``, the RMS
        over both tips off / on) over the samples that ran (stable or not; NaN if none did)."""
        x = self.column(column).astype(float)
        return {f"p{round(100 * q)}": (float(np.quantile(x, q)) if x.size else math.nan) for q in which}


# ----------------------------------------------------------------------------- files


def format_cell(value: Any) -> str:
    """A CSV cell: booleans true/false, floats in shortest round-trip form, text as is."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _parse_cell(text: str, column: str, types: Mapping[str, str]) -> Any:
    if column in _TEXT_COLUMNS:
        return text
    if column in ("sample", "seed"):
        return int(text)
    if column in ("stable", "stable_off"):
        return parse_value(text, "Boolean", column)
    kind = value_kind(types[column]) if column in types else "Float64"
    if kind == "Float64":
        return float(text)  # 'nan' included: a failed sample has no figures
    return parse_value(text, types[column], column)


def write_rows_csv(path: str | Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``rows`` (sorted by sample) as CSV, through ``path.part`` renamed at the end."""
    path = Path(path)
    partial = path.with_name(path.name + ".part")
    with open(partial, "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for row in sorted(rows, key=lambda r: r["sample"]):
            writer.writerow([format_cell(row[c]) for c in columns])
    os.replace(partial, path)
    return path


def read_rows_csv(path: str | Path, columns: Sequence[str], types: Mapping[str, str]) -> list[dict[str, Any]]:
    """The rows of a campaign CSV written with ``columns``; an incomplete last line (a run
    killed while writing) is left out, any other damage raises :class:`CampaignFileError`."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    complete = text.endswith("\n")
    rows = []
    for number, record in enumerate(csv.reader(lines[:-1] if complete else lines), start=1):
        if number == 1:
            if tuple(record) != tuple(columns):
                raise CampaignFileError(f"{path}: its columns {', '.join(record)} are not this campaign's "
                                        f"({', '.join(columns)})")
            continue
        last = number == len(lines) - (1 if complete else 0)
        if len(record) != len(columns):
            if last and not complete:
                break
            raise CampaignFileError(f"{path}:{number}: {len(record)} cells, expected {len(columns)}")
        try:
            rows.append({c: _parse_cell(v, c, types) for c, v in zip(columns, record)})
        except (ValueError, InputError) as exc:
            if last and not complete:
                break
            raise CampaignFileError(f"{path}:{number}: {one_line(exc)}") from exc
    return rows


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def campaign_identity(spec: CampaignSpec, fmus: CampaignFmus) -> dict[str, Any]:
    """What makes two campaigns the same for ``--resume``: the spec (files by content, not by
    path; ``samples`` only where it changes the samples, i.e. with the Latin hypercube) and the
    FMUs' instantiation tokens."""
    return {
        "samples": spec.samples if spec.sampling == "lhs" and spec.ranges else None,
        "seed": spec.seed, "duration_s": float(spec.duration_s), "step_s": float(spec.step_s),
        "sampling": spec.sampling,
        "design": None if spec.design is None else f"sha256:{_sha256(spec.design)}",
        "tracks": [str(t) if track_kind(t) != "csv" else f"csv:{Path(t).name}:sha256:{_sha256(t)}"
                   for t in spec.tracks],
        "ranges": {k: [float(v) for v in b] for k, b in spec.ranges.items()},
        "values": {k: [v.item() if isinstance(v, np.generic) else v for v in items]
                   for k, items in spec.values.items()},
        "fmus": dict(fmus.tokens),
    }


def _resume_rows(folder: Path, spec: CampaignSpec, identity: Mapping[str, Any],
                 types: Mapping[str, str]) -> list[dict[str, Any]]:
    csv_path, spec_path = folder / CSV_NAME, folder / SPEC_NAME
    if not csv_path.is_file():
        return []
    if not spec_path.is_file():
        raise CampaignFileError(f"cannot resume from {csv_path}: {spec_path.name}, which says what campaign wrote it, "
                                "is missing; run without --resume to start afresh")
    try:
        earlier = json.loads(spec_path.read_text(encoding="utf-8"))["identity"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CampaignFileError(f"{spec_path}: cannot read the campaign it describes ({exc}); remove "
                                f"{csv_path.name} and it to start afresh") from exc
    differ = sorted(k for k in set(identity) | set(earlier) if identity.get(k) != earlier.get(k))
    if differ:
        raise CampaignFileError(f"{csv_path} was written by another campaign ({', '.join(differ)} differ); "
                                "run without --resume to start afresh, or use another output folder")
    return [r for r in read_rows_csv(csv_path, spec.columns, types) if r["sample"] < spec.samples]


def run_campaign(spec: CampaignSpec, client: "Client | None" = None, *, workers: int | None = None,
                 out_dir: str | Path | None = None, resume: bool = False, progress: bool | None = None,
                 fmus: CampaignFmus | None = None) -> CampaignTable:
    """Run every sample of ``spec``; returns the table.

    Parameters
    ----------
    spec : the campaign (checked here too)
    client : a dask Client to run on (left open); None: a LocalCluster of ``workers`` processes
        started and closed here
    workers : processes of that local cluster (default: the CPU count); 1 runs the samples in
        this process, one after the other (same rows, bit for bit)
    out_dir : folder for ``campaign.csv`` (written as rows finish) and ``campaign.spec.json``;
        None keeps the table in memory only
    resume : keep the rows of ``out_dir/campaign.csv`` written by this same campaign and run
        only the missing samples
    progress : progress bar on stderr (None: only on a terminal)
    fmus : FMUs already built for this spec's design (:func:`build_campaign_fmus`), to save the
        build when running several campaigns

    Raises
    ------
    CampaignSpecError, CampaignFileError
        for a wrong spec or an output folder it cannot resume from; a failing sample is a row.
    """
    began = time.perf_counter()
    check_spec(spec)
    design = _design_name(spec.design)
    if fmus is None:
        fmus = build_campaign_fmus(design)
    elif fmus.design != design:
        raise StudyError(f"the FMUs given were built with design {fmus.design!r}, the spec asks for {design!r}")
    checked = check_variables(spec, fmus.variables)
    plan = sample_plan(spec, checked["values"])
    identity = campaign_identity(spec, fmus)
    files = dict(fmus.files)
    for position, entry in enumerate(spec.tracks):
        if track_kind(entry) == "csv":
            files[_profile_name(position, entry)] = Path(entry).read_bytes()
    rows: dict[int, dict[str, Any]] = {}
    writer = None
    if out_dir is not None:
        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
        if resume:
            rows = {r["sample"]: r for r in _resume_rows(folder, spec, identity, checked["types"])}
        (folder / SPEC_NAME).write_text(json.dumps({"identity": identity}, indent=1) + "\n", encoding="utf-8")
        write_rows_csv(folder / CSV_NAME, spec.columns, list(rows.values()))
        writer = open(folder / CSV_NAME, "a", encoding="utf-8", newline="")
    resumed = len(rows)
    todo = [s for s in plan if s.index not in rows]
    try:
        with cluster_client(None, workers) if client is None else nullcontext(client) as where:
            jobs = [(s, spec.duration_s, spec.step_s) for s in todo]
            for index, row in map_completed(run_sample, jobs, where, files=FileSet.of(files, unpack=fmus.files),
                                            progress=progress, unit="sample", failed=lambda r: bool(r["error"]),
                                            errors="return"):
                if isinstance(row, BaseException):
                    row = _blank_row(todo[index], _error_text(row))
                rows[row["sample"]] = row
                if writer is not None:
                    csv.writer(writer, lineterminator="\n").writerow([format_cell(row[c]) for c in spec.columns])
                    writer.flush()
    finally:
        if writer is not None:
            writer.close()
    ordered = tuple(rows[i] for i in sorted(rows))
    if out_dir is not None:
        write_rows_csv(Path(out_dir) / CSV_NAME, spec.columns, ordered)
    return CampaignTable(spec, ordered, resumed, len(todo), time.perf_counter() - began)


__all__ = ["CSV_NAME", "METRIC_COLUMNS", "SAMPLINGS", "SPEC_NAME", "SPEED", "CampaignFileError", "CampaignFmus",
           "CampaignSpec", "CampaignSpecError", "CampaignTable", "Sample", "build_campaign_fmus", "campaign_identity",
           "read_campaign_fmus",
           "check_spec", "check_variables", "read_campaign_spec", "read_rows_csv", "run_campaign",
           "run_sample", "sample_plan", "sample_seed", "write_rows_csv"]
