"""The Tractor FMU's parameters and its linearised body modes (for reports and cross-checks).

The modes are those of the body on its tyres with the ground held still: mass matrix
diag(m, I_pitch, I_roll, m, I_yaw) on (bounce, pitch, roll, fore-aft, yaw) and the stiffness and
damping of the vertical tyres, of the longitudinal tyre compliance at the contact points (h_cg
below the centre of gravity, which couples jolt and pitch) and of the lateral tyres against yaw,
exactly as in ``fmu_src/Tractor/model.c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from sprayboom.fmubuild.variables import load_model_table

DOFS = ("bounce", "pitch", "roll", "fore-aft", "yaw")


def default_tractor_parameters() -> dict[str, Any]:
    return {v.name: v.start for v in load_model_table("Tractor").by_causality("parameter")}


@dataclass(frozen=True)
class TractorMode:
    frequency_hz: float
    damping: float
    dof: str  # the degree of freedom carrying most of the mode's kinetic energy

    def __str__(self) -> str:
        return f"{self.dof}: {self.frequency_hz:.2f} Hz, damping {self.damping:.3f}"


def body_matrices(parameters: Mapping[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices on (bounce, pitch, roll, fore-aft, yaw)."""
    p = {**default_tractor_parameters(), **(parameters or {})}
    b = p["wheelbase"] - p["a_front"]
    half = 0.5 * p["track_width"]
    M = np.diag([p["mass"], p["I_pitch"], p["I_roll"], p["mass"], p["I_yaw"]])
    K, C = np.zeros((5, 5)), np.zeros((5, 5))
    wheels = ((p["a_front"], half, "front"), (p["a_front"], -half, "front"), (-b, half, "rear"), (-b, -half, "rear"))
    for x, y, axle in wheels:
        row = np.array([1.0, -x, y, 0.0, 0.0])  # body height above the wheel: z - x theta + y phi
        K += p[f"k_{axle}"] * np.outer(row, row)
        C += p[f"c_{axle}"] * np.outer(row, row)
    contact = np.array([0.0, -p["h_cg"], 0.0, 1.0, 0.0])  # fore-aft motion of the contact points
    K += 4 * p["k_long"] * np.outer(contact, contact)
    C += 4 * p["c_long"] * np.outer(contact, contact)
    K[4, 4] += 2 * p["k_lat"] * (p["a_front"] ** 2 + b ** 2) + 4 * p["k_long"] * half ** 2
    C[4, 4] += 2 * p["c_lat"] * (p["a_front"] ** 2 + b ** 2) + 4 * p["c_long"] * half ** 2
    return M, C, K


def tractor_modes(parameters: Mapping[str, Any] | None = None) -> list[TractorMode]:
    """The five body modes, lowest first."""
    M, C, K = body_matrices(parameters)
    minv = np.linalg.inv(M)
    system = np.block([[np.zeros((5, 5)), np.eye(5)], [-minv @ K, -minv @ C]])
    values, vectors = np.linalg.eig(system)
    modes = []
    for lam, vec in zip(values, vectors.T):
        if lam.imag <= 0:
            continue
        energy = np.abs(vec[5:]) ** 2 * np.diag(M)
        modes.append(TractorMode(abs(lam) / (2 * np.pi), -lam.real / abs(lam), DOFS[int(np.argmax(energy))]))
    return sorted(modes, key=lambda m: m.frequency_hz)
