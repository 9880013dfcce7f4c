"""Linearisation of the BoomPlant equations about rest, for modal figures and cross-checks.

This is the small-signal form of ``fmu_src/BoomPlant/model.c`` with the mount at rest and the
rods at mid-stroke. What does not linearise is stated, not hidden:

* Coulomb, Stribeck and joint friction have no small-signal slope that means anything (their
  smoothed slope at zero speed is a numerical device), so only viscous friction is kept.
* The signed valve command pressurises the bore side for positive and the rod side for negative
  commands; the linear model takes one branch: ``"push"`` (bore side only), ``"pull"`` (rod side
  only) or ``"mean"`` (half of each, the describing-function average of the two).

The identification pipeline never uses this model: it sees only the FMU's inputs and outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from plant.parameters import check_parameters, default_parameters

STATES = ("x_frame", "psi_frame", "theta_left", "theta_right",
          "v_frame", "r_frame", "omega_left", "omega_right",
          "pA_left", "pB_left", "pA_right", "pB_right",
          "refA_left", "drefA_left", "refB_left", "drefB_left",
          "refA_right", "drefA_right", "refB_right", "drefB_right")
INPUTS = ("u_left", "u_right", "x_mount", "v_mount", "psi_mount", "r_mount")
OUTPUTS = ("a_left", "a_right", "tip_left", "tip_right", "rod_left", "rod_right")
BRANCHES = {"push": 1.0, "pull": 0.0, "mean": 0.5}


@dataclass(frozen=True)
class LinearPlant:
    """x' = A x + B u, y = C x + D u with the names of STATES, INPUTS and OUTPUTS."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    parameters: Mapping[str, Any]
    branch: str

    def frequency_response(self, f_hz: np.ndarray, output: str, input: str) -> np.ndarray:
        """Complex response of ``output`` to ``input`` at the frequencies ``f_hz``.

        For the mount inputs the position and its rate are driven together (v = s x), so
        ``input="x_mount"`` means a fore-aft mount motion and ``"psi_mount"`` a yaw motion.
        """
        i = OUTPUTS.index(output)
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        b = self.B[:, INPUTS.index(input)]
        d = self.D[i, INPUTS.index(input)]
        rate = {"x_mount": "v_mount", "psi_mount": "r_mount"}.get(input)
        out = np.empty(s.shape, dtype=complex)
        eye = np.eye(self.A.shape[0])
        for k, sk in enumerate(s.flat):
            bk = b + (sk * self.B[:, INPUTS.index(rate)] if rate else 0.0)
            dk = d + (sk * self.D[i, INPUTS.index(rate)] if rate else 0.0)
            out.flat[k] = self.C[i] @ np.linalg.solve(sk * eye - self.A, bk) + dk
        return out


@dataclass(frozen=True)
class Mode:
    frequency_hz: float
    damping: float
    kind: str  # translation, rotation, arm (translation), arm (rotation), hydraulic, valve

    def __str__(self) -> str:
        return f"{self.kind}: {self.frequency_hz:.2f} Hz, damping {self.damping:.3f}"


def mass_matrix(p: Mapping[str, Any]) -> np.ndarray:
    """Mass matrix of (x, psi, theta_left, theta_right), as in model.c."""
    m, L, h = p["m_arm"], p["L_arm"], p["y_hinge"]
    second = m * (h * h + h * L + L * L / 3)
    first_rel, second_rel, mixed = m * L / 2, m * L * L / 3, m * (h * L / 2 + L * L / 3)
    static = -p["m_frame"] * p["y_cg_frame"]
    return np.array([
        [p["m_frame"] + p["m_sledge"] + 2 * m, static, -first_rel, first_rel],
        [static, p["J_frame"] + p["m_frame"] * p["y_cg_frame"] ** 2 + 2 * second, mixed, mixed],
        [-first_rel, mixed, second_rel, 0.0],
        [first_rel, mixed, 0.0, second_rel],
    ])


