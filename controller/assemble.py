"""MIMO assembly and discretisation of the BoomController; what goes into its design file.

Paper eq. (1): ``G = U diag(sigma_t, sigma_r) V^T`` with::

    U   = [[1, -1], [1, 1]] / sqrt(2)      columns: translation, rotation (outputs a_left, a_right)
    V^T = [[1, 1], [-1, 1]] / sqrt(2)      rows:    translation, rotation (inputs u_left, u_right)

so the translation (common) mode is ``(u_left + u_right)/sqrt2`` and the rotation (differential)
mode ``(u_right - u_left)/sqrt2`` (right side forward = positive yaw, DESIGN.md section 4).

Sign conventions (stated once, used everywhere here):

* ``k_t``, ``k_r`` and the MIMO ``K = V diag(k_t, k_r) U^T`` are in the paper's convention
  ``u = -K y`` (:mod:`sprayboom.controller.mixed_sensitivity`).
* The FMU computes ``x[k+1] = A x[k] + B y[k]``, ``u[k] = C x[k] + D y[k]`` with
  ``y = [a_left, a_right]`` [m/s^2] and ``u = [u_left, u_right]`` [m]: its (A, B, C, D) realise
  ``-K`` discretised, i.e. the minus sign is folded into C and D.

Discretisation: Tustin (bilinear) ``s = c (z - 1)/(z + 1)`` with ``c = 2/Ts``, or with
pre-warping at ``f_p`` ``c = w_p / tan(w_p Ts / 2)`` so the discrete response equals the
continuous one exactly at ``f_p`` (use the band centre). Tustin maps the stable half plane onto
the unit disc, so a stable continuous controller stays stable, and keeps the order. A plant
model given in continuous time is discretised with a zero-order hold for the loop check
(exact at the sampling instants for a piecewise-constant set-point).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from typing import Any, Mapping

import control as ct
import numpy as np
import scipy.linalg
import scipy.signal

from sprayboom.common.errors import SynthesisError
from sprayboom.common.provenance import software_versions
from sprayboom.fmubuild.design_file import MAX_STATES, DesignFile, FrictionCompensation
from sprayboom.identification.decoupling import U_PAPER, VT_PAPER

__all__ = [
    "U",
    "V",
    "DiscreteController",
    "LoopCheck",
    "assemble_mimo",
    "plant_mimo",
    "tustin",
    "discretise_controller",
    "check_loop",
    "channel_provenance",
    "to_design_file",
]

U = U_PAPER
V = VT_PAPER.T  # V from the paper's V^T


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


def _ssm(sys: ct.LTI) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    s = ct.ss(sys)
    if s.ninputs != 1 or s.noutputs != 1:
        raise ValueError(f"expected a SISO system, got {s.noutputs}x{s.ninputs}")
    return (np.asarray(s.A, float).reshape(s.nstates, s.nstates),
            np.asarray(s.B, float).reshape(s.nstates, 1),
            np.asarray(s.C, float).reshape(1, s.nstates), np.asarray(s.D, float).reshape(1, 1))


def _diag_mimo(sys_t: ct.LTI, sys_r: ct.LTI, left: np.ndarray, right_t: np.ndarray
               ) -> ct.StateSpace:
    """``left @ diag(sys_t, sys_r) @ right_t`` realised with block-diagonal states."""
    At, Bt, Ct, Dt = _ssm(sys_t)
    Ar, Br, Cr, Dr = _ssm(sys_r)
    dt_t, dt_r = ct.ss(sys_t).dt, ct.ss(sys_r).dt
    if dt_t != dt_r:
        raise ValueError(f"channels have different time bases ({dt_t} vs {dt_r})")
    A = scipy.linalg.block_diag(At, Ar)
    B = scipy.linalg.block_diag(Bt, Br) @ right_t
    C = left @ scipy.linalg.block_diag(Ct, Cr)
    D = left @ np.diag([Dt[0, 0], Dr[0, 0]]) @ right_t
    return ct.ss(A, B, C, D, dt_t)


def assemble_mimo(k_t: ct.LTI, k_r: ct.LTI) -> ct.StateSpace:
    """MIMO controller ``K = V diag(k_t, k_r) U^T`` (paper convention ``u = -K y``).

    Inputs ``[a_left, a_right]`` [m/s^2], outputs ``[u_left, u_right]`` [m]; states: those of
    ``k_t`` then those of ``k_r``.
    """
    return _diag_mimo(k_t, k_r, V, U.T)


def plant_mimo(P_t: ct.LTI, P_r: ct.LTI) -> ct.StateSpace:
    """2x2 plant ``G = U diag(P_t, P_r) V^T``: inputs ``[u_left, u_right]``, outputs
    ``[a_left, a_right]``."""
    return _diag_mimo(P_t, P_r, U, V.T)


def tustin(sys: ct.LTI, Ts: float, prewarp_hz: float | None = None) -> ct.StateSpace:
    """Bilinear transform ``s = c (z-1)/(z+1)`` of a continuous system (see module docstring),
    by python-control's ``sample_system`` (method "bilinear"), whose balanced form
    ``Ad = M (I + h/2 A)``, ``Bd = M B h``, ``Cd = C M``, ``Dd = D + h/2 C M B``,
    ``M = (I - h/2 A)^-1``, ``h = 2/c`` has exactly the transfer function ``H(c (z-1)/(z+1))``.

    Parameters
    ----------
    sys : control LTI, continuous time
    Ts : float
        Sampling period [s], > 0.
    prewarp_hz : float, optional
        Frequency [Hz] of exact match, below the Nyquist frequency ``1/(2 Ts)``.
    """
    if not (Ts > 0 and math.isfinite(Ts)):
        raise ValueError(f"Ts must be a finite number > 0, got {Ts!r}")
    s = ct.ss(sys)
    if not s.isctime(strict=True):
        raise ValueError("tustin() needs a continuous-time system")
    wp = None
    if prewarp_hz is not None:
        wp = 2 * math.pi * prewarp_hz
        if not 0 < wp * Ts / 2 < math.pi / 2:
            raise ValueError(f"prewarp_hz must lie in (0, {0.5 / Ts}) Hz, got {prewarp_hz!r}")
    if s.nstates == 0:
        return ct.ss(np.zeros((0, 0)), np.zeros((0, s.ninputs)), np.zeros((s.noutputs, 0)), np.asarray(s.D, float),
                     Ts)
    return ct.sample_system(s, Ts, method="bilinear", prewarp_frequency=wp)


@dataclass(frozen=True, eq=False)
class DiscreteController:
    """The controller as the FMU runs it: ``x+ = A x + B y``, ``u = C x + D y``.

    Attributes
    ----------
    A, B, C, D : np.ndarray
        (n x n), (n x 2), (2 x n), (2 x 2); realise ``-K`` discretised (minus sign folded in).
    Ts : float
        Sampling period [s].
    method : str
        "tustin" or "tustin-prewarp".
    prewarp_hz : float | None
        Pre-warping frequency [Hz].
    K_continuous : control.StateSpace
        The continuous MIMO ``K`` in the paper convention ``u = -K y``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ts: float
    method: str
    prewarp_hz: float | None
    K_continuous: ct.StateSpace

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    def as_statespace(self) -> ct.StateSpace:
        """Discrete system y -> u in the FMU convention (u = C x + D y)."""
        return ct.ss(self.A, self.B, self.C, self.D, self.Ts)


