"""The position loops' dead band, measured on the rig: ramps of the setpoint, plant as a black box.

The seals' friction makes each position loop a dead band: a rod moves only once the loop's
pressure, ``Kp`` times the setpoint error, overcomes the friction, so a rod following a ramp
lags it by the dead band plus a part that grows with the speed (viscous friction, the valves'
lag). The experiment drives both setpoints together (common mode, mount at rest) with
triangles of ``amplitude_m`` at two speeds above the seals' Stribeck velocity, reads the LVDTs,
and takes the median lag over the middle half of each ramp, rising and falling apart (the area
asymmetry makes the two differ about four-fold). The lag's speed-independent part, the straight
line through the two speeds extrapolated to zero, is the dead band that a dead-band inverse in
the controller adds to its command (:class:`sprayboom.fmubuild.design_file.FrictionCompensation`).

A dead-band inverse is safe only where it does not exceed the dead band it meets: a smaller one
leaves a smaller dead band (the composite stays in the sector [0, 1]), a larger one overshoots at
every reversal, a relay that the loop can turn into a limit cycle (the compensated design of the
design-gates issue was unstable where the seals were lighter and the valves slower). The
compensation that is safe over a box of plant parameters is therefore the smallest dead band in
the box (:func:`robust_deadband`). The dead band is the seals' friction over the position loop's
stiffness (DESIGN: ``F_C / (Kp A)``): it grows with the friction levels (``F_coulomb``,
``mu_seal``) and falls with the gain (``Kp``), so its smallest value lies where those are at the
box's low, low and high ends; the static ratio moves it either way by a few per cent, so both
its ends are measured there, the same way as the nominal one, and per direction the smaller
taken (:data:`DEADBAND_GROWS_WITH`, :data:`DEADBAND_FALLS_WITH`, :data:`DEADBAND_EITHER`). The
other parameters of the gate-(c) box (masses, viscous friction, bulk modulus, valve bandwidth)
change the lag's speed-dependent part, which the extrapolation to zero speed removes. (At the
box's high-friction corners the 30 mm ramps do not move the rods far enough to measure a lag;
the minimum does not need them.) This form was chosen, with this reason, before any Monte Carlo
saw it (the gate-(c) issue).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sprayboom.common.errors import IdentificationError
from sprayboom.cosim.parallel import run_parallel
from sprayboom.plant.simulate import simulate_plant

SIDES = ("left", "right")
#: Plant parameters the dead band grows with (the seals' Coulomb level and pressure part), falls
#: with (the position loops' gain), and moves either way with (the seals' static part).
DEADBAND_GROWS_WITH = ("F_coulomb", "mu_seal")
DEADBAND_FALLS_WITH = ("Kp",)
DEADBAND_EITHER = ("static_ratio",)
DEADBAND_PARAMETERS = DEADBAND_GROWS_WITH + DEADBAND_FALLS_WITH + DEADBAND_EITHER


@dataclass(frozen=True)
class RampLag:
    """Median lag of a rod behind a ramp of the setpoint [m] (positive: behind it)."""

    speed_m_s: float
    side: str
    extending: float
    retracting: float


@dataclass(frozen=True)
class DeadBand:
    """The dead band of the position loops (mean of the two cylinders) and the lags it comes from.

    ``extend_m``: the setpoint must rise this far past a stuck rod before it follows;
    ``retract_m``: the same falling [m].
    """

    extend_m: float
    retract_m: float
    lags: tuple[RampLag, ...]
    amplitude_m: float

    def table(self) -> list[list[str]]:
        """Rows (speed [mm/s], side, lag extending / retracting [mm]) for a report."""
        return [[f"{g.speed_m_s * 1e3:g}", g.side, f"{g.extending * 1e3:.2f}", f"{g.retracting * 1e3:.2f}"]
                for g in self.lags]


def triangle(speed_m_s: float, amplitude_m: float, cycles: int, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """A triangle from 0 between +-amplitude at the given speed: time [s] and setpoint [m]."""
    period = 4.0 * amplitude_m / speed_m_s
    t = np.arange(int(round(cycles * period * fs_hz)) + 1) / fs_hz
    phase = (t / period) % 1.0
    shape = np.where(phase < 0.25, 4 * phase, np.where(phase < 0.75, 2 - 4 * phase, 4 * phase - 4))
    return t, amplitude_m * shape


def ramp_lags(fmu_path: str | Path, speed_m_s: float, amplitude_m: float = 0.03, cycles: int = 3,
              fs_hz: float = 1000.0, parameters: Mapping[str, Any] | None = None) -> list[RampLag]:
    """Lags of both rods behind triangles of the common setpoint at one speed (the first cycle
    settles and is left out)."""
    t, u = triangle(speed_m_s, amplitude_m, cycles, fs_hz)
    result = simulate_plant(fmu_path, t, {"u_left": u, "u_right": u}, parameters, outputs=["rod_left", "rod_right"])
    period = 4.0 * amplitude_m / speed_m_s
    rising = np.gradient(u) > 0
    middle = (np.abs(u) <= 0.5 * amplitude_m) & (t >= period)
    lags = []
    for side in SIDES:
        lag = u - result[f"rod_{side}"]
        up, down = lag[middle & rising], lag[middle & ~rising]
        if up.size == 0 or down.size == 0:
            raise IdentificationError(f"the ramp at {speed_m_s} m/s has no steady part to measure the lag on")
        lags.append(RampLag(speed_m_s, side, float(np.median(up)), float(-np.median(down))))
    return lags


def identify_deadband(fmu_path: str | Path, speeds_m_s: Sequence[float] = (0.02, 0.04), amplitude_m: float = 0.03,
                      parameters: Mapping[str, Any] | None = None) -> DeadBand:
    """The dead band of the position loops from ramps at two speeds (module docstring).

    Parameters
    ----------
    fmu_path : the plant FMU
    speeds_m_s : two ramp speeds [m/s]; 20 and 40 mm/s, above the seals' 10 mm/s Stribeck velocity
        (the kinetic friction, which a rod in motion meets) and about the rod speeds of the
        controlled boom (3 mm at 1-2 Hz)
    amplitude_m : triangle amplitude [m]; 30 mm leaves a steady middle half well beyond the dead band
    parameters : plant parameter overrides

    Raises
    ------
    IdentificationError
        The speeds are not two different positive values, or a lag is negative (the rod ahead of
        its setpoint: no dead band to invert).
    """
    speeds = [float(v) for v in speeds_m_s]
    if len(speeds) != 2 or min(speeds) <= 0 or speeds[0] == speeds[1]:
        raise IdentificationError(f"speeds_m_s must be two different positive speeds, not {list(speeds_m_s)}")
    lags = [g for v in speeds for g in ramp_lags(fmu_path, v, amplitude_m, parameters=parameters)]
    edges = []
    for direction in ("extending", "retracting"):
        at = [np.mean([getattr(g, direction) for g in lags if g.speed_m_s == v]) for v in speeds]
        # straight line through (v1, lag1), (v2, lag2), at v = 0
        zero_speed = at[0] - speeds[0] * (at[1] - at[0]) / (speeds[1] - speeds[0])
        if not zero_speed >= 0.0:
            raise IdentificationError(f"the {direction} lag extrapolates to {zero_speed * 1e3:.2f} mm at rest: "
                                      "no dead band to invert")
        edges.append(float(zero_speed))
    return DeadBand(edges[0], edges[1], tuple(lags), float(amplitude_m))


@dataclass(frozen=True)
class RobustDeadBand:
    """The dead band that a compensation may invert everywhere in a box (module docstring).

    ``extend_m``, ``retract_m``: per direction the smallest over the corners measured [m];
    ``nominal``: the dead band at the plant's own parameters; ``corners``: each corner's
    parameters (those of the box it sets) and dead band; ``box``: the box's ranges of
    :data:`DEADBAND_PARAMETERS`.
    """

    extend_m: float
    retract_m: float
    nominal: DeadBand
    corners: tuple[tuple[Mapping[str, float], DeadBand], ...]
    box: Mapping[str, tuple[float, float]]

    @property
    def fractions(self) -> tuple[float, float]:
        """The compensation as a fraction of the nominal dead band, extending and retracting."""
        return self.extend_m / self.nominal.extend_m, self.retract_m / self.nominal.retract_m


def _corner_deadband(fmu_path: str, parameters: Mapping[str, Any]) -> DeadBand:
    return identify_deadband(fmu_path, parameters=parameters)


def robust_deadband(fmu_path: str | Path, box: Mapping[str, Sequence[float]], parameters: Mapping[str, Any] | None = None,
                    client: Any = None, nominal: DeadBand | None = None) -> RobustDeadBand:
    """The smallest dead band of ``box`` (module docstring).

    Parameters
    ----------
    fmu_path : the plant FMU (the rig)
    box : plant parameter -> (low, high); those of :data:`DEADBAND_PARAMETERS` it names set the
        corners measured, the others stay at ``parameters``
    parameters : the plant's parameter overrides (the rig's)
    client : a dask Client to measure the corners on (None: a local cluster)
    nominal : the dead band at ``parameters``, when measured already

    Raises
    ------
    IdentificationError
        when the box names none of :data:`DEADBAND_PARAMETERS`, or a corner has no dead band.
    """
    names = [n for n in DEADBAND_PARAMETERS if n in box]
    if not names:
        raise IdentificationError(f"the box names none of the dead band's parameters ({', '.join(DEADBAND_PARAMETERS)})")
    ranges = {n: (float(box[n][0]), float(box[n][1])) for n in names}
    fixed = {n: ranges[n][0] for n in DEADBAND_GROWS_WITH if n in ranges}
    fixed.update({n: ranges[n][1] for n in DEADBAND_FALLS_WITH if n in ranges})
    either = [n for n in DEADBAND_EITHER if n in ranges]
    base = dict(parameters or {})
    corners = [{**fixed, **{n: ranges[n][(k >> i) & 1] for i, n in enumerate(either)}} for k in range(2 ** len(either))]
    jobs = [(str(fmu_path), {**base, **c}) for c in corners]
    if nominal is None:
        jobs.append((str(fmu_path), base))
    measured = run_parallel(_corner_deadband, jobs, progress=False, unit="corner", client=client)
    nominal = nominal or measured[-1]
    pairs = tuple((c, d) for c, d in zip(corners, measured))
    return RobustDeadBand(min(d.extend_m for _, d in pairs), min(d.retract_m for _, d in pairs), nominal, pairs, ranges)
