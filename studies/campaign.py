"""Campaigns: many closed-loop runs over a declared parameter space, on dask.distributed.

A campaign is a :class:`sprayboom.studies.campaign_spec.CampaignSpec` (in Python, or a TOML file read by
:func:`sprayboom.studies.campaign_spec.read_campaign_spec`; its format is there). Each of its samples
(:mod:`sprayboom.studies.campaign_runs`) runs the four-FMU closed loop with the controller off and on, on
the same plant, track and speed, and becomes one row of the table. :func:`run_campaign` runs a
campaign on a dask cluster (:mod:`sprayboom.cosim.cluster`: a local one, or an existing one), each task
carrying the FMUs as bytes; :func:`run_off_runs` and :func:`run_campaigns` let several
campaigns over the same samples (other designs) share one controller-off run per sample and
keep the cluster busy with all their runs at once.

Seeds
-----
Sample i has its own seed (the ``seed`` column): ``numpy.random.SeedSequence(seed,
spawn_key=(i,))``'s first 32-bit word. It is the seed of the sample's ISO track, and with
``sampling = "uniform"`` its point in the ranges comes from ``default_rng`` of the same
SeedSequence. A sample is therefore the same wherever and whenever it runs.

Results
-------
One row per sample (:data:`sprayboom.studies.campaign_spec.METRIC_COLUMNS`; displacements in m, pressures
in Pa): the tip RMS about the mean after :data:`sprayboom.studies.stability.SETTLE_S`, off and on, left and
right, their ratios, ``reduction`` = the RMS over both tips off / on (``sqrt(mean(off_l^2,
off_r^2)) / sqrt(mean(on_l^2, on_r^2))``, the figure of the quantiles), the largest rod excursion
and chamber pressure with the controller on, and the verdict of
:func:`sprayboom.studies.stability.assess_stability` (``stable``, ``stability_reason``, ``judged_on``, the
tests the run was long enough for, ``harm``, ``growth``, ``clamp_share``) with the run's own
stroke, end-stop zone and clamp. ``judged_s`` is how long the controller-on run ran: a run
stops early once a test that nothing can clear holds (``early_stop``, the default), and its
figures are then over the seconds it ran. ``stable_off`` and ``stability_reason_off`` are the
criterion applied to the controller-off run as if it were the on run, a negative control of the
criterion. A sample that cannot be run (a refused parameter, an FMU error, a worker that keeps
dying) gives a row with ``error`` set, ``stable`` false and no figures; it never stops the
campaign.

With an output folder the rows go to ``DIR/campaign.csv`` as they finish (each row written whole
and flushed, so Ctrl-C leaves a valid partial file), beside ``DIR/campaign.spec.json`` (what the
campaign is: spec, design and FMU identity); at the end the file is rewritten sorted by sample.
``resume=True`` keeps the rows of a file written by the same campaign and runs only the rest
(:mod:`sprayboom.studies.campaign_files`).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import tempfile
import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import StudyError
from sprayboom.cosim.cluster import FileSet, cluster_client, map_completed
from sprayboom.cosim.variables import FmuVariable, describe_fmu
from sprayboom.fmubuild.build import build_all
from sprayboom.models.suspension import COMPONENTS
from sprayboom.studies.campaign_files import (CSV_NAME, SPEC_NAME, CampaignFileError, campaign_identity, format_cell,
                                              read_rows_csv, resume_rows, write_rows_csv)
from sprayboom.studies.campaign_runs import (FMI_VERSION, OffRun, Sample, SampleFiles, blank_row, error_text, profile_name,
                                             run_off, run_sample, sample_plan)
from sprayboom.studies.campaign_spec import (METRIC_COLUMNS, SAMPLINGS, SPEED, CampaignSpec, CampaignSpecError, check_spec,
                                             check_variables, read_campaign_spec, track_kind, write_campaign_spec)

if TYPE_CHECKING:
    from distributed import Client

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
    paths = SampleFiles.of(folder).fmus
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



# ----------------------------------------------------------------------------- running


@dataclass(frozen=True)
class CampaignRun:
    """One campaign of a batch (:func:`run_campaigns`).

    spec : the campaign
    fmus : its FMUs, built for ``spec.design`` (:func:`read_campaign_fmus`)
    samples : the sample indices to run (default: all)
    off_runs : the samples' controller-off runs when they ran already (:func:`run_off_runs`);
        the others run theirs in their task
    early_stop : end a controller-on run once its verdict is certain
    """

    spec: CampaignSpec
    fmus: CampaignFmus
    samples: Sequence[int] | None = None
    off_runs: Mapping[int, OffRun] | None = None
    early_stop: bool = True


def _checked_plan(spec: CampaignSpec, fmus: CampaignFmus) -> tuple[list[Sample], dict[str, Any]]:
    check_spec(spec)
    design = _design_name(spec.design)
    if fmus.design != design:
        raise StudyError(f"the FMUs given were built with design {fmus.design!r}, the spec asks for {design!r}")
    checked = check_variables(spec, fmus.variables)
    return sample_plan(spec, checked["values"]), checked


class _Batch:
    """The file set of several campaigns (each FMU once, by content) and their samples' files."""

    def __init__(self, runs: Sequence[CampaignRun]):
        files: dict[str, bytes] = {}
        unpack: set[str] = set()
        self.layouts: list[dict[str, str]] = []
        for i, run in enumerate(runs):
            layout = {}
            for name, data in run.fmus.files.items():
                blob = f"fmus/{Path(name).stem}-{_digest(data)}.fmu"
                files[blob] = data
                unpack.add(blob)
                layout[Path(name).stem] = blob
            self.layouts.append(layout)
            for position, entry in enumerate(run.spec.tracks):
                if track_kind(entry) == "csv":
                    files[f"c{i}/{profile_name(position, entry)}"] = Path(entry).read_bytes()
        self.files = FileSet.of(files, unpack=unpack)

    def sample_files(self, campaign: int) -> tuple[dict[str, str], str]:
        return self.layouts[campaign], f"c{campaign}"


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _resolve(folder: Path, layout: Mapping[str, str], profiles: str) -> SampleFiles:
    return SampleFiles({m: folder / p for m, p in layout.items()}, folder / profiles, folder / "generated-tracks")