def discretise_controller(k_t: ct.LTI, k_r: ct.LTI, Ts: float,
                          prewarp_hz: float | None = None) -> DiscreteController:
    """Assemble ``K = V diag(k_t, k_r) U^T``, fold in the minus sign, discretise by Tustin.

    Parameters
    ----------
    k_t, k_r : control LTI
        Continuous channel controllers in the convention ``u = -k y``.
    Ts : float
        Sampling period [s].
    prewarp_hz : float, optional
        Tustin pre-warping frequency [Hz].
    """
    K = assemble_mimo(k_t, k_r)
    if K.nstates > MAX_STATES:
        raise SynthesisError(f"controller order {K.nstates} exceeds the FMU's {MAX_STATES} states")
    Kd = tustin(-K, Ts, prewarp_hz)
    n = Kd.nstates
    return DiscreteController(A=np.asarray(Kd.A, float).reshape(n, n),
                              B=np.asarray(Kd.B, float).reshape(n, 2),
                              C=np.asarray(Kd.C, float).reshape(2, n),
                              D=np.asarray(Kd.D, float).reshape(2, 2), Ts=float(Ts),
                              method="tustin" if prewarp_hz is None else "tustin-prewarp",
                              prewarp_hz=prewarp_hz, K_continuous=K)


# --------------------------------------------------------------------------------------------
# Closed-loop check of the discrete controller on a 2x2 plant model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LoopCheck:
    """Eigenvalues of the sampled loop.

    ``stable``: spectral radius below ``1 - margin`` and the loop well posed
    (``I - D_plant D_ctrl`` invertible); ``eigenvalues`` of the closed-loop state matrix
    (plant, controller and delay states); ``spectral_radius`` their largest modulus.
    """

    stable: bool
    eigenvalues: np.ndarray
    spectral_radius: float
    well_posed: bool
    delay_steps: int


