"""Run the BoomPlant FMU (FMI 2 or 3) on given input arrays, alone in the co-simulation master."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import InputError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.system import ComponentSpec, System
from sprayboom.cosim.variables import describe_fmu
from sprayboom.plant.parameters import check_parameters

PLANT = "BoomPlant"


def uniform_step(time: np.ndarray) -> float:
    """The constant spacing of ``time``; InputError if it is not uniform and increasing."""
    if time.ndim != 1 or time.size < 2:
        raise InputError("time must be a 1-D array of at least two communication points")
    steps = np.diff(time)
    h = float(steps.mean())
    if not h > 0 or np.max(np.abs(steps - h)) > 1e-9 * max(1.0, abs(time[-1])):
        raise InputError("time must be uniformly spaced and increasing (one fixed communication step)")
    return h


def simulate_plant(fmu_path: str | Path, time: Sequence[float], inputs: Mapping[str, Sequence[float]] | None = None,
                   parameters: Mapping[str, Any] | None = None, outputs: Sequence[str] | None = None) -> np.ndarray:
    """Simulate the plant FMU with inputs held over each communication step.

    Parameters
    ----------
    fmu_path : BoomPlant.fmu (FMI 2.0 or 3.0)
    time : communication points [s], uniformly spaced; the first is the start time
    inputs : input name -> values at the communication points (held until the next point);
        inputs not given stay at 0
    parameters : parameter overrides (validated by :func:`sprayboom.plant.parameters.check_parameters`)
    outputs : outputs to record (default: all outputs of the FMU)

    Returns
    -------
    numpy structured array with ``time`` and one float field per output, one row per
    communication point (fmpy's result convention)

    The plant runs alone in the co-simulation master (its C kernel), the inputs given as its
    external inputs at the communication points.
    """
    t = np.asarray(time, dtype=float)
    h = uniform_step(t)
    inputs = dict(inputs or {})
    variables = describe_fmu(fmu_path).variables
    names_out = list(outputs) if outputs is not None else [n for n, v in variables.items() if v.causality == "output"]
    for name in list(inputs) + names_out:
        if name not in variables:
            raise InputError(f"{Path(fmu_path).name} has no variable {name!r}")
    for name in inputs:
        if variables[name].causality != "input":
            raise InputError(f"{name} is not an input of {Path(fmu_path).name}")
    # the table's times are the master's communication points, so that each is met exactly
    table: dict[str, np.ndarray] = {"time": t[0] + h * np.arange(t.size)}
    for name, values in inputs.items():
        column = np.asarray(values, dtype=float)
        if column.shape != t.shape:
            raise InputError(f"input {name} has shape {column.shape}, time has {t.shape}")
        if not np.all(np.isfinite(column)):
            raise InputError(f"input {name} contains NaN or infinite values")
        table[f"{PLANT}.{name}"] = column
    system = System("plant", (ComponentSpec(PLANT, Path(fmu_path), check_parameters(parameters or {})),), (),
                    step_size=h, stop_time=float(t[-1]))
    result = simulate_system(system, t[0] + h * (t.size - 1), h, start_time=float(t[0]),
                             inputs=table if inputs else None, outputs=[f"{PLANT}.{n}" for n in names_out],
                             progress=False)
    out = np.empty(t.size, dtype=[("time", float)] + [(n, float) for n in names_out])
    out["time"] = t
    for n in names_out:
        out[n] = result[f"{PLANT}.{n}"]
    return out
