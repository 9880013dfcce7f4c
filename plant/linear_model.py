"""Linearisation of the BoomPlant equations about rest, for modal figures and cross-checks.

This is the small-signal form of ``fmu_src/BoomPlant/model.c`` with the mount at rest, the rods
at mid-stroke, the chambers at tank pressure and the arms straight. Its states are those of the
FMU, in its order (:data:`STATES`). What the linearisation does with the nonlinear parts is
stated, not hidden:

* LuGre friction about rest is the presliding contact: ``dz/dt = v`` and
  ``F = sigma0 z + (sigma1 + c_viscous) v`` (the ``|v|`` term has no slope at rest). So the
  default linear model (``friction="stuck"``) is the plant with its seals, sledge and joint
  stuck; ``sigma0`` and ``sigma1`` are those at zero chamber pressure. ``friction="sliding"``
  is the plant with its contacts sliding: Coulomb friction has no small-signal slope, so only
  the viscous part stays (the modes of the position loops, which the stuck contacts hide). With
  friction off (the linear configuration) both are the same.
* The signed valve command pressurises the bore side for positive and the rod side for negative
  commands; the linear model takes one branch: ``"push"`` (bore side only), ``"pull"`` (rod side
  only) or ``"mean"`` (half of each, the describing-function average of the two).

The identification pipeline never uses this model: it sees only the FMU's inputs and outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from sprayboom.common.errors import ModelError
from sprayboom.plant.arm_modes import eigenvalue, first_moment, mode_shape, second_moment
from sprayboom.plant.parameters import check_parameters, default_parameters

DOFS = ("x_frame", "psi_frame", "q1_left", "q2_left", "q1_right", "q2_right")
STATES = (*DOFS, *(f"d{d}" for d in DOFS),
          "pA_left", "pB_left", "pA_right", "pB_right",
          "refA_left", "drefA_left", "refB_left", "drefB_left",
          "refA_right", "drefA_right", "refB_right", "drefB_right",
          "z_seal_left", "z_seal_right", "z_sledge", "z_joint")
INPUTS = ("u_left", "u_right", "x_mount", "v_mount", "psi_mount", "r_mount")
OUTPUTS = ("a_left", "a_right", "tip_left", "tip_right", "rod_left", "rod_right", "x_frame", "psi_frame")
BRANCHES = {"push": 1.0, "pull": 0.0, "mean": 0.5}
N = len(DOFS)
_RATE, _P, _VALVE, _Z = N, 2 * N, 2 * N + 4, 2 * N + 12


@dataclass(frozen=True)
class LinearPlant:
    """x' = A x + B u, y = C x + D u with the names of STATES, INPUTS and OUTPUTS."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    parameters: Mapping[str, Any]
    branch: str
    friction: str = "stuck"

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
    kind: str  # translation, rotation, arm 1/2 (translation/rotation), hydraulic, valve, presliding

    def __str__(self) -> str:
        return f"{self.kind}: {self.frequency_hz:.2f} Hz, damping {self.damping:.3f}"


def mass_matrix(p: Mapping[str, Any]) -> np.ndarray:
    """Mass matrix of (x, psi, q1L, q2L, q1R, q2R), as in model.c: frame, sledge and two uniform
    arms clamped at +-y_hinge whose points move by x -+ (y_hinge + rho) psi + sum q_i phi_i."""
    m, L, h = p["m_arm"], p["L_arm"], p["y_hinge"]
    M = np.zeros((N, N))
    M[0, 0] = p["m_frame"] + p["m_sledge"] + 2 * m
    M[0, 1] = -p["m_frame"] * p["y_cg_frame"]
    M[1, 1] = p["J_frame"] + p["m_frame"] * p["y_cg_frame"] ** 2 + 2 * m * (h * h + h * L + L * L / 3)
    for i in (0, 1):
        first, second = first_moment(i + 1), second_moment(i + 1)
        left, right = 2 + i, 4 + i
        M[0, left] = M[0, right] = m * first
        M[1, left], M[1, right] = -m * (h * first + L * second), m * (h * first + L * second)
        M[left, left] = M[right, right] = 0.25 * m  # int phi_i^2 dxi = 1/4, modes orthogonal
    return np.triu(M) + np.triu(M, 1).T


def arm_modes_clamped(p: Mapping[str, Any]) -> tuple[float, float]:
    """Natural frequencies [Hz] of an arm's two bending modes with the frame held still."""
    return tuple(float(eigenvalue(i) ** 2 * np.sqrt(p["EI_arm"] / (p["m_arm"] * p["L_arm"] ** 3)) / (2 * np.pi))
                 for i in (1, 2))