def check_loop(controller: DiscreteController | ct.StateSpace, plant: ct.LTI, *,
               Ts: float | None = None, delay_steps: int = 0, margin: float = 1e-9
               ) -> LoopCheck:
    """Stability of the sampled loop of the FMU-convention controller with a 2x2 plant.

    Parameters
    ----------
    controller : DiscreteController or discrete control.StateSpace
        ``u = C x + D y`` (FMU convention, minus sign already inside).
    plant : control LTI, 2x2
        ``[u_left, u_right] -> [a_left, a_right]``; continuous (discretised here by ZOH at the
        controller's Ts) or discrete with the same Ts.
    Ts : float, optional
        Needed only if ``controller`` is a StateSpace without a numeric dt.
    delay_steps : int
        Extra samples of delay between the controller output and the plant input (a
        co-simulation master that feeds u to the plant one step late has 1).
    margin : float
        Required distance of the spectral radius from one.
    """
    K = controller.as_statespace() if isinstance(controller, DiscreteController) else controller
    Ts_k = K.dt if isinstance(K.dt, (int, float)) and not isinstance(K.dt, bool) else Ts
    if Ts_k is None or not Ts_k > 0:
        raise ValueError("controller sampling period unknown (pass Ts)")
    Pl = ct.ss(plant)
    if (Pl.ninputs, Pl.noutputs) != (2, 2) or (K.ninputs, K.noutputs) != (2, 2):
        raise ValueError("plant and controller must both be 2x2")
    if Pl.isctime(strict=True):
        n = Pl.nstates
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(
            (np.asarray(Pl.A), np.asarray(Pl.B), np.asarray(Pl.C), np.asarray(Pl.D)), Ts_k,
            method="zoh")
        Pl = ct.ss(Ad, Bd, Cd, Dd, Ts_k) if n else ct.ss([], [], [], Dd, Ts_k)
    elif not np.isclose(float(Pl.dt), float(Ts_k)):
        raise ValueError(f"plant Ts {Pl.dt} differs from controller Ts {Ts_k}")
    if delay_steps < 0:
        raise ValueError(f"delay_steps must be >= 0, got {delay_steps}")
    # delay line on u: z_{j+1} = z_j, applied input = last element
    if delay_steps:
        nd = 2 * delay_steps
        Ad_ = np.zeros((nd, nd))
        Ad_[2:, :-2] = np.eye(nd - 2)
        Bd_ = np.zeros((nd, 2))
        Bd_[:2, :] = np.eye(2)
        Cd_ = np.zeros((2, nd))
        Cd_[:, -2:] = np.eye(2)
        Pl = ct.series(ct.ss(Ad_, Bd_, Cd_, np.zeros((2, 2)), Ts_k), Pl)
    Ap, Bp, Cp, Dp = (np.asarray(Pl.A, float), np.asarray(Pl.B, float),
                      np.asarray(Pl.C, float), np.asarray(Pl.D, float))
    Ak, Bk, Ck, Dk = (np.asarray(K.A, float), np.asarray(K.B, float), np.asarray(K.C, float),
                      np.asarray(K.D, float))
    np_, nk = Ap.shape[0], Ak.shape[0]
    Ap, Bp, Cp = Ap.reshape(np_, np_), Bp.reshape(np_, 2), Cp.reshape(2, np_)
    Ak, Bk, Ck = Ak.reshape(nk, nk), Bk.reshape(nk, 2), Ck.reshape(2, nk)
    # y = Cp xp + Dp u, u = Ck xk + Dk y  =>  (I - Dp Dk) y = Cp xp + Dp Ck xk
    E = np.eye(2) - Dp @ Dk
    if np.linalg.cond(E) > 1e12:
        return LoopCheck(False, np.array([np.inf]), np.inf, False, delay_steps)
    Ei = np.linalg.inv(E)
    Yx, Yk = Ei @ Cp, Ei @ Dp @ Ck          # y = Yx xp + Yk xk
    Ux, Uk = Dk @ Yx, Ck + Dk @ Yk          # u = Ux xp + Uk xk
    Acl = np.block([[Ap + Bp @ Ux, Bp @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    eig = np.linalg.eigvals(Acl) if Acl.size else np.zeros(0)
    rho = float(np.max(np.abs(eig))) if eig.size else 0.0
    return LoopCheck(bool(rho < 1.0 - margin), eig, rho, True, delay_steps)


# --------------------------------------------------------------------------------------------
# Design document
# --------------------------------------------------------------------------------------------


def _poly(sys: ct.LTI) -> dict[str, list[float]]:
    tf = ct.tf(sys)
    return {"num": [float(v) for v in np.atleast_1d(tf.num[0][0])],
            "den": [float(v) for v in np.atleast_1d(tf.den[0][0])]}


def channel_provenance(design: Any) -> dict[str, Any]:
    """JSON-ready summary of a :class:`sprayboom.controller.mixed_sensitivity.ChannelSynthesis`."""
    m = design.margins
    inf_to_none = (lambda v: None if not math.isfinite(v) else float(v))
    return {
        "beta": design.beta, "gamma": design.gamma, "gamma_opt": design.gamma_opt,
        "gamma_sb10ad": design.gamma_sb10ad, "gamma_verified": design.gamma_verified,
        "paper_norm": design.paper_norm, "W": _poly(design.W), "plant": _poly(design.P),
        "plant_order": int(len(np.atleast_1d(ct.tf(design.P).den[0][0])) - 1),
        "controller_order": design.order, "t_weight_corner_rad_s": design.t_corner,
        "origin_zeros": design.origin_zeros, "ks_weight": design.ks_weight,
        "controller_stable": bool(np.all(np.real(ct.poles(design.K)) < 0)),
        "gain_margin": inf_to_none(m.gain_margin),
        "gain_reduction_margin": inf_to_none(m.gain_reduction_margin),
        "phase_margin_deg": inf_to_none(m.phase_margin), "modulus_margin": m.modulus_margin,
        "convention": "u = -k y, S = 1/(1+kP), T = kP/(1+kP)",
    }


def to_design_file(controller: DiscreteController, provenance: Mapping[str, Any] | None = None,
                   compensation: FrictionCompensation | None = None) -> DesignFile:
    """The design file's content (:mod:`sprayboom.fmubuild.design_file`) for the BoomController FMU, with
    the friction compensation ``compensation`` (None: none).

    The provenance gets ``convention``, ``discretisation``, ``software`` and ``date`` unless
    ``provenance`` gives them.
    """
    prov: dict[str, Any] = {
        "convention": "x[k+1] = A x[k] + B y[k], u[k] = C x[k] + D y[k]; realises -K with "
                      "K = V diag(k_t, k_r) U^T in u = -K y",
        "discretisation": {"method": controller.method, "prewarp_hz": controller.prewarp_hz},
        "software": software_versions(),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    prov.update(dict(provenance or {}))
    return DesignFile(float(controller.Ts), np.asarray(controller.A, float), np.asarray(controller.B, float),
                            np.asarray(controller.C, float), np.asarray(controller.D, float), prov,
                      friction_compensation=compensation)
