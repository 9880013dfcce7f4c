"""Track profiles and their CSV format: what the Track FMU reads (``track = 0``) and what the
built-in tracks of :mod:`sprayboom.models.tracks` are written as.

A :class:`TrackProfile` holds the left and right elevation [m] at strictly increasing distances
[m]. The Track FMU with ``repeat`` repeats a profile with the period
``distance[-1] - distance[0]``: a periodic profile therefore ends with a sample equal to its
first one (the built-in ones do: N + 1 samples with z[N] == z[0]), a non-periodic one jumps at the
seam. The CSV file (:func:`write_profile_csv`, :func:`read_profile_csv`, and the Track FMU's C
reader, ``fmu_src/Track/model.c``) is strict and simple. Both readers implement this grammar and
accept and refuse the same files, naming the same line (tests/test_profile_grammar.py feeds one
corpus to both):

- a regular file (not a directory, FIFO or device) of at most :data:`PROFILE_MAX_BYTES` (2^30)
  bytes; no NUL byte anywhere (refused at its line);
- lines end in LF; one CR right before the LF (or at the end of the file) is dropped; a final LF
  does not start another line;
- line 1 is exactly ``distance,z_left,z_right`` (a UTF-8 byte-order mark is refused);
- then one row per sample: three comma-separated numbers in metres, each
  ``[+-](digits[.digits] | .digits)[(e|E)[+-]digits]`` with ASCII digits and no limit on their
  number (``1.5``, ``-2e-3``, ``+.5``, ``1.``; no spaces, quotes, thousands separators, ``nan``
  or ``inf``); its value is the correctly rounded double, which must be finite (an overflow is
  refused; an underflow to a subnormal number or to zero is that value); distances strictly
  increasing;
- at least two rows; blank lines (empty, or spaces and tabs only) only after the last row; no
  comments;
- the line named in a refusal is the offending line; for a blank line before a row, the first
  blank line; for fewer than two rows, the file's last line (line 1 for an empty file).
"""

from __future__ import annotations

import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from sprayboom.common.checks import readonly
from sprayboom.common.errors import ModelError

if TYPE_CHECKING:  # a generated profile keeps its spec; the spec's module imports this one
    from sprayboom.models.tracks import TrackSpec

__all__ = ["CSV_HEADER", "PROFILE_MAX_BYTES", "ProfileError", "Side", "TrackProfile", "profile_csv_text",
           "read_profile_csv", "write_profile_csv"]

Side = Literal["left", "right"]

#: The exact first line of a profile CSV file.
CSV_HEADER = "distance,z_left,z_right"

#: Largest profile file either reader accepts [bytes].
PROFILE_MAX_BYTES = 2**30

# A number of the grammar (module docstring), on bytes: ASCII digits only.
_NUMBER = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = re.compile(rb"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


class ProfileError(ModelError):
    """A profile file is missing, unreadable or malformed.

    The message starts with ``"<path>:<line>: "`` (or ``"<path>: "`` when no line applies);
    :attr:`path` and :attr:`line` (1-based, or None) carry the same.
    """

    def __init__(self, path: str | Path, line: int | None, message: str) -> None:
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True, eq=False)
class TrackProfile:
    """Left and right ground elevation along the track (arrays are read-only copies).

    Parameters
    ----------
    distance_m : sample positions along the track [m], strictly increasing, at least 2
    z_left_m, z_right_m : elevation of the left / right wheel track [m], finite
    spec : the spec it was generated from, None for a profile read from a file
    """

    distance_m: np.ndarray
    z_left_m: np.ndarray
    z_right_m: np.ndarray
    spec: TrackSpec | None = field(default=None)

    def __post_init__(self) -> None:
        arrays = {}
        for attr in ("distance_m", "z_left_m", "z_right_m"):
            values = np.asarray(getattr(self, attr), dtype=float)
            if values.ndim != 1:
                raise ModelError(f"TrackProfile.{attr} must be one-dimensional, "
                                 f"has shape {values.shape}")
            if not np.all(np.isfinite(values)):
                raise ModelError(f"TrackProfile.{attr} has non-finite values")
            arrays[attr] = readonly(values)
        sizes = {attr: a.size for attr, a in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise ModelError(f"TrackProfile arrays differ in length: {sizes}")
        if sizes["distance_m"] < 2:
            raise ModelError("TrackProfile needs at least 2 samples")
        if not np.all(np.diff(arrays["distance_m"]) > 0):
            raise ModelError("TrackProfile.distance_m must be strictly increasing")
        for attr, a in arrays.items():
            object.__setattr__(self, attr, a)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.distance_m.size)

    @property
    def length_m(self) -> float:
        """distance[-1] - distance[0] [m]: the period when the Track FMU repeats the profile."""
        return float(self.distance_m[-1] - self.distance_m[0])

    @property
    def is_closed(self) -> bool:
        """True when the last sample repeats the first on both sides (a periodic profile whose
        loop is seamless); its last sample is then not counted by the statistics."""
        return bool(self.z_left_m[-1] == self.z_left_m[0]
                    and self.z_right_m[-1] == self.z_right_m[0])

    def elevation(self, side: Side) -> np.ndarray:
        """z of one side [m] ("left" or "right")."""
        if side == "left":
            return self.z_left_m
        if side == "right":
            return self.z_right_m
        raise ModelError(f"side = {side!r} must be 'left' or 'right'")

    def period_samples(self, side: Side) -> np.ndarray:
        z = self.elevation(side)
        return z[:-1] if self.is_closed else z

    def uniform_spacing_m(self) -> float:
        """The sample spacing [m]; raises ValueError if the spacing is not uniform (1e-6)."""
        steps = np.diff(self.distance_m)
        spacing = float(np.mean(steps))
        if np.max(np.abs(steps - spacing)) > 1e-6 * spacing:
            raise ModelError("the profile's distances are not uniformly spaced: resample it first")
        return spacing


