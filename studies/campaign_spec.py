"""The spec of a campaign (:mod:`sprayboom.studies.campaign`): what it runs, read from TOML and checked.

A campaign is a :class:`CampaignSpec` (in Python, or a TOML file read by
:func:`read_campaign_spec`). Each of its samples runs the four-FMU closed loop
(:func:`sprayboom.models.suspension.boom_suspension`) twice on the same plant, track and speed, with the
controller off and on (:func:`sprayboom.studies.campaign_runs.run_sample`), and becomes one row of the
table (:data:`METRIC_COLUMNS`). :func:`sprayboom.studies.campaign.run_campaign` runs the samples on a dask
cluster (:mod:`sprayboom.cosim.cluster`: a local one, or an existing one), each task carrying the FMUs as
bytes.

The spec (TOML)
---------------
::

    [campaign]
    samples = 8              # number of samples (int >= 1)
    seed = 2026              # campaign seed (int >= 0)
    duration = 60.0          # length of each run [s] (at least 40 s: the stability criterion judges
                             # 30 s windows after 10 s of settling)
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
  (:func:`sprayboom.models.tracks.generate_track`, the built-in tracks' band and spacing) generated on the
  worker from the sample's seed, as long as the run's distance (a multiple of 100 m), so it
  does not repeat; anything else is a CSV profile file (header ``distance,z_left,z_right``, the
  path relative to the spec file), whose bytes travel with the tasks. ISO and CSV tracks run at
  5 km/h unless ``speed`` is given.
* A ``Component.variable`` must be a parameter of that component's FMU; its values are typed by
  the variable (:func:`sprayboom.common.values.parse_value`). ``BoomController.enabled``, ``Track.track``,
  ``Track.profile``, ``Track.speed`` and ``Tractor.speed`` are set by the campaign itself (use
  ``tracks`` and ``speed``). Values are not range-checked here: the FMU judges them, and a value
  it refuses makes that sample an error row.
* In TOML a dotted key must be quoted (``"BoomPlant.F_coulomb" = ...``); an unquoted one
  (``BoomPlant.F_coulomb = ...``) is a nested table, which is read the same way.

Every mistake raises :class:`CampaignSpecError` naming the file and the key.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import tomli_w

from sprayboom.common.errors import InputError, SprayboomError, StudyError, one_line
from sprayboom.common.values import parse_value
from sprayboom.cosim.variables import FmuVariable
from sprayboom.fmubuild.design_file import read_design_file
from sprayboom.models.suspension import COMPONENTS
from sprayboom.models.profiles import read_profile_csv
from sprayboom.models.tracks import ISO8608_CLASSES
from sprayboom.studies.stability import RULE, shortest_judged_run_s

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

#: Columns after the sample, seed and varied ones (units: m, Pa, s).
METRIC_COLUMNS = ("track", SPEED, "stable", "stability_reason", "judged_on", "judged_s", "harm", "growth",
                  "clamp_share", "stable_off", "stability_reason_off",
                  "tip_rms_off_left", "tip_rms_off_right", "tip_rms_on_left", "tip_rms_on_right",
                  "reduction_left", "reduction_right", "reduction", "rod_max_on", "p_max_on", "wall_s", "error")
#: Columns of text (the others are numbers or booleans).
TEXT_COLUMNS = ("track", "stability_reason", "judged_on", "stability_reason_off", "error")


class CampaignSpecError(StudyError):
    """A campaign spec is wrong; the message starts with the file (or ``CampaignSpec``) and the key."""

    def __init__(self, source: str | Path, key: str, message: str) -> None:
        self.source, self.key = str(source), key
        super().__init__(f"{source}: {key}: {message}")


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
                                                          f"(the stability criterion judges {RULE.window_s:g} s "
                                                          f"windows after {RULE.settle_s:g} s of settling)")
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
    variables : component -> its FMU's variables (:func:`sprayboom.cosim.variables.describe_fmu`)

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
