"""A campaign's files: its table as CSV, what identifies the campaign, resuming an interrupted one.

``DIR/campaign.csv`` holds one row per sample in the columns of
:attr:`sprayboom.studies.campaign_spec.CampaignSpec.columns` (booleans ``true``/``false``, floats in
shortest round-trip form, so a row read back equals the row written); ``DIR/campaign.spec.json``
says what campaign wrote it (:func:`campaign_identity`), so that ``--resume`` refuses a folder
written by another spec, design or build.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import InputError, StudyError, one_line
from sprayboom.common.values import parse_value, value_kind
from sprayboom.studies.campaign_spec import TEXT_COLUMNS, CampaignSpec, track_kind

CSV_NAME = "campaign.csv"
SPEC_NAME = "campaign.spec.json"


class CampaignFileError(StudyError):
    """A campaign's output folder holds files this campaign cannot resume from."""


def format_cell(value: Any) -> str:
    """A CSV cell: booleans true/false, floats in shortest round-trip form, text as is."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _parse_cell(text: str, column: str, types: Mapping[str, str]) -> Any:
    if column in TEXT_COLUMNS:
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


def campaign_identity(spec: CampaignSpec, tokens: Mapping[str, str]) -> dict[str, Any]:
    """What makes two campaigns the same for ``--resume``: the spec (files by content, not by
    path; ``samples`` only where it changes the samples, i.e. with the Latin hypercube) and the
    FMUs' instantiation tokens (model -> token)."""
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
        "fmus": dict(tokens),
    }


def resume_rows(folder: Path, spec: CampaignSpec, identity: Mapping[str, Any],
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