def _off_task(folder: Path, layout: Mapping[str, str], profiles: str, sample: Sample, duration_s: float,
              step_s: float) -> OffRun:
    return run_off(_resolve(folder, layout, profiles), sample, duration_s, step_s)


def _sample_task(folder: Path, layout: Mapping[str, str], profiles: str, sample: Sample, duration_s: float,
                 step_s: float, off: OffRun | None, early_stop: bool) -> dict[str, Any]:
    return run_sample(_resolve(folder, layout, profiles), sample, duration_s, step_s, off, early_stop)


def _wanted(plan: Sequence[Sample], samples: Sequence[int] | None) -> list[Sample]:
    """The samples of ``plan`` that ``samples`` names (all for None)."""
    wanted = None if samples is None else set(samples)
    return [s for s in plan if wanted is None or s.index in wanted]


def run_off_runs(spec: CampaignSpec, fmus: CampaignFmus, client: "Client | None" = None, *,
                 workers: int | None = None, progress: bool | None = None,
                 samples: Sequence[int] | None = None) -> dict[int, OffRun]:
    """The controller-off run of every sample of ``spec`` (or of ``samples``), by sample index.

    They serve every campaign over the same samples (:attr:`CampaignRun.off_runs`), whatever
    its design. A run that fails is an :class:`~sprayboom.studies.campaign_runs.OffRun` with its ``error``.
    """
    plan, _ = _checked_plan(spec, fmus)
    todo = _wanted(plan, samples)
    batch = _Batch([CampaignRun(spec, fmus)])
    layout, profiles = batch.sample_files(0)
    jobs = [(layout, profiles, s, spec.duration_s, spec.step_s) for s in todo]
    out: dict[int, OffRun] = {}
    with cluster_client(None, workers) if client is None else nullcontext(client) as where:
        for index, result in map_completed(_off_task, jobs, where, files=batch.files, progress=progress,
                                           unit="run off", failed=lambda r: bool(r.error), errors="return"):
            if isinstance(result, BaseException):
                result = OffRun.failed(todo[index].index, spec.duration_s, error_text(result))
            out[todo[index].index] = result
    return out


