"""Writing report files: JSON documents (numpy-aware, strict), text, and figures.

Figures are matplotlib :class:`~matplotlib.figure.Figure` objects on the Agg canvas, made
without pyplot, so no global backend state is touched and tests can inspect the Figure
(labels, titles, lines) before it is saved.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sprayboom.common.errors import InputError


def _json_value(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite(obj: Any) -> Any:
    """Non-finite floats as None (strict JSON has no NaN or Infinity)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def json_text(document: Any) -> str:
    """Strict JSON of ``document``: numpy values as Python values, NaN and inf as null."""
    plain = json.loads(json.dumps(document, default=_json_value))
    return json.dumps(_finite(plain), indent=1, allow_nan=False) + "\n"


def output_folder(path: str | Path) -> Path:
    """``path`` as a folder for results, created if missing; InputError if it is a file."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"output folder {path} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder {path}: {exc.strerror or exc}") from exc
    return path


def write_json(path: str | Path, document: Any) -> Path:
    path = Path(path)
    path.write_text(json_text(document), encoding="utf-8")
    return path


def write_text(path: str | Path, text: str) -> Path:
    path = Path(path)
    path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    return path


def new_figure(width_in: float, height_in: float) -> Figure:
    """A Figure on the Agg canvas with constrained layout."""
    fig = Figure(figsize=(width_in, height_in), constrained_layout=True)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=dpi, format="png")
    return path
