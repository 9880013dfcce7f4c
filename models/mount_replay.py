"""Replaying measured mount motion: a recording of the boom mount's motion (a tractor's hitch in
the field, or the paper's lab set-up, a shaker platform playing track-derived jolt and yaw)
drives the boom in place of the Track and Tractor models.

:func:`read_mount_motion` reads and checks the recording, a CSV file with the columns

==============  ======  ==============================================
``time``        s       strictly increasing (the first column)
``x_mount``     m       fore-aft displacement of the mount
``psi_mount``   rad     yaw angle of the mount
``v_mount``     m/s     optional: fore-aft velocity
``r_mount``     rad/s   optional: yaw rate
==============  ======  ==============================================

and derives a missing rate from its displacement (:func:`derive_rate`): the central difference
(``numpy.gradient``) of the signal smoothed by a 2nd-order Butterworth low-pass run forwards and
backwards (``scipy.signal.filtfilt``, so without phase lag) at :data:`CUTOFF_HZ`, or a quarter of
the sampling rate where that is lower. Why 20 Hz: the mount moves with the tractor's body
modes (1-7 Hz) and the boom responds below the valves' 8 Hz; the zero-phase filter (magnitude
1 / (1 + (f/fc)^4)) takes 1.5 % off at 7 Hz and 0.2 % at 4 Hz, while it removes the sensor noise
above 20 Hz that differencing amplifies in proportion to frequency. Positions and angles are
used as recorded; only the derived rates are filtered.

:func:`replay_system` is the variant of a boom-suspension system the replay runs: the
components that drive BoomPlant's mount inputs (Track and Tractor in ours), and those that feed
only them, are removed, so that the mount inputs are free; :func:`replay` runs it with the
recording as the master's external inputs (linearly interpolated to the communication points).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt

from sprayboom.common.errors import InputError
from sprayboom.cosim.inputs import read_input_csv
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.system import System
from sprayboom.models.suspension import MOUNT

PLANT = "BoomPlant"
REQUIRED = ("x_mount", "psi_mount")
RATES = {"v_mount": "x_mount", "r_mount": "psi_mount"}  # rate -> the displacement it is derived from
CUTOFF_HZ = 20.0
FILTER_ORDER = 2
MIN_SAMPLES = 10  # filtfilt pads by 3 x (order + 1) samples on each side


@dataclass(frozen=True)
class MountMotion:
    """A checked recording: ``time`` [s] and the four mount signals in SI units; ``derived``
    names the rates computed by :func:`derive_rate` (with ``cutoff_hz``), not read."""

    path: Path
    time: np.ndarray
    signals: dict[str, np.ndarray]
    derived: tuple[str, ...]
    cutoff_hz: float | None

    def inputs(self, component: str = PLANT) -> dict[str, np.ndarray]:
        """The master's external inputs: ``time`` and ``<component>.<signal>`` columns."""
        return {"time": self.time, **{f"{component}.{n}": self.signals[n] for n in MOUNT}}

    def describe(self) -> str:
        """The file, its rows and span, and how the rates were obtained (for a log line)."""
        how = (f"; {', '.join(self.derived)} derived (Butterworth {self.cutoff_hz:g} Hz, zero phase, central "
               "difference)") if self.derived else "; rates as recorded"
        return f"{self.path} ({self.time.size} rows, {self.time[0]:g}-{self.time[-1]:g} s{how})"

    def window(self, step_size: float, stop_time: float | None = None) -> tuple[float, float]:
        """(start, stop) [s] of a replay at ``step_size``: from the first time to ``stop_time``,
        by default the last time rounded down to a whole number of steps; InputError if
        ``stop_time`` is after the recording's end."""
        start, end = float(self.time[0]), float(self.time[-1])
        if stop_time is None:
            return start, start + step_size * math.floor((end - start) / step_size + 1e-9)
        if stop_time > end + 1e-9 * max(1.0, abs(end)):
            raise InputError(f"stop time {stop_time:g} s is after the end of the mount motion {self.path} ({end:g} s)")
        return start, stop_time


def derive_rate(time: np.ndarray, values: np.ndarray, cutoff_hz: float = CUTOFF_HZ) -> tuple[np.ndarray, float]:
    """The time derivative of a sampled signal (module docstring) and the cut-off used [Hz].

    The signal is interpolated onto a uniform grid at its median sampling interval (the
    recording itself where it is uniform), filtered, differenced, and the derivative
    interpolated back to ``time``.
    """
    dt = float(np.median(np.diff(time)))
    n = int(round((time[-1] - time[0]) / dt)) + 1
    grid = time[0] + dt * np.arange(n)
    uniform = np.interp(grid, time, values)
    fc = min(cutoff_hz, 0.25 / dt)
    b, a = butter(FILTER_ORDER, fc, fs=1.0 / dt)
    smooth = filtfilt(b, a, uniform)
    return np.interp(time, grid, np.gradient(smooth, dt, edge_order=2)), fc


