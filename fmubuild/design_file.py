"""The controller design file: what the design pipeline writes and ``build_fmu.py --controller`` reads.

A model whose table declares ``design_file`` (BoomController) takes its array sizes and the start
values of its sample period and matrices from such a file (:meth:`DesignFile.table_inputs`).

JSON with::

    {"format": "sprayboom-controller-design", "version": 1,
     "Ts": 0.001,                                   sample period [s]
     "inputs": ["a_left", "a_right"], "outputs": ["u_left", "u_right"],
     "A": [[...]], "B": [[...]], "C": [[...]], "D": [[...]],   x[k+1] = A x + B y, u = C x + D y
     "friction_compensation": {"enabled": true,     optional (absent: off): the dead-band inverse,
         "deadband_extend": 0.002,                  its dead bands [m] (0-0.1)
         "deadband_retract": 0.009},
     "allow_unstable": true,                        optional: see below
     "provenance": {...}}                           free: how the design was made

Reading validates every field and raises :class:`DesignFileError` naming the file and the field.
A is at most :data:`MAX_STATES` square and Schur-stable (spectral radius < 1): an unstable
controller's state grows without bound from any input until it overflows, which the FMU then
reports as an error at run time. A design that is meant to be open-loop unstable (the closed loop
stabilises it) says so with ``"allow_unstable": true``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sprayboom.common.errors import BuildError

FORMAT = "sprayboom-controller-design"
VERSION = 1
INPUTS = ("a_left", "a_right")
OUTPUTS = ("u_left", "u_right")
MAX_STATES = 64
MAX_DEADBAND_M = 0.1


class DesignFileError(BuildError, ValueError):
    """A design file is malformed; the message names the file and the field (``.field``)."""

    def __init__(self, where: str, field: str, problem: str):
        super().__init__(f"{where}: field {field!r} {problem}")
        self.field = field


@dataclass(frozen=True)
class FrictionCompensation:
    """The controller's dead-band inverse: on or off, and the dead bands it inverts [m]."""

    enabled: bool
    deadband_extend: float
    deadband_retract: float

    def to_document(self) -> dict[str, Any]:
        return {"enabled": self.enabled, "deadband_extend": self.deadband_extend,
                "deadband_retract": self.deadband_retract}


@dataclass(frozen=True)
class DesignFile:
    """The content of a design file: a discrete controller and how it was made."""

    Ts: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    provenance: Mapping[str, Any] = field(default_factory=dict)
    path: Path | None = None
    friction_compensation: FrictionCompensation | None = None
    allow_unstable: bool = False  # A may have eigenvalues on or outside the unit circle

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def table_inputs(self) -> tuple[dict[str, int], dict[str, Any]]:
        """Sizes and start values that turn the controller's variable table into this design."""
        sizes = {"n_x": self.n_states, "n_y": len(INPUTS), "n_u": len(OUTPUTS)}
        starts = {"Ts": self.Ts, **{k: getattr(self, k).ravel().tolist() for k in "ABCD"}}
        fc = self.friction_compensation
        if fc is not None:
            starts.update(fc_enabled=fc.enabled, fc_deadband_extend=fc.deadband_extend,
                          fc_deadband_retract=fc.deadband_retract)
        return sizes, starts

    def to_document(self) -> dict[str, Any]:
        doc = {"format": FORMAT, "version": VERSION, "Ts": self.Ts, "inputs": list(INPUTS),
               "outputs": list(OUTPUTS), "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
               "D": self.D.tolist()}
        if self.friction_compensation is not None:
            doc["friction_compensation"] = self.friction_compensation.to_document()
        if self.allow_unstable:
            doc["allow_unstable"] = True
        doc["provenance"] = dict(self.provenance)
        return doc


def pass_through_design(Ts: float, compensation: FrictionCompensation | None = None) -> DesignFile:
    """u = y: a controller without dynamics (one zero state) that passes its inputs through, its
    friction compensation as given; the rig puts it in front of the plant (:mod:`sprayboom.plant.rig`)."""
    return DesignFile(float(Ts), np.zeros((1, 1)), np.zeros((1, len(INPUTS))), np.zeros((len(OUTPUTS), 1)),
                      np.eye(len(OUTPUTS), len(INPUTS)), {"summary": "pass-through (u = y) for the rig"},
                      friction_compensation=compensation)


def spectral_radius(A: np.ndarray) -> float:
    """Largest modulus of the eigenvalues of the square matrix A."""
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _matrix(where: str, doc: Mapping[str, Any], name: str, shape: tuple[int | None, int | None]) -> np.ndarray:
    if name not in doc:
        raise DesignFileError(where, name, "is missing")
    value = doc[name]
    if not isinstance(value, list) or not value or not all(isinstance(row, list) for row in value):
        raise DesignFileError(where, name, "must be a non-empty list of rows")
    if len({len(row) for row in value}) != 1:
        raise DesignFileError(where, name, "has rows of different lengths")
    for row in value:
        for x in row:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise DesignFileError(where, name, f"holds {x!r}, not a finite number")
    array = np.array(value, dtype=float)
    for axis, expected in enumerate(shape):
        if expected is not None and array.shape[axis] != expected:
            raise DesignFileError(where, name, f"has shape {array.shape}, expected "
                              f"{tuple('?' if e is None else e for e in shape)}")
    return array


