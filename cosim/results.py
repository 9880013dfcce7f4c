"""Where a run's rows go: into memory (a structured array) or streamed to a CSV file.

The master hands a recorder the rows chunk by chunk (:meth:`write`), so a run to a file holds
one chunk at a time whatever its length. A CSV is written as ``OUT.part`` and renamed to ``OUT``
only when the run has ended well; on any failure (an FMU error, a full disk, Ctrl-C) the partial
file is removed and an existing ``OUT`` is left as it was. The location is checked, by
opening the partial file, when the recorder is made: before any FMU is loaded.

The CSV format is fmpy's (``fmpy.util.write_csv``): a header of quoted names, then one line per
row with each value in its shortest round-trip decimal form.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from sprayboom.common.errors import InputError


@dataclass(frozen=True)
class StreamedResult:
    """What a run streamed to a file: its path, the number of rows and the column names."""

    path: Path
    rows: int
    columns: tuple[str, ...]

    def __len__(self) -> int:
        return self.rows


class ArrayRecorder:
    """Rows kept in memory; :meth:`finish` returns the structured array (``time`` first)."""

    def __init__(self, names: Sequence[str]):
        self.names = ["time", *names]
        self._chunks: list[np.ndarray] = []

    def write(self, times: np.ndarray, rows: np.ndarray) -> None:
        self._chunks.append(np.column_stack([times, rows]))

    def finish(self) -> np.ndarray:
        data = np.concatenate(self._chunks) if self._chunks else np.empty((0, len(self.names)))
        out = np.empty(data.shape[0], dtype=[(n, float) for n in self.names])
        for j, name in enumerate(self.names):
            out[name] = data[:, j]
        return out

    def abort(self) -> None:
        self._chunks.clear()


def check_output_path(path: str | Path, label: str = "output") -> Path:
    """``path`` as a file that can be made: not a folder, in a folder that exists (InputError
    naming ``label`` and the path otherwise)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{label} {path} is a folder; give the path of a CSV file")
    if not path.parent.is_dir():
        raise InputError(f"{label} {path}: the folder {path.parent} does not exist")
    return path


class CsvRecorder:
    """Rows streamed to a CSV file (module docstring).

    Raises
    ------
    InputError
        at once if ``path`` is a folder, its folder does not exist or cannot be written; on a
        write error (a full disk) naming the file.
    """

    def __init__(self, path: str | Path, names: Sequence[str]):
        self.path = check_output_path(path)
        self.names = ["time", *names]
        self.rows = 0
        self.partial = self.path.with_name(self.path.name + ".part")
        try:
            self._file = open(self.partial, "w", encoding="utf-8", newline="\n")
        except OSError as exc:
            raise InputError(f"output {self.path} cannot be written: {exc.strerror or exc}") from exc
        self._guard(lambda: self._file.write(",".join(f'"{n}"' for n in self.names) + "\n"))

    def _guard(self, action) -> None:
        try:
            action()
        except OSError as exc:
            self.abort()
            raise InputError(f"writing {self.path} failed: {exc.strerror or exc} (no partial file is left)") from exc

    def write(self, times: np.ndarray, rows: np.ndarray) -> None:
        data = np.column_stack([times, rows]).tolist()
        # repr(float) is the shortest round-trip decimal, as fmpy's writer gives
        text = "".join(",".join(map(repr, row)) + "\n" for row in data)
        self._guard(lambda: self._file.write(text))
        self.rows += len(data)

    def finish(self) -> StreamedResult:
        def close_and_rename() -> None:
            self._file.close()
            self.partial.replace(self.path)

        self._guard(close_and_rename)
        return StreamedResult(self.path, self.rows, tuple(self.names))

    def abort(self) -> None:
        try:
            self._file.close()
        except OSError:
            pass  # closing flushes; a full disk fails again here, and the file goes anyway
        self.partial.unlink(missing_ok=True)


def write_result_csv(path: str | Path, result: np.ndarray) -> Path:
    """Write a structured result array (``time`` first) as CSV, atomically (module docstring)."""
    names = list(result.dtype.names)
    recorder = CsvRecorder(path, names[1:])
    try:
        recorder.write(np.asarray(result[names[0]], dtype=float),
                       np.column_stack([np.asarray(result[n], dtype=float) for n in names[1:]])
                       if len(names) > 1 else np.empty((len(result), 0)))
    except BaseException:
        recorder.abort()
        raise
    return recorder.finish().path


__all__ = ["check_output_path", "StreamedResult", "ArrayRecorder", "CsvRecorder", "write_result_csv"]
