"""The boom-suspension system: Track -> Tractor -> BoomPlant <-> BoomController (DESIGN section 4).

The system is its connections: the components are the models they name, in signal order
(:data:`COMPONENTS`), each an FMU of the same name built by ``build_fmu.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from sprayboom.cosim.ssp import write_ssp
from sprayboom.cosim.system import ComponentSpec, Connection, System
from sprayboom.models.tracks import BUILTIN_TRACKS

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

#: The components, in the order the connections first name them (the signal path).
COMPONENTS: tuple[str, ...] = tuple(dict.fromkeys(
    name for c in CONNECTIONS for name in (c.source_component, c.target_component)))

SYSTEM_FILE = "BoomSuspension.ssp"


def boom_suspension(fmu_dir: str | Path, fmi_version: int = 2, track: int = 2, speed_m_s: float | None = None,
                    controller_enabled: bool = True, parameters: Mapping[str, Any] | None = None,
                    step_size: float = 1e-3, stop_time: float = 60.0,
                    fmus: Mapping[str, str | Path] | None = None) -> System:
    """The four-FMU system from ``fmu_dir/fmi<version>/<Model>.fmu``.

    Parameters
    ----------
    track : 1 smooth, 2 rough (built-in tracks), 0 a user profile (set ``Track.profile``)
    speed_m_s : forward speed [m/s], set on the Track and the Tractor alike (default: the
        track's test speed; the rough one's for a user profile)
    controller_enabled : BoomController.enabled
    parameters : further ``Component.variable`` values
    fmus : model -> its FMU (archive or extracted folder), in place of the one in ``fmu_dir``
    """
    folder = Path(fmu_dir) / f"fmi{fmi_version}"
    paths = {m: folder / f"{m}.fmu" for m in COMPONENTS}
    paths.update({m: Path(p) for m, p in (fmus or {}).items()})
    speed = speed_m_s if speed_m_s is not None else BUILTIN_TRACKS.get(track, BUILTIN_TRACKS[2]).speed_m_s
    values: dict[str, dict[str, Any]] = {m: {} for m in COMPONENTS}
    values["Track"].update(track=track, speed=speed)
    values["Tractor"]["speed"] = speed
    values["BoomController"]["enabled"] = controller_enabled
    system = System(
        name="BoomSuspension",
        components=tuple(ComponentSpec(m, paths[m], values[m]) for m in COMPONENTS),
        connections=CONNECTIONS, step_size=step_size, stop_time=stop_time)
    return system.with_parameters(parameters or {})


def write_system_files(fmu_dir: str | Path, versions: Sequence[int] = (2, 3)) -> list[Path]:
    """``fmu_dir/fmi<v>/BoomSuspension.ssp`` for the FMUs built there (rough track, controller on)."""
    fmu_dir = Path(fmu_dir)
    return [write_ssp(boom_suspension(fmu_dir, v), fmu_dir / f"fmi{v}" / SYSTEM_FILE) for v in versions]