def parse_design(doc: Any, where: str = "design") -> DesignFile:
    """Validate a design document (the parsed JSON)."""
    if not isinstance(doc, dict):
        raise DesignFileError(where, "<document>", "must be a JSON object")
    if doc.get("format") != FORMAT:
        raise DesignFileError(where, "format", f"must be {FORMAT!r}, not {doc.get('format')!r}")
    if isinstance(doc.get("version"), bool) or doc.get("version") != VERSION:
        raise DesignFileError(where, "version", f"must be {VERSION}, not {doc.get('version')!r}")
    ts = doc.get("Ts")
    if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not math.isfinite(ts) or ts <= 0:
        raise DesignFileError(where, "Ts", f"must be a sample period > 0 s, not {ts!r}")
    for name, expected in (("inputs", INPUTS), ("outputs", OUTPUTS)):
        if not isinstance(doc.get(name), list) or tuple(doc[name]) != expected:
            raise DesignFileError(where, name, f"must be {list(expected)}, not {doc.get(name)!r}")
    A = _matrix(where, doc, "A", (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise DesignFileError(where, "A", f"must be square, not {A.shape}")
    if n > MAX_STATES:
        raise DesignFileError(where, "A", f"has {n} states; at most {MAX_STATES} are supported")
    B = _matrix(where, doc, "B", (n, len(INPUTS)))
    C = _matrix(where, doc, "C", (len(OUTPUTS), n))
    D = _matrix(where, doc, "D", (len(OUTPUTS), len(INPUTS)))
    allow_unstable = doc.get("allow_unstable", False)
    if not isinstance(allow_unstable, bool):
        raise DesignFileError(where, "allow_unstable", f"must be true or false, not {allow_unstable!r}")
    radius = spectral_radius(A)
    if radius >= 1.0 and not allow_unstable:
        raise DesignFileError(where, "A", f"has spectral radius {radius:.9g} >= 1: the controller is not "
                              "Schur-stable (its state grows without bound); a design meant to be open-loop "
                              "unstable says \"allow_unstable\": true")
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise DesignFileError(where, "provenance", "must be an object")
    return DesignFile(float(ts), A, B, C, D, provenance, allow_unstable=allow_unstable,
                      friction_compensation=_compensation(where, doc))


def _compensation(where: str, doc: Mapping[str, Any]) -> FrictionCompensation | None:
    if "friction_compensation" not in doc:
        return None
    fc = doc["friction_compensation"]
    name = "friction_compensation"
    if not isinstance(fc, dict):
        raise DesignFileError(where, name, "must be an object")
    unknown = sorted(set(fc) - {"enabled", "deadband_extend", "deadband_retract"})
    if unknown:
        raise DesignFileError(where, f"{name}.{unknown[0]}", "is not a field of the friction compensation")
    if not isinstance(fc.get("enabled"), bool):
        raise DesignFileError(where, f"{name}.enabled", f"must be true or false, not {fc.get('enabled')!r}")
    values = []
    for key in ("deadband_extend", "deadband_retract"):
        x = fc.get(key)
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0.0 <= x <= MAX_DEADBAND_M:
            raise DesignFileError(where, f"{name}.{key}", f"must be a dead band in [0, {MAX_DEADBAND_M}] m, not {x!r}")
        values.append(float(x))
    return FrictionCompensation(fc["enabled"], *values)


def read_design_file(path: str | Path) -> DesignFile:
    """Read and validate a design file; DesignFileError naming the file and the field."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DesignFileError(str(path), "<file>", f"cannot be read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise DesignFileError(str(path), "<file>", f"is not UTF-8 text (byte {exc.start}: {exc.reason}); "
                              "save it as UTF-8") from exc
    except json.JSONDecodeError as exc:
        raise DesignFileError(str(path), "<file>", f"is not valid JSON: {exc}") from exc
    design = parse_design(doc, str(path))
    return replace(design, path=path)


def write_design_file(path: str | Path, design: DesignFile) -> Path:
    """Write ``design`` as JSON (one matrix row per line); what cannot be read back is not written."""
    path = Path(path)
    parse_design(design.to_document(), str(path))  # never write what cannot be read back
    text = _dump(design.to_document())
    json.loads(text)  # strict JSON: no NaN or Infinity
    path.write_text(text, encoding="utf-8")
    return path


def _dump(doc: Mapping[str, Any]) -> str:
    """JSON with one matrix row per line, so designs diff readably."""
    lines = []
    for key, value in doc.items():
        if key in ("A", "B", "C", "D"):
            rows = ",\n    ".join(json.dumps(row) for row in value)
            text = f"[\n    {rows}\n  ]"
        else:
            text = json.dumps(value, indent=2, allow_nan=False, default=_json_value).replace("\n", "\n  ")
        lines.append(f"  {json.dumps(key)}: {text}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def _json_value(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
