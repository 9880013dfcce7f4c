"""External inputs of a co-simulation: a table of ``Component.variable`` columns over time,
interpolated to the communication points as fmpy's ``simulate_fmu`` does (linearly for
continuous real inputs, held for discrete ones, the first and last values held outside).

The table is checked once, whole, before anything runs: every time and every value finite, the
times non-decreasing, every column as long as the time column. A CSV file is read here (not by
fmpy's reader, which names no line), so that a bad cell is named by file, line and column.
Values are interpolated chunk by chunk (:meth:`InputTable.values`), so a long run never holds
its inputs at every communication point at once.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sprayboom.common.errors import InputError, SystemDescriptionError
from sprayboom.cosim.variables import FmuVariable


@dataclass(frozen=True, eq=False)
class InputTable:
    """Checked external inputs: ``names`` (``Component.variable``), sample ``time`` [s], one
    column of ``samples`` per name, and whether each is held (discrete) rather than interpolated."""

    names: tuple[str, ...]
    time: np.ndarray
    samples: np.ndarray  # len(time) x len(names)
    held: tuple[bool, ...]

    def values(self, times: np.ndarray) -> np.ndarray:
        """The inputs at ``times`` [s]: an array of len(times) x len(names)."""
        out = np.empty((times.size, len(self.names)))
        if not self.names:
            return out
        index = np.clip(np.searchsorted(self.time, times, side="right") - 1, 0, self.time.size - 1)
        for j, held in enumerate(self.held):
            column = self.samples[:, j]
            out[:, j] = column[index] if held else np.interp(times, self.time, column)
        return out


NO_INPUTS = InputTable((), np.zeros(1), np.zeros((1, 0)), ())


def read_input_csv(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A CSV of inputs: (time column, {name: column}); the header names the columns, the first
    is the time.

    Raises
    ------
    InputError
        naming the file, the line and the column of a cell that is not a finite number, a
        row of the wrong length, a time that goes back, or a file with no rows.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"input file {path} does not exist")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            lines = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"input file {path} cannot be read as CSV: {exc}") from exc
    if not lines or not lines[0]:
        raise InputError(f"input file {path}, line 1: no header (expected time, then Component.variable columns)")
    header = [name.strip() for name in lines[0]]
    rows = []
    for number, cells in enumerate(lines[1:], start=2):
        if not cells:
            continue  # a blank line (the last one, often)
        if len(cells) != len(header):
            raise InputError(f"input file {path}, line {number}: {len(cells)} cells, the header has {len(header)}")
        row = []
        for column, (name, cell) in enumerate(zip(header, cells), start=1):
            try:
                value = float(cell)
            except ValueError:
                value = None
            if value is None or not math.isfinite(value):
                raise InputError(f"input file {path}, line {number}, column {column} ({name}): {cell.strip()!r} "
                                 "is not a finite number")
            row.append(value)
        rows.append(row)
    if not rows:
        raise InputError(f"input file {path}: no rows after the header")
    data = np.array(rows)
    _check_time(data[:, 0], lambda i: f"input file {path}, line {i + 2}, column 1 ({header[0]})")
    return data[:, 0], {name: data[:, j] for j, name in enumerate(header[1:], start=1)}


def _check_time(time: np.ndarray, where) -> None:
    """Times finite and non-decreasing; ``where(i)`` names sample i in the message."""
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        raise InputError(f"{where(bad[0])}: time {float(time[bad[0]])!r} is not a finite number")
    back = np.flatnonzero(np.diff(time) < 0)
    if back.size:
        i = back[0] + 1
        raise InputError(f"{where(i)}: time {float(time[i])!r} s is before the previous {float(time[i - 1])!r} s "
                         "(times must not decrease)")


def input_table(inputs: Any, targets: Mapping[str, FmuVariable]) -> InputTable:
    """Check external inputs and prepare their interpolation.

    Parameters
    ----------
    inputs : None, a structured array whose first field is the time (fmpy's convention), a
        mapping with a ``time`` entry, or the path of a CSV file (first column the time)
    targets : the inputs that may be driven, by ``Component.variable``

    Raises
    ------
    InputError
        for a malformed table (naming the file, line and column, or the row and column)
    SystemDescriptionError
        for a column that names no input
    """
    if inputs is None:
        return NO_INPUTS
    if isinstance(inputs, (str, Path)):
        table_t, columns = read_input_csv(inputs)
    else:
        if isinstance(inputs, np.ndarray) and inputs.dtype.names:
            time_field = inputs.dtype.names[0]
            raw = {n: inputs[n] for n in inputs.dtype.names}
        elif isinstance(inputs, Mapping):
            if "time" not in inputs:
                raise InputError("external inputs given as a mapping need a 'time' entry")
            time_field, raw = "time", dict(inputs)
        else:
            raise InputError("inputs must be a structured array, a mapping of arrays or a CSV path")
        try:
            arrays = {n: np.asarray(v, dtype=float) for n, v in raw.items()}
        except (TypeError, ValueError) as exc:
            raise InputError(f"external inputs: a column is not numeric: {exc}") from None
        table_t = arrays.pop(time_field)
        if table_t.ndim != 1 or table_t.size < 1:
            raise InputError("the input time column must be a non-empty list of times")
        _check_time(table_t, lambda i: f"external inputs, row {i} of {time_field!r}")
        columns = arrays
        for name, column in columns.items():
            if column.shape != table_t.shape:
                raise InputError(f"external input {name!r} has {column.size} values, the time column {table_t.size}")
            bad = np.flatnonzero(~np.isfinite(column))
            if bad.size:
                raise InputError(f"external inputs, row {bad[0]} of {name!r}: {float(column[bad[0]])!r} is not a "
                                 "finite number")
    for name in columns:
        if name not in targets:
            raise SystemDescriptionError(f"external input {name!r}: no such input ('Component.variable')")
    names = tuple(columns)
    samples = np.column_stack([columns[n] for n in names]) if names else np.zeros((table_t.size, 0))
    held = tuple(targets[n].variability != "continuous" for n in names)
    return InputTable(names, table_t, samples, held)