def read_mount_motion(path: str | Path, cutoff_hz: float = CUTOFF_HZ) -> MountMotion:
    """Read and check a mount-motion CSV (module docstring).

    Raises
    ------
    InputError
        naming the file (and the line and column of a bad cell or time): a missing or unknown
        column, a cell that is not a finite number, a time that does not increase, too few rows.
    """
    path = Path(path)
    time, columns = read_input_csv(path)  # names file, line and column of a bad cell
    with open(path, newline="", encoding="utf-8") as f:
        first = next(csv.reader(f))[0].strip()
    if first != "time":
        raise InputError(f"mount motion {path}, line 1, column 1: the first column must be 'time' (s), not {first!r}")
    allowed = set(REQUIRED) | set(RATES)
    unknown = [n for n in columns if n not in allowed]
    if unknown:
        raise InputError(f"mount motion {path}, line 1: unknown column(s) {unknown}; the columns are time, "
                         f"{', '.join(REQUIRED)} and optionally {', '.join(RATES)}")
    missing = [n for n in REQUIRED if n not in columns]
    if missing:
        raise InputError(f"mount motion {path}, line 1: column(s) {missing} missing (found: time, "
                         f"{', '.join(columns) or 'nothing else'}); required: time, {', '.join(REQUIRED)}")
    same = np.flatnonzero(np.diff(time) <= 0)
    if same.size:
        i = int(same[0]) + 1
        raise InputError(f"mount motion {path}, line {i + 2}, column 1 (time): {time[i]!r} s does not increase "
                         f"on the previous {time[i - 1]!r} s (the times must increase strictly)")
    if time.size < MIN_SAMPLES:
        raise InputError(f"mount motion {path}: {time.size} rows; at least {MIN_SAMPLES} are needed")
    signals = {n: columns[n] for n in REQUIRED}
    derived, used = [], None
    for rate, source in RATES.items():
        if rate in columns:
            signals[rate] = columns[rate]
        else:
            signals[rate], used = derive_rate(time, columns[source], cutoff_hz)
            derived.append(rate)
    return MountMotion(path, time, signals, tuple(derived), used)


def replay_system(system: System, component: str = PLANT) -> System:
    """``system`` without what drives ``component``'s mount inputs (module docstring).

    Raises
    ------
    InputError
        if the system has no such component or nothing drives its mount inputs.
    """
    names = {c.name for c in system.components}
    if component not in names:
        raise InputError(f"system {system.name!r} has no component {component!r} whose mount inputs the recording "
                         f"can drive (components: {', '.join(sorted(names))})")
    targets = {f"{component}.{m}" for m in MOUNT}
    cut = [c for c in system.connections if c.target in targets]
    removed = {c.source_component for c in cut} - {component}
    while True:  # also drop what feeds only removed components (Track, which feeds the Tractor)
        kept = [c for c in system.connections if c not in cut and c.target_component not in removed]
        feeding = {c.source_component for c in kept}
        more = {c.source_component for c in system.connections
                if c.target_component in removed and c.source_component not in feeding | removed | {component}}
        if not more:
            break
        removed |= more
    lost = [f"{c.source} -> {c.target}" for c in system.connections
            if c.source_component in removed and c.target_component not in removed and c not in cut]
    if lost:
        raise InputError(f"system {system.name!r}: {', '.join(sorted(removed))} would be replaced by the mount motion, "
                         f"but also drive {'; '.join(lost)}")
    connections = tuple(c for c in system.connections
                        if c not in cut and c.source_component not in removed and c.target_component not in removed)
    return System(f"{system.name}_mount_replay", tuple(c for c in system.components if c.name not in removed),
                  connections, system.step_size, system.stop_time)


def replay(system: System, mount_motion: str | Path | MountMotion, stop_time: float | None = None,
           step_size: float | None = None, component: str = PLANT, **options: Any):
    """Run ``system`` with its mount motion replayed from a recording.

    Parameters
    ----------
    system : a boom-suspension system (e.g. read from BoomSuspension.ssp)
    mount_motion : the recording's CSV path, or one read by :func:`read_mount_motion`
    stop_time : [s]; default the recording's last time (to a whole number of steps). The run
        starts at the recording's first time.
    step_size : [s]; default the system's
    options : passed on to :func:`sprayboom.cosim.master.simulate_system` (outputs, scheme, output, ...)

    Returns
    -------
    what :func:`sprayboom.cosim.master.simulate_system` returns
    """
    motion = mount_motion if isinstance(mount_motion, MountMotion) else read_mount_motion(mount_motion)
    variant = replay_system(system, component)
    step = step_size if step_size is not None else variant.step_size
    if step is None:
        raise InputError("give step_size (the system defines none)")
    start, stop = motion.window(step, stop_time)
    if "inputs" in options:
        raise InputError("the mount motion is the replay's external input; other external inputs cannot be added")
    return simulate_system(variant, stop, step, start_time=start, inputs=motion.inputs(component), **options)