def _contacts(p: Mapping[str, Any], M: np.ndarray, stuck: bool) -> list[dict[str, Any]]:
    """The four friction contacts at rest: their kinematic row on the DOFs and mount inputs, and
    sigma0, sigma1 (zero chamber pressure; both 0 when sliding) and the viscous coefficient."""
    d = p["y_cylinder"]
    seal_level = p["dither_factor"] * p["F_coulomb"]
    rows = [  # contact displacement = T @ q - mount
        (np.array([1.0, -d, 0, 0, 0, 0]), (1.0, -d), seal_level, p["x_presliding_seal"], 0.5 * M[0, 0],
         p["c_viscous"]),
        (np.array([1.0, d, 0, 0, 0, 0]), (1.0, d), seal_level, p["x_presliding_seal"], 0.5 * M[0, 0],
         p["c_viscous"]),
        (np.array([1.0, 0, 0, 0, 0, 0]), (1.0, 0.0), p["F_sledge"], p["x_presliding_guide"], M[0, 0], 0.0),
        (np.array([0.0, 1.0, 0, 0, 0, 0]), (0.0, 1.0), p["M_joint"], p["x_presliding_guide"] / d, M[1, 1], 0.0),
    ]
    out = []
    for T, (mx, mpsi), level, presliding, holding, viscous in rows:
        sigma0 = p["static_ratio"] * level / presliding if stuck else 0.0
        out.append({"T": T, "mount": (mx, mpsi), "sigma0": sigma0, "sigma1": np.sqrt(sigma0 * holding),
                    "viscous": viscous})
    return out


def linearize(parameters: Mapping[str, Any] | None = None, branch: str = "mean",
              friction: str = "stuck") -> LinearPlant:
    """Small-signal state-space model of the plant about rest (see the module docstring).

    Parameters
    ----------
    parameters : overrides of the default BoomPlant parameters
    branch : ``"push"``, ``"pull"`` or ``"mean"``
    friction : ``"stuck"`` (presliding contacts) or ``"sliding"`` (viscous only)
    """
    if branch not in BRANCHES:
        raise ModelError(f"branch must be one of {sorted(BRANCHES)}, not {branch!r}")
    if friction not in ("stuck", "sliding"):
        raise ModelError(f"friction must be 'stuck' or 'sliding', not {friction!r}")
    p = {**default_parameters(), **check_parameters(parameters or {})}
    alpha = BRANCHES[branch]
    area_a = np.pi / 4 * p["d_piston"] ** 2
    area_b = np.pi / 4 * (p["d_piston"] ** 2 - p["d_rod"] ** 2)
    conductance = p["Q_valve_max"] / p["dp_valve_band"]
    w = 2 * np.pi * p["f_valve"]
    M = mass_matrix(p)
    minv = np.linalg.inv(M)
    n, ni = len(STATES), len(INPUTS)
    A, B = np.zeros((n, n)), np.zeros((n, ni))
    A[0:N, _RATE:_RATE + N] = np.eye(N)
    mount_pos = np.zeros((N, ni)); mount_pos[0, 2] = 1.0; mount_pos[1, 4] = 1.0
    mount_vel = np.zeros((N, ni)); mount_vel[0, 3] = 1.0; mount_vel[1, 5] = 1.0
    force_x, force_u = np.zeros((N, n)), np.zeros((N, ni))  # generalized forces

    contacts = _contacts(p, M, friction == "stuck")
    for k, c in enumerate(contacts):  # bristle: dz/dt = contact velocity; F = sigma0 z + (sigma1 + c) v
        rate_x = np.zeros(n); rate_x[_RATE:_RATE + N] = c["T"]
        rate_u = -c["T"] @ mount_vel
        A[_Z + k] = rate_x; B[_Z + k] = rate_u
        f_x = np.zeros(n); f_x[_Z + k] = -c["sigma0"]
        f_x -= (c["sigma1"] + c["viscous"]) * rate_x
        force_x += np.outer(c["T"], f_x)
        force_u += np.outer(c["T"], -(c["sigma1"] + c["viscous"]) * rate_u)

    half_stroke = 0.5 * p["stroke"]
    for side in range(2):
        T = contacts[side]["T"]
        pa, pb, ref = _P + 2 * side, _P + 2 * side + 1, _VALVE + 4 * side
        rod_x = np.zeros(n); rod_x[0:N] = T
        rate_x = np.zeros(n); rate_x[_RATE:_RATE + N] = T
        rod_u, rate_u = -T @ mount_pos, -T @ mount_vel
        f_x = np.zeros(n); f_x[pa] = area_a; f_x[pb] = -area_b  # F = pA A_A - pB A_B
        force_x += np.outer(T, f_x)
        # command c = Kp (u - r); A valve gets alpha c, B valve gets -(1 - alpha) c
        for k, share in ((ref, alpha), (ref + 2, -(1.0 - alpha))):
            A[k, k + 1] = 1.0
            A[k + 1, k] = -w * w
            A[k + 1, k + 1] = -2 * p["zeta_valve"] * w
            A[k + 1] += -w * w * share * p["Kp"] * rod_x
            B[k + 1] += -w * w * share * p["Kp"] * rod_u
            B[k + 1, side] += w * w * share * p["Kp"]
        ka = p["beta_oil"] / (p["V_hose"] + area_a * half_stroke)
        kb = p["beta_oil"] / (p["V_hose"] + area_b * half_stroke)
        A[pa, ref] = ka * conductance; A[pa, pa] = -ka * conductance
        A[pa] += -ka * area_a * rate_x; B[pa] += -ka * area_a * rate_u
        A[pb, ref + 2] = kb * conductance; A[pb, pb] = -kb * conductance
        A[pb] += kb * area_b * rate_x; B[pb] += kb * area_b * rate_u

    stiff = np.zeros((N, n))
    modal_mass = 0.25 * p["m_arm"]
    for i, (f, zeta) in enumerate(zip(arm_modes_clamped(p), (p["zeta_arm1"], p["zeta_arm2"]))):
        k = modal_mass * (2 * np.pi * f) ** 2
        c = 2 * zeta * np.sqrt(k * modal_mass)
        for dof in (2 + i, 4 + i):
            stiff[dof, dof], stiff[dof, _RATE + dof] = k, c
    A[_RATE:_RATE + N] = minv @ (force_x - stiff)
    B[_RATE:_RATE + N] = minv @ force_u

    r_acc, r_tip = p["y_hinge"] + p["r_accel"], p["y_hinge"] + p["L_arm"]
    phi = [float(mode_shape(i, p["r_accel"] / p["L_arm"])) for i in (1, 2)]
    C, D = np.zeros((len(OUTPUTS), n)), np.zeros((len(OUTPUTS), ni))
    acc = A[_RATE:_RATE + N], B[_RATE:_RATE + N]
    for i, (sign, q1, q2) in enumerate(((-1.0, 2, 3), (1.0, 4, 5))):  # accelerometers
        C[i] = acc[0][0] + sign * r_acc * acc[0][1] + phi[0] * acc[0][q1] + phi[1] * acc[0][q2]
        D[i] = acc[1][0] + sign * r_acc * acc[1][1] + phi[0] * acc[1][q1] + phi[1] * acc[1][q2]
    C[2, [0, 1, 2, 3]] = 1.0, -r_tip, 1.0, 1.0
    C[3, [0, 1, 4, 5]] = 1.0, r_tip, 1.0, 1.0
    for i, side in ((4, 0), (5, 1)):
        C[i, 0:N], D[i] = contacts[side]["T"], -contacts[side]["T"] @ mount_pos
    C[6, 0], C[7, 1] = 1.0, 1.0
    return LinearPlant(A, B, C, D, p, branch, friction)