def iter_campaigns(runs: Sequence[CampaignRun], client: "Client | None" = None, *, workers: int | None = None,
                   progress: bool | None = None) -> Iterator[tuple[int, dict[str, Any]]]:
    """Every sample of every campaign in ``runs`` as one stream of tasks on the cluster;
    yields ``(campaign index, row)`` as the rows finish."""
    plans = []
    for run in runs:
        plan, _ = _checked_plan(run.spec, run.fmus)
        plans.append(_wanted(plan, run.samples))
    batch = _Batch(runs)
    jobs, owners = [], []
    for i, (run, plan) in enumerate(zip(runs, plans)):
        layout, profiles = batch.sample_files(i)
        for s in plan:
            off = None if run.off_runs is None else run.off_runs.get(s.index)
            jobs.append((layout, profiles, s, run.spec.duration_s, run.spec.step_s, off, run.early_stop))
            owners.append((i, s))
    with cluster_client(None, workers) if client is None else nullcontext(client) as where:
        for index, row in map_completed(_sample_task, jobs, where, files=batch.files, progress=progress,
                                        unit="sample", failed=lambda r: bool(r["error"]), errors="return"):
            campaign, sample = owners[index]
            if isinstance(row, BaseException):
                row = blank_row(sample, error_text(row))
            yield campaign, row


def run_campaigns(runs: Sequence[CampaignRun], client: "Client | None" = None, *, workers: int | None = None,
                  progress: bool | None = None) -> list[CampaignTable]:
    """Run several campaigns at once, all their samples in flight together; their tables, in order."""
    began = time.perf_counter()
    rows: list[dict[int, dict[str, Any]]] = [{} for _ in runs]
    for campaign, row in iter_campaigns(runs, client, workers=workers, progress=progress):
        rows[campaign][row["sample"]] = row
    wall = time.perf_counter() - began
    return [CampaignTable(run.spec, tuple(r[i] for i in sorted(r)), 0, len(r), wall) for run, r in zip(runs, rows)]


def run_campaign(spec: CampaignSpec, client: "Client | None" = None, *, workers: int | None = None,
                 out_dir: str | Path | None = None, resume: bool = False, progress: bool | None = None,
                 fmus: CampaignFmus | None = None, off_runs: Mapping[int, OffRun] | None = None,
                 early_stop: bool = True) -> CampaignTable:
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
    off_runs : the samples' controller-off runs, when they ran already (:func:`run_off_runs`)
    early_stop : end a controller-on run once its verdict is certain (the figures of such a
        sample are then over the seconds it ran)

    Raises
    ------
    CampaignSpecError, CampaignFileError
        for a wrong spec or an output folder it cannot resume from; a failing sample is a row.
    """
    began = time.perf_counter()
    check_spec(spec)
    if fmus is None:
        fmus = build_campaign_fmus(_design_name(spec.design))
    plan, checked = _checked_plan(spec, fmus)
    identity = campaign_identity(spec, fmus.tokens)
    rows: dict[int, dict[str, Any]] = {}
    writer = None
    if out_dir is not None:
        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
        if resume:
            rows = {r["sample"]: r for r in resume_rows(folder, spec, identity, checked["types"])}
        (folder / SPEC_NAME).write_text(json.dumps({"identity": identity}, indent=1) + "\n", encoding="utf-8")
        write_rows_csv(folder / CSV_NAME, spec.columns, list(rows.values()))
        writer = open(folder / CSV_NAME, "a", encoding="utf-8", newline="")
    resumed = len(rows)
    todo = [s.index for s in plan if s.index not in rows]
    try:
        for _, row in iter_campaigns([CampaignRun(spec, fmus, todo, off_runs, early_stop)], client, workers=workers,
                                     progress=progress):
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
           "CampaignRun", "CampaignSpec", "CampaignSpecError", "CampaignTable", "OffRun", "Sample",
           "build_campaign_fmus", "campaign_identity", "check_spec", "check_variables", "iter_campaigns",
           "read_campaign_fmus", "read_campaign_spec", "read_rows_csv", "run_campaign", "run_campaigns",
           "run_off_runs", "run_sample", "sample_plan", "write_campaign_spec", "write_rows_csv"]
