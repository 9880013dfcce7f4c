"""The test rig: periodic experiments on the plant FMU, as on the paper's laboratory set-up.

The mount is at rest; the excitation drives the two position-loop setpoints either in common
mode (both equal: translation) or in differential mode (opposite: rotation); the two
accelerometers are recorded. The pipeline sees only these inputs and outputs, never the
plant's equations. Experiments are independent and run in parallel on the dask engine (a local
cluster of worker processes, or the client given).

With a ``compensator`` (a BoomController FMU built with a pass-through design, u = y, and its
friction compensation on), the excitation reaches the plant through the controller's own
dead-band inverse, so that what is identified is the actuator that the compensated controller
will drive; the excitation, not the compensated setpoint, is then the FRF's input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import InputError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.parallel import run_parallel
from sprayboom.cosim.system import ComponentSpec, Connection, System
from sprayboom.plant.parameters import check_parameters
from sprayboom.plant.simulate import simulate_plant

# setpoint direction per mode: (u_left, u_right) = excitation * direction
MODES = {"common": (1.0, 1.0), "differential": (-1.0, 1.0)}


@dataclass(frozen=True)
class Experiment:
    """One periodic experiment: inputs and outputs sampled at fs_hz, n_periods periods."""

    excitation: str
    mode: str
    u: np.ndarray  # (n_samples, 2): u_left, u_right [m], held over each sample
    a: np.ndarray  # (n_samples, 2): a_left, a_right [m/s2] at the sample instants
    fs_hz: float
    n_per_period: int
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_periods(self) -> int:
        return self.u.shape[0] // self.n_per_period


SIDES = ("left", "right")


def through_compensator(plant_fmu: str | Path, compensator_fmu: str | Path, t: np.ndarray, u: np.ndarray,
                        parameters: Mapping[str, Any] | None = None) -> np.ndarray:
    """The plant driven by ``u`` (n, 2) through the compensator FMU (its inputs a_left, a_right
    carry the setpoints of a pass-through design); returns the accelerometers (n, 2)."""
    plant_values = check_parameters(parameters or {})
    system = System(
        name="CompensatedRig",
        components=(ComponentSpec("Compensator", Path(compensator_fmu)), ComponentSpec("BoomPlant", Path(plant_fmu),
                                                                                     plant_values)),
        connections=tuple(Connection(f"Compensator.u_{s}", f"BoomPlant.u_{s}") for s in SIDES))
    step = float(t[1] - t[0])
    inputs = {"time": t, "Compensator.a_left": u[:, 0], "Compensator.a_right": u[:, 1]}
    result = simulate_system(system, float(t[-1]), step, start_time=float(t[0]), inputs=inputs,
                             outputs=[f"BoomPlant.a_{s}" for s in SIDES], progress=False)
    return np.column_stack([result[f"BoomPlant.a_{s}"] for s in SIDES])


def run_experiment(fmu_path: str | Path, name: str, period: np.ndarray, fs_hz: float, mode: str, n_periods: int,
                   parameters: Mapping[str, Any] | None = None, compensator: str | Path | None = None) -> Experiment:
    """Repeat one excitation period ``n_periods`` times on the plant in ``mode``.

    Parameters
    ----------
    period : one period of the excitation [m], sampled at ``fs_hz`` (the communication rate)
    mode : ``"common"`` or ``"differential"``
    parameters : plant parameter overrides
    compensator : a pass-through BoomController FMU with its friction compensation on, put in
        front of the plant (module docstring); None: the plant alone
    """
    if mode not in MODES:
        raise InputError(f"mode must be one of {sorted(MODES)}, not {mode!r}")
    signal = np.tile(np.asarray(period, dtype=float), n_periods)
    t = np.arange(signal.size) / fs_hz
    u = np.outer(signal, MODES[mode])
    if compensator is None:
        result = simulate_plant(fmu_path, t, {"u_left": u[:, 0], "u_right": u[:, 1]}, parameters,
                                outputs=["a_left", "a_right"])
        a = np.column_stack([result["a_left"], result["a_right"]])
    else:
        a = through_compensator(fmu_path, compensator, t, u, parameters)
    return Experiment(name, mode, u, a, fs_hz, len(period), dict(parameters or {}))


def run_experiments(fmu_path: str | Path, excitations: Sequence[tuple[str, np.ndarray]], fs_hz: float,
                    modes: Sequence[str], n_periods: int, parameters: Mapping[str, Any] | None = None,
                    workers: int | None = None, progress: bool | None = False,
                    compensator: str | Path | None = None, client: Any = None) -> list[Experiment]:
    """Every excitation in every mode on ``client``, or on a local dask cluster of ``workers``
    processes (default: the CPU count).

    Returns the experiments in the order (excitation, mode) of the arguments; ``progress``
    shows a bar of finished experiments (None: only on a terminal).
    """
    jobs = [(str(fmu_path), name, period, fs_hz, mode, n_periods, parameters,
             None if compensator is None else str(compensator))
            for name, period in excitations for mode in modes]
    return run_parallel(run_experiment, jobs, workers, progress, unit="experiment", client=client)
