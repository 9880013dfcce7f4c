"""The boom-suspension system: Track -> Tractor -> BoomPlant <-> BoomController (DESIGN section 4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from cosim.system import ComponentSpec, Connection, System
from cosim.tracks import BUILTIN_TRACKS

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
WHEELS = ("z_fl", "z_fr", "z_rl", "z_rr")
MOUNT = ("x_mount", "v_mount", "psi_mount", "r_mount")
SENSORS = ("a_left", "a_right")
SETPOINTS = ("u_left", "u_right")

CONNECTIONS = (
    *[Connection(f"Track.{w}", f"Tractor.{w}") for w in WHEELS],
    *[Connection(f"Tractor.{m}", f"BoomPlant.{m}") for m in MOUNT],
    *[Connection(f"BoomPlant.{a}", f"BoomController.{a}") for a in SENSORS],
    *[Connection(f"BoomController.{u}", f"BoomPlant.{u}") for u in SETPOINTS],
)


def boom_suspension(fmu_dir: str | Path, fmi_version: int = 2, track: int = 2, speed_m_s: float | None = None,
                    controller_enabled: bool = True, parameters: Mapping[str, Any] | None = None,
                    step_size: float = 1e-3, stop_time: float = 60.0) -> System:
    """The four-FMU system from ``fmu_dir/fmi<version>/<Model>.fmu``.

    Parameters
    ----------
    track : 1 smooth, 2 rough (built-in tracks), 0 a user profile (set ``Track.profile``)
    speed_m_s : forward speed [m/s], set on the Track and the Tractor alike (default: the
        track's test speed; the rough one's for a user profile)
    controller_enabled : BoomController.enabled
    parameters : further ``Component.variable`` values
    """
    folder = Path(fmu_dir) / f"fmi{fmi_version}"
    speed = speed_m_s if speed_m_s is not None else BUILTIN_TRACKS.get(track, BUILTIN_TRACKS[2]).speed_m_s
    values: dict[str, dict[str, Any]] = {m: {} for m in MODELS}
    values["Track"].update(track=track, speed=speed)
    values["Tractor"]["speed"] = speed
    values["BoomController"]["enabled"] = controller_enabled
    system = System(
        name="BoomSuspension",
        components=tuple(ComponentSpec(m, folder / f"{m}.fmu", values[m]) for m in MODELS),
        connections=CONNECTIONS, step_size=step_size, stop_time=stop_time)
    return system.with_parameters(parameters or {})