def profile_csv_text(profile: TrackProfile) -> str:
    """The CSV text of a profile: header ``distance,z_left,z_right``, metres, one row per sample.

    Numbers are written with Python's shortest round-trip repr, so :func:`read_profile_csv`
    gives back the very same floats.
    """
    rows = [CSV_HEADER]
    for d, zl, zr in zip(profile.distance_m.tolist(), profile.z_left_m.tolist(),
                         profile.z_right_m.tolist()):
        rows.append(f"{d!r},{zl!r},{zr!r}")
    return "\n".join(rows) + "\n"


def write_profile_csv(path: str | Path, profile: TrackProfile) -> None:
    """Write a profile as CSV (see :func:`profile_csv_text`). OSError propagates."""
    Path(path).write_text(profile_csv_text(profile), encoding="utf-8", newline="\n")


def _parse_number(path: str | Path, line_no: int, column: str, field: bytes) -> float:
    text = field.decode("ascii", errors="backslashreplace")
    if _NON_FINITE.fullmatch(field):
        raise ProfileError(path, line_no, f"{column} = {text!r} is not a finite number")
    if not _NUMBER.fullmatch(field):
        raise ProfileError(path, line_no, f"{column} = {text!r} is not a number "
                           "(plain decimal, no spaces or quotes)")
    value = float(field)
    if not math.isfinite(value):
        raise ProfileError(path, line_no, f"{column} = {text!r} overflows to a non-finite number")
    return value


def _read_profile_bytes(path: str | Path) -> bytes:
    """The bytes of a profile file, refusing what is not a regular file of at most
    :data:`PROFILE_MAX_BYTES` (a FIFO would block, a directory or device is no profile)."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            kind = " (it is a directory)" if stat.S_ISDIR(info.st_mode) else ""
            raise ProfileError(path, None, f"cannot read profile: not a regular file{kind}")
        if info.st_size > PROFILE_MAX_BYTES:
            raise ProfileError(path, None, f"{info.st_size} bytes; a profile has at most {PROFILE_MAX_BYTES}")
        with open(path, "rb") as f:
            raw = f.read(PROFILE_MAX_BYTES + 1)
    except OSError as exc:
        raise ProfileError(path, None, f"cannot read profile: {exc.strerror or exc}") from exc
    if len(raw) > PROFILE_MAX_BYTES and b"\0" not in raw[:PROFILE_MAX_BYTES]:  # it grew since stat
        raise ProfileError(path, None, f"more than {PROFILE_MAX_BYTES} bytes; a profile has at most "
                           f"{PROFILE_MAX_BYTES}")
    return raw


def read_profile_csv(path: str | Path) -> TrackProfile:
    """Read a profile CSV file: the grammar of the module docstring, the same as the C reader's.

    Parameters
    ----------
    path : the CSV file

    Returns
    -------
    TrackProfile
        spec None.

    Raises
    ------
    ProfileError
        the file is missing, not a regular file, too large or unreadable (message names the
        file), or malformed: a NUL byte, wrong header, wrong number of columns, a field that is
        not a finite number of the grammar, distances not strictly increasing, a blank line
        before the end, fewer than 2 rows (message names the file and the line).
    """
    raw = _read_profile_bytes(path)
    lines = raw.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()  # the final newline does not start a line
    if not lines:
        raise ProfileError(path, 1, f"empty file; the first line must be {CSV_HEADER!r}")
    columns = CSV_HEADER.split(",")
    header = CSV_HEADER.encode("ascii")
    distance: list[float] = []
    z_left: list[float] = []
    z_right: list[float] = []
    blank_at: int | None = None
    for line_no, line in enumerate(lines, start=1):
        line = line.removesuffix(b"\r")
        if b"\0" in line:
            raise ProfileError(path, line_no, "contains a NUL byte")
        if line_no == 1:
            if line != header:
                hint = " (it starts with a byte-order mark)" if line.startswith(b"\xef\xbb\xbf") else ""
                shown = line.decode("utf-8", errors="backslashreplace")
                raise ProfileError(path, 1, f"header is {shown!r}, must be exactly {CSV_HEADER!r}{hint}")
            continue
        if line.strip(b" \t") == b"":  # spaces and tabs only
            blank_at = blank_at or line_no
            continue
        if blank_at is not None:
            raise ProfileError(path, blank_at, "blank line before the end of the data")
        fields = line.split(b",")
        if len(fields) != len(columns):
            raise ProfileError(path, line_no, f"{len(fields)} columns, must be {len(columns)} "
                               f"({CSV_HEADER})")
        d, zl, zr = (_parse_number(path, line_no, c, f) for c, f in zip(columns, fields))
        if distance and not d > distance[-1]:
            raise ProfileError(path, line_no, f"distance {d!r} m is not greater than the previous "
                               f"distance {distance[-1]!r} m (must be strictly increasing)")
        distance.append(d)
        z_left.append(zl)
        z_right.append(zr)
    if len(distance) < 2:
        raise ProfileError(path, len(lines),
                           f"{len(distance)} data rows, a profile needs at least 2")
    return TrackProfile(np.array(distance), np.array(z_left), np.array(z_right))