def modes(plant: LinearPlant, max_hz: float = 50.0) -> list[Mode]:
    """Oscillatory and real poles below ``max_hz``, each labelled by where its energy sits.

    Arm modes are "arm 1" or "arm 2" (the bending mode), "(translation)" when both arms bend
    alike (q_left = q_right, excited by jolt) and "(rotation)" when opposite (excited by yaw).
    """
    values, vectors = np.linalg.eig(plant.A)
    p = plant.parameters
    M = np.diag(mass_matrix(p))
    compliance = p["V_hose"] / p["beta_oil"]  # per-chamber oil compliance: energy scale of pressures
    out = []
    for lam, vec in zip(values, vectors.T):
        if lam.imag < 0 or abs(lam) < 1e-9 or abs(lam) / (2 * np.pi) > max_hz:
            continue
        kinetic = np.abs(vec[_RATE:_RATE + N]) ** 2 * M
        energy = {"mechanical": kinetic.sum(), "hydraulic": compliance * np.sum(np.abs(vec[_P:_P + 4]) ** 2),
                  "valve": compliance * np.sum(np.abs(vec[_VALVE:_Z:2]) ** 2)}
        kind = max(energy, key=energy.get)
        if kind == "mechanical":
            share = {"translation": kinetic[0], "rotation": kinetic[1], "arm 1": kinetic[2] + kinetic[4],
                     "arm 2": kinetic[3] + kinetic[5]}
            kind = max(share, key=share.get)
            if kind.startswith("arm"):
                left, right = (2, 4) if kind == "arm 1" else (3, 5)
                together = abs(vec[_RATE + left] - vec[_RATE + right]) < abs(vec[_RATE + left] + vec[_RATE + right])
                kind += " (translation)" if together else " (rotation)"
        out.append(Mode(abs(lam) / (2 * np.pi), -lam.real / abs(lam), kind))
    return sorted(out, key=lambda m: m.frequency_hz)


def position_loop_damping(parameters: Mapping[str, Any] | None = None, max_hz: float = 20.0) -> float:
    """Smallest damping ratio of the translation and rotation modes below ``max_hz``, over the push
    and pull branches, with the contacts sliding (stuck, they hide the position loops; the arm
    modes keep their own structural damping).

    The rule behind the default ``Kp``: the largest gain (in steps of 1e7 Pa/m) that keeps this
    at 0.05 or more.
    """
    worst = np.inf
    for branch in ("push", "pull"):
        for mode in modes(linearize(parameters, branch, friction="sliding"), max_hz):
            if mode.kind in ("translation", "rotation"):
                worst = min(worst, mode.damping)
    return float(worst)