def linearize(parameters: Mapping[str, Any] | None = None, branch: str = "mean") -> LinearPlant:
    """Small-signal state-space model of the plant about rest.

    Parameters
    ----------
    parameters : overrides of the default BoomPlant parameters
    branch : ``"push"``, ``"pull"`` or ``"mean"`` (see the module docstring)
    """
    if branch not in BRANCHES:
        raise ValueError(f"branch must be one of {sorted(BRANCHES)}, not {branch!r}")
    p = {**default_parameters(), **check_parameters(parameters or {})}
    alpha = BRANCHES[branch]
    area_a = np.pi / 4 * p["d_piston"] ** 2
    area_b = np.pi / 4 * (p["d_piston"] ** 2 - p["d_rod"] ** 2)
    d = p["y_cylinder"]
    conductance = p["Q_valve_max"] / p["dp_valve_band"]
    w = 2 * np.pi * p["f_valve"]
    arm_inertia = p["m_arm"] * p["L_arm"] ** 2 / 3
    c_arm = 2 * p["zeta_arm"] * np.sqrt(p["k_arm"] * arm_inertia)
    minv = np.linalg.inv(mass_matrix(p))

    n, ni = len(STATES), len(INPUTS)
    A, B = np.zeros((n, n)), np.zeros((n, ni))
    # rod position of cylinder i: T[i] @ (q - mount); left at +d, right at -d
    T = np.array([[1.0, -d, 0.0, 0.0], [1.0, d, 0.0, 0.0]])
    mount_pos = np.zeros((4, ni)); mount_pos[0, 2] = 1.0; mount_pos[1, 4] = 1.0
    mount_vel = np.zeros((4, ni)); mount_vel[0, 3] = 1.0; mount_vel[1, 5] = 1.0

    A[0:4, 4:8] = np.eye(4)
    force_x, force_u = np.zeros((4, n)), np.zeros((4, ni))  # generalized forces
    half_stroke = 0.5 * p["stroke"]
    for side in range(2):
        pa, pb, ref = 8 + 2 * side, 9 + 2 * side, 12 + 4 * side
        rod_x = np.zeros(n); rod_x[0:4] = T[side]
        rate_x = np.zeros(n); rate_x[4:8] = T[side]
        rod_u, rate_u = -T[side] @ mount_pos, -T[side] @ mount_vel
        # F = pA A_A - pB A_B - c_v rdot
        f_x = np.zeros(n); f_x[pa] = area_a; f_x[pb] = -area_b
        f_x -= p["c_viscous"] * rate_x
        f_u = -p["c_viscous"] * rate_u
        force_x += np.outer(T[side], f_x)
        force_u += np.outer(T[side], f_u)
        # command c = Kp (u - r); A valve gets alpha c, B valve gets -(1 - alpha) c
        for k, share in ((ref, alpha), (ref + 2, -(1.0 - alpha))):
            A[k, k + 1] = 1.0
            A[k + 1, k] = -w * w
            A[k + 1, k + 1] = -2 * p["zeta_valve"] * w
            A[k + 1] += -w * w * share * p["Kp"] * rod_x
            B[k + 1] += -w * w * share * p["Kp"] * rod_u
            B[k + 1, side] += w * w * share * p["Kp"]
        vol_a = p["V_hose"] + area_a * half_stroke
        vol_b = p["V_hose"] + area_b * half_stroke
        ka, kb = p["beta_oil"] / vol_a, p["beta_oil"] / vol_b
        A[pa, ref] = ka * conductance; A[pa, pa] = -ka * conductance
        A[pa] += -ka * area_a * rate_x; B[pa] += -ka * area_a * rate_u
        A[pb, ref + 2] = kb * conductance; A[pb, pb] = -kb * conductance
        A[pb] += kb * area_b * rate_x; B[pb] += kb * area_b * rate_u
    stiff = np.zeros((4, n)); stiff[2, 2] = stiff[3, 3] = p["k_arm"]; stiff[2, 6] = stiff[3, 7] = c_arm
    A[4:8] = minv @ (force_x - stiff)
    B[4:8] = minv @ force_u

    r_acc, r_tip = p["y_hinge"] + p["r_accel"], p["y_hinge"] + p["L_arm"]
    C, D = np.zeros((len(OUTPUTS), n)), np.zeros((len(OUTPUTS), ni))
    for i, (sign, w_idx) in enumerate(((-1.0, 6), (1.0, 7))):  # accelerometers
        row = A[4] + sign * r_acc * A[5] + sign * p["r_accel"] * A[w_idx]
        C[i] = row
        D[i] = B[4] + sign * r_acc * B[5] + sign * p["r_accel"] * B[w_idx]
    C[2, 0], C[2, 1], C[2, 2] = 1.0, -r_tip, -p["L_arm"]
    C[3, 0], C[3, 1], C[3, 3] = 1.0, r_tip, p["L_arm"]
    C[4, 0:4], D[4] = T[0], -T[0] @ mount_pos
    C[5, 0:4], D[5] = T[1], -T[1] @ mount_pos
    return LinearPlant(A, B, C, D, p, branch)


def modes(plant: LinearPlant, max_hz: float = 50.0) -> list[Mode]:
    """Oscillatory and real poles below ``max_hz``, each labelled by where its energy sits."""
    values, vectors = np.linalg.eig(plant.A)
    p = plant.parameters
    M = np.diag(mass_matrix(p))
    compliance = p["V_hose"] / p["beta_oil"]  # per-chamber oil compliance: energy scale of pressures
    out = []
    for lam, vec in zip(values, vectors.T):
        if lam.imag < 0 or abs(lam) < 1e-9 or abs(lam) / (2 * np.pi) > max_hz:
            continue
        kinetic = np.abs(vec[4:8]) ** 2 * M
        energy = {
            "mechanical": kinetic.sum() + p["k_arm"] * np.sum(np.abs(vec[2:4]) ** 2),
            "hydraulic": compliance * np.sum(np.abs(vec[8:12]) ** 2),
            "valve": compliance * np.sum(np.abs(vec[12:20:2]) ** 2),
        }
        kind = max(energy, key=energy.get)
        if kind == "mechanical":
            share = {"translation": kinetic[0], "rotation": kinetic[1], "arm": kinetic[2] + kinetic[3]}
            kind = max(share, key=share.get)
            if kind == "arm":
                symmetric = abs(vec[6] + vec[7]) < abs(vec[6] - vec[7])  # theta_L = -theta_R moves with jolt
                kind = "arm (translation)" if symmetric else "arm (rotation)"
        out.append(Mode(abs(lam) / (2 * np.pi), -lam.real / abs(lam), kind))
    return sorted(out, key=lambda m: m.frequency_hz)


def position_loop_damping(parameters: Mapping[str, Any] | None = None, max_hz: float = 20.0) -> float:
    """Smallest damping ratio of the translation and rotation modes below ``max_hz``, over the push
    and pull branches (the arm modes keep their own structural damping).

    The rule behind the default ``Kp``: the largest gain (in steps of 1e7 Pa/m) that keeps this
    at 0.05 or more.
    """
    worst = np.inf
    for branch in ("push", "pull"):
        for mode in modes(linearize(parameters, branch), max_hz):
            if mode.kind in ("translation", "rotation"):
                worst = min(worst, mode.damping)
    return float(worst)
