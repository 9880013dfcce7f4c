"""The calibration of gate (c)'s stability criterion: controls whose verdict is known beforehand.

The gate-(c) issue fixed them with the criterion, before any run of it. They run at the main
job's seed over the same samples as gate (c), beside its first Monte Carlo, and are reported
with every design (acceptance.md):

Negative controls (must be stable)
    * ``off``: every controller-off run, judged as if it were the controller-on run;
    * ``scaled 0.1, <variant>``: each variant's design at the betas of gates (a) and (b) with its
      output scaled by 0.1 (its C and D: the linear controller; a friction compensation stays as
      it is, a part of the actuator the design was made for), stable in every sample.

Positive controls (must be flagged)
    * ``scaled 1.5 GM``: the design without compensation at the betas of gates (a) and (b), its
      output scaled by 1.5 times the loop's gain margin on the identified model, flagged in at
      least 90 % of the samples. The model's channels are decoupled, so the MIMO loop under a
      common gain has the smaller of the two channels' gain margins (sprayboom.controller.loop.Margins);
    * ``full dead band``: the compensated design of the design-gates issue at its betas of gates
      (a) and (b) (it inverts the whole dead band measured at the nominal plant), flagged in the
      samples that its note found unstable: 33 and 14 at seed 2026. Its design file is kept
      here (:data:`FULL_COMPENSATION_DESIGN`, written by the main job of commit 39ce845, the
      last before this criterion), since the pipeline no longer makes that compensation.

A control that fails is reported as failed, with its runs; its numbers are not changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.fmubuild.design_file import DesignFile, read_design_file
from sprayboom.studies.campaign_runs import OffRun

#: The compensated design of the design-gates issue at its betas of gates (a) and (b).
FULL_COMPENSATION_DESIGN = Path(__file__).with_name("calibration_data") / "full_deadband_compensation_design.json"
#: The samples its note found unstable, at the seed it was run with.
FULL_COMPENSATION_UNSTABLE = (33, 14)
FULL_COMPENSATION_SEED = 2026
#: The fraction of the samples the 1.5 GM design must be flagged in.
POSITIVE_SHARE = 0.9
NEGATIVE_SCALE = 0.1
GAIN_MARGIN_FACTOR = 1.5


@dataclass(frozen=True)
class ControlDesign:
    """A calibration control's controller: its name, kind ("negative" or "positive"), what is
    expected, the design file it runs, and the samples it runs on (None: all)."""

    name: str
    kind: str
    expected: str
    design: DesignFile
    samples: tuple[int, ...] | None = None
    note: str = ""


@dataclass(frozen=True)
class ControlResult:
    """A control's outcome: how many of its samples the criterion flagged, whether that is what
    was expected, and each sample's row (sample, track, stable, reason, judged_s)."""

    name: str
    kind: str
    expected: str
    samples: int
    flagged: int
    passed: bool
    rows: tuple[Mapping[str, Any], ...]
    note: str = ""

    @property
    def flagged_samples(self) -> list[int]:
        """The samples the criterion flagged (or that failed to run)."""
        return [r["sample"] for r in self.rows if _flagged(r)]


def _flagged(row: Mapping[str, Any]) -> bool:
    return not row["stable"] or bool(row["error"])


def scaled_design(design: DesignFile, factor: float, why: str) -> DesignFile:
    """``design`` with its output (C and D) scaled by ``factor``; the provenance says why."""
    return replace(design, C=np.asarray(design.C) * factor, D=np.asarray(design.D) * factor, path=None,
                   provenance={**design.provenance, "calibration": {"output_scale": float(factor), "why": why}})


def loop_gain_margin(margins: Sequence[Any]) -> float:
    """The MIMO loop's gain margin under a common gain: the smallest of its channels' (decoupled)."""
    return float(min(m.gain_margin for m in margins))


def control_designs(first: Mapping[str, DesignFile], gain_margin: float, seed: int, samples: int,
                    labels: Mapping[str, str]) -> list[ControlDesign]:
    """The controls that need runs of their own (the ``off`` control needs none).

    Parameters
    ----------
    first : variant key -> its design at the betas of gates (a) and (b)
    gain_margin : the loop gain margin of the design without compensation (:func:`loop_gain_margin`)
    seed, samples : gate (c)'s Monte Carlo (the full-dead-band control runs at its seed only)
    labels : variant key -> its name in words
    """
    controls = [ControlDesign(f"scaled {NEGATIVE_SCALE:g}, {labels[key]}", "negative", "stable in every sample",
                              scaled_design(design, NEGATIVE_SCALE, "negative control of the stability criterion"))
                for key, design in first.items()]
    if math.isfinite(gain_margin):
        factor = GAIN_MARGIN_FACTOR * gain_margin
        controls.append(ControlDesign(
            f"scaled {GAIN_MARGIN_FACTOR:g} x gain margin, {labels['without_compensation']}", "positive",
            f"flagged in at least {POSITIVE_SHARE:.0%} of the samples",
            scaled_design(first["without_compensation"], factor, "positive control of the stability criterion"),
            note=f"output x {factor:.3g} (gain margin {gain_margin:.3g} on the identified model)"))
    wanted = tuple(s for s in FULL_COMPENSATION_UNSTABLE if s < samples)
    if seed == FULL_COMPENSATION_SEED and wanted:
        controls.append(ControlDesign(
            "full dead band compensation of the design-gates issue", "positive",
            f"flagged in samples {' and '.join(map(str, wanted))}", read_design_file(FULL_COMPENSATION_DESIGN),
            wanted, note="the design file of commit 39ce845's main job at its betas of gates (a) and (b)"))
    return controls


def _rows(rows: Sequence[Mapping[str, Any]]) -> tuple[Mapping[str, Any], ...]:
    keep = ("sample", "track", "stable", "stability_reason", "judged_s", "error")
    return tuple({k: r[k] for k in keep} for r in rows)


def judge_control(control: ControlDesign, rows: Sequence[Mapping[str, Any]]) -> ControlResult:
    """A control's outcome from its campaign rows (a sample that failed to run counts against it)."""
    flagged = sum(1 for r in rows if _flagged(r))
    if any(r["error"] for r in rows):
        passed = False
    elif control.kind == "negative":
        passed = flagged == 0
    elif control.samples is not None:
        passed = flagged == len(rows) == len(control.samples)
    else:
        passed = flagged >= POSITIVE_SHARE * len(rows)
    return ControlResult(control.name, control.kind, control.expected, len(rows), flagged, passed, _rows(rows),
                         control.note)


def off_control(off_runs: Mapping[int, OffRun], tracks: Mapping[int, str]) -> ControlResult:
    """The ``off`` control: the off runs' own verdicts (:attr:`~sprayboom.studies.campaign_runs.OffRun.stable_off`)."""
    rows = [{"sample": i, "track": tracks.get(i, ""), "stable": off.stable_off and not off.error,
             "stability_reason": off.error or off.stability_reason_off, "judged_s": off.duration_s, "error": off.error}
            for i, off in sorted(off_runs.items())]
    flagged = sum(1 for r in rows if not r["stable"])
    return ControlResult("controller-off runs judged as controller-on runs", "negative", "stable in every sample",
                         len(rows), flagged, flagged == 0, _rows(rows))


__all__ = ["ControlDesign", "ControlResult", "FULL_COMPENSATION_DESIGN", "FULL_COMPENSATION_UNSTABLE",
           "control_designs", "judge_control", "loop_gain_margin", "off_control", "scaled_design"]
