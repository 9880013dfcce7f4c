"""Mixed-sensitivity H-infinity design of one SISO channel (Anthonis & Ramon 2003, section 4).

Loop convention (the paper's, used everywhere in the controller package unless a name says
otherwise)::

    y = a_d + P u          measured acceleration [m/s^2], a_d the disturbance
    u = -k y               cylinder set-point [m]; k is the controller returned to callers
    S = 1 / (1 + k P)      a_d -> y
    T = k P / (1 + k P)    (T = 1 - S)

The objective is ``|| [W S ; beta T] ||_inf``. SLICOT's sb10ad (reached through slycot) uses the
lower LFT ``u = K_sb y`` instead, so ``k = -K_sb``; the conversion is done in one place
(:func:`mixed_sensitivity`).

Numerical traps handled here (DESIGN.md section 6):

* The accelerometer plant has a double zero at s = 0 (``P = s^2 Pt``). sb10ad needs P12 free of
  zeros on the imaginary axis, so the T weight is taken as ``beta (s + a)^m / s^m`` (m the number
  of zeros of P at the origin) and realised *together with the plant*
  (:func:`generalized_plant`): the output ``z2 = beta (s + a)^m Pt u`` shares the plant's states,
  and ``(s + a)^m Pt`` has no zero at 0. Above ``a`` (a decade below the band by default) the
  extra factor ``|1 + a/(j w)|^m`` is within 1-2 % of one; below ``a`` it only asks for the
  roll-off ``|T| ~ w^2`` that ``P(0) = 0`` forces anyway. Nothing is perturbed, so the
  controller is exact for the exact plant.
* D12 must have full column rank. For a biproper P it has; for a strictly proper P a small
  weight on ``k S`` (control effort) is added and reported.
* The gamma of sb10ad is verified (:func:`sprayboom.controller.lft.hinf_lft`). The returned controller
  sits 1 % above the verified optimum by default (the optimal central controller has a pole
  that runs off to infinity).

Units: frequencies in Hz are called ``f_*``/``*_hz``; angular frequencies [rad/s] are ``w``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import control as ct
import numpy as np

from sprayboom.common.errors import SynthesisError
from sprayboom.controller.lft import SynthesisAttempt, hinf_lft
from sprayboom.controller.linear_systems import (PlantStructureError, balance, companion_simo, freq, frequency_grid,
                                                 origin_zero_count, pole_scale, refined_peak, siso_polys)
from sprayboom.controller.loop import Margins, loop_margins, verify


@dataclass(frozen=True, eq=False)
class ChannelSynthesis:
    """One mixed-sensitivity synthesis of one channel (translation or rotation) at one beta.

    Sign convention: ``K`` is the controller ``k`` of the paper, ``u = -k y`` (negative
    feedback); ``S = 1/(1 + k P)``, ``T = k P/(1 + k P)``.

    Attributes
    ----------
    K : control.StateSpace
        Controller [m per m/s^2], ``u = -K y``.
    P : control.TransferFunction
        Plant the design was made for (exact, zeros at 0 included).
    W : control.TransferFunction
        Sensitivity weight.
    beta : float
        Scalar T weight.
    t_corner : float
        ``a`` [rad/s] of the design T weight ``beta ((s + a)/s)^m``.
    origin_zeros : int
        m, the number of zeros of P at s = 0 absorbed into the T weight.
    ks_weight : float
        Constant weight on ``K S`` added for D12 rank (0 if none was needed).
    gamma : float
        Level the controller was synthesised at.
    gamma_opt : float
        Verified optimal level (lowest level whose controller passed the check).
    gamma_sb10ad : float
        sb10ad's own estimate of the optimum (not trusted; see :func:`sprayboom.controller.lft.hinf_lft`).
    gamma_verified : float
        ``|| [W S ; beta ((s+a)/s)^m T (; ks K S)] ||_inf`` measured with the exact P on a
        refined grid: the true closed-loop value of the synthesised objective.
    paper_norm : float
        ``|| [W S ; beta T] ||_inf`` (the paper's objective, <= gamma_verified).
    order : int
        Number of controller states.
    closed_loop_poles : np.ndarray
        Poles of the loop with the exact P [rad/s].
    stable : bool
        Loop with the exact P stable.
    margins : Margins
        Gain, gain-reduction, phase and modulus margins of ``L = K P``.
    frequency_scale : float
        Angular frequency [rad/s] the synthesis was normalised with.
    attempts : tuple[SynthesisAttempt, ...]
        sb10ad calls made.
    """

    K: ct.StateSpace
    P: ct.TransferFunction
    W: ct.TransferFunction
    beta: float
    t_corner: float
    origin_zeros: int
    ks_weight: float
    gamma: float
    gamma_opt: float
    gamma_sb10ad: float
    gamma_verified: float
    paper_norm: float
    order: int
    closed_loop_poles: np.ndarray
    stable: bool
    frequency_scale: float
    attempts: tuple[SynthesisAttempt, ...] = field(default=())

    @cached_property
    def margins(self) -> Margins:
        """Margins of ``L = K P`` (computed on first use: the beta iteration discards most designs)."""
        return loop_margins(self.K, self.P)

    def loop(self, f_hz: np.ndarray) -> np.ndarray:
        """Loop gain ``L = k P`` at the frequencies ``f_hz`` [Hz]."""
        w = 2 * np.pi * np.asarray(f_hz, dtype=float)
        return freq(self.K, w) * freq(self.P, w)

    def S(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex sensitivity ``1/(1 + kP)`` at ``f_hz`` [Hz]."""
        return 1.0 / (1.0 + self.loop(f_hz))

    def T(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex complementary sensitivity ``kP/(1 + kP)`` at ``f_hz`` [Hz]."""
        L = self.loop(f_hz)
        return L / (1.0 + L)

    def evaluate(self, f_hz: np.ndarray) -> dict[str, np.ndarray]:
        """Magnitudes on a grid: keys ``f_hz``, ``S``, ``T``, ``WS``, ``betaT``, ``target_S``
        (= 1/|W|) [-]."""
        f = np.asarray(f_hz, dtype=float)
        S, T = self.S(f), self.T(f)
        Wf = freq(self.W, 2 * np.pi * f)
        return {"f_hz": f, "S": np.abs(S), "T": np.abs(T), "WS": np.abs(Wf * S),
                "betaT": self.beta * np.abs(T), "target_S": 1.0 / np.abs(Wf)}


def _default_t_corner(W: ct.LTI, w_scale: float) -> float:
    """A decade below the lowest frequency where |W| reaches one (the lower band edge)."""
    w = np.logspace(np.log10(w_scale) - 4, np.log10(w_scale) + 4, 4001)
    mag = np.abs(freq(W, w))
    above = np.nonzero(mag >= 1.0)[0]
    w_edge = w[above[0]] if above.size else w_scale
    return 0.1 * float(w_edge)


def mixed_sensitivity(P: ct.LTI, W: ct.LTI, beta: float, *, t_corner: float | None = None,
                      origin_zeros: int | None = None, ks_weight: float | None = None,
                      ks_rel: float = 1e-2, d12_rtol: float = 1e-6, backoff: float = 0.01,
                      gamma_max: float | None = None, gtol: float | None = None,
                      rtol: float = 1e-3) -> ChannelSynthesis:
    """Minimise ``|| [W S ; beta T] ||_inf`` for one channel (paper eq. 10).

    The generalised plant is :func:`generalized_plant`'s (the module docstring says why it is
    built so); the synthesis is :func:`sprayboom.controller.lft.hinf_lft`'s, verified; the controller is
    checked again on the exact plant.

    Parameters
    ----------
    P : control LTI
        Plant [m/s^2 per m] with ``m >= 0`` zeros at s = 0; proper.
    W : control LTI
        Sensitivity weight (e.g. :func:`sprayboom.controller.weights.sensitivity_weight`); stable, biproper or proper.
    beta : float
        Scalar T weight, > 0.
    t_corner : float, optional
        ``a`` [rad/s]; default a decade below the lowest frequency where ``|W| = 1``.
    origin_zeros : int, optional
        m; detected from the numerator if None.
    ks_weight : float, optional
        Constant weight on ``K S``; default: none if D12 has full rank, else
        ``ks_rel * max_w |P(jw)|`` (a weight on the size of u relative to the plant's gain).
    ks_rel : float
        See ``ks_weight``.
    d12_rtol : float
        D12 counts as rank deficient when its norm is below ``d12_rtol`` times the peak of
        ``|[W P; beta (s+a)^m Pt]|`` on the grid.
    backoff : float
        Passed to :func:`sprayboom.controller.lft.hinf_lft`: the controller is computed at ``(1 + backoff)`` times the
        verified optimum (default 1 %), so that it has no pole running off to infinity.
    gamma_max : float, optional
        Start of sb10ad's bisection; default ``1.5 ||W||_inf`` for a stable P (k = 0 achieves
        ``||W||_inf``), else ``1e3 max(1, ||W||_inf, beta)``.
    gtol : float, optional
        sb10ad's absolute gamma tolerance; default ``1e-4`` times the pointwise lower bound
        ``max_w |W| beta / sqrt(|W|^2 + beta^2)`` (a relative resolution of 1e-4).
    rtol : float
        Relative tolerance of all gamma/norm checks.

    Returns
    -------
    ChannelSynthesis

    Raises
    ------
    PlantStructureError
        P or W improper, non-SISO, discrete, or with poles on the imaginary axis.
    SynthesisError
        No verified stabilising controller.
    """
    if not (beta > 0.0 and np.isfinite(beta)):
        raise SynthesisError(f"beta must be a finite number > 0, got {beta!r}")
    num, den = siso_polys(P)
    wnum, wden = siso_polys(W)
    _check_structure(den, wden)
    ws = pole_scale(wden) if wden.size > 1 else pole_scale(den)
    if origin_zeros is None:
        origin_zeros = origin_zero_count(num, ws)
    m = int(origin_zeros)
    if m:
        num = num.copy()
        num[num.size - m:] = 0.0  # exact zeros at s = 0 (they were numerically negligible)
    if t_corner is None:
        t_corner = _default_t_corner(W, ws) if m else 0.0
    if m and not t_corner > 0:
        raise ValueError(f"t_corner must be > 0 for a plant with zeros at 0, got {t_corner!r}")
    gp = generalized_plant(num, den, wnum, wden, beta, ws, m, t_corner, ks_weight, ks_rel, d12_rtol)

    # Bounds that make sb10ad's bisection short. Lower: S + T = 1 pointwise, so
    # |W S|^2 + |beta T|^2 >= |W|^2 beta^2 / (|W|^2 + beta^2) (the extra T-weight factor and
    # the KS row only add). Upper: for a stable P, k = 0 (S = 1, T = 0) achieves ||W||_inf.
    lower = float(np.max(gp.w_magnitude * beta / np.sqrt(gp.w_magnitude**2 + beta**2)))
    plant_stable = den.size == 1 or bool(np.all(np.roots(den).real < 0))
    if gamma_max is None:
        gamma_max = (1.5 * float(np.max(gp.w_magnitude)) if plant_stable
                     else 1e3 * max(1.0, float(np.max(gp.w_magnitude)), beta))
    sol = hinf_lft(gp.G, 1, 1, gamma_max=gamma_max, backoff=backoff, rtol=rtol,
                   gtol=1e-4 * lower if gtol is None else gtol)

    # --- back to physical time, paper sign convention: k = -K_sb ----------------------------
    Ks = sol.K
    K = ct.ss(np.asarray(Ks.A) * ws, np.asarray(Ks.B) * ws, -np.asarray(Ks.C), -np.asarray(Ks.D))
    Ptf = ct.tf(num, den)
    ver = verify(Ptf, K, W, beta, t_corner=t_corner, origin_zeros=m)
    gamma_verified = _exact_objective(K, Ptf, W, beta, t_corner, m, gp.ks_weight)
    if not ver.stable:
        raise SynthesisError(f"controller from sb10ad (gamma {sol.gamma:.6g}) does not stabilise "
                             f"the exact plant: {ver.reason}")
    if gamma_verified > sol.gamma * (1.0 + max(rtol, 1e-3)) + 1e-12:
        raise SynthesisError(f"exact-plant objective {gamma_verified:.6g} exceeds gamma "
                             f"{sol.gamma:.6g}")
    return ChannelSynthesis(K=K, P=Ptf, W=ct.tf(W), beta=float(beta), t_corner=float(t_corner),
                            origin_zeros=m, ks_weight=float(gp.ks_weight), gamma=sol.gamma,
                            gamma_opt=sol.gamma_opt, gamma_sb10ad=sol.gamma_sb10ad,
                            gamma_verified=float(gamma_verified), paper_norm=ver.norm,
                            order=K.nstates, closed_loop_poles=ver.closed_loop_poles,
                            stable=ver.stable, frequency_scale=ws, attempts=sol.attempts)


def _check_structure(den: np.ndarray, wden: np.ndarray) -> None:
    """P and W without poles on the imaginary axis (sb10ad needs none), W stable."""
    for name, d in (("P", den), ("W", wden)):
        r = np.roots(d) if d.size > 1 else np.zeros(0)
        scale = max(1.0, float(np.max(np.abs(r)))) if r.size else 1.0
        if r.size and np.min(np.abs(r.real)) < 1e-9 * scale:
            raise PlantStructureError(f"{name} has a pole on the imaginary axis "
                                      f"({r[np.argmin(np.abs(r.real))]:.4g}); sb10ad needs none")
    if wden.size > 1 and np.any(np.roots(wden).real >= 0):
        raise PlantStructureError("W must be stable")


@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    """The generalised plant of :func:`generalized_plant`, in the scaled time ``s~ = s / ws``.

    ``G`` has inputs ``[a_d; u]`` and outputs ``[z1; z2 (; z3); y]``; ``ks_weight`` is the weight
    on ``K S`` actually used (0 if D12 had full rank); ``w_magnitude`` is ``|W|`` on the scaled
    check grid (for the bounds of the gamma search)."""

    G: ct.StateSpace
    ks_weight: float
    w_magnitude: np.ndarray


def generalized_plant(num: np.ndarray, den: np.ndarray, wnum: np.ndarray, wden: np.ndarray, beta: float, ws: float,
                      m: int, t_corner: float, ks_weight: float | None, ks_rel: float,
                      d12_rtol: float) -> GeneralizedPlant:
    """The generalised plant of the mixed-sensitivity problem (see :func:`mixed_sensitivity`)::

        y  = a_d + P u
        z1 = W y                                   (= W S a_d)
        z2 = beta (s + a)^m Pt u,  P = s^m Pt      (= -beta ((s+a)/s)^m T a_d)
        z3 = ks_weight u                           (only if D12 would be rank deficient)

    realised with one set of plant states (the single-input system ``[P; (s+a)^m Pt]`` in
    controllable canonical form, after normalising frequency by ``ws`` and balancing), then
    the W states.

    Parameters
    ----------
    num, den : P's numerator (with its m zeros at 0 exact) and monic denominator
    wnum, wden : W's numerator and denominator
    beta : the scalar T weight
    ws : frequency scale [rad/s]
    m, t_corner : zeros of P at 0 and the corner ``a`` [rad/s] of the T weight
    ks_weight, ks_rel, d12_rtol : see :func:`mixed_sensitivity`
    """
    def scale_poly(p: np.ndarray) -> np.ndarray:  # s = ws s~: the coefficient of s^k gets ws^k
        deg = p.size - 1
        return p * ws ** np.arange(deg, -1, -1)

    num_t = num[: num.size - m] if m else num
    den_s = scale_poly(den)
    lead = den_s[0]
    den_s = den_s / lead
    num_s = scale_poly(num) / lead
    a_s = t_corner / ws if m else 0.0
    # (s + a)^m Pt  in scaled variables: (ws (s~ + a~))^m Pt(ws s~) = ws^m (s~ + a~)^m Pt(ws s~)
    num_t_s = scale_poly(num_t) / lead * ws ** m if m else num_s
    poly_a = np.array([1.0])
    for _ in range(m):
        poly_a = np.convolve(poly_a, [1.0, a_s])
    num_T_s = np.convolve(poly_a, num_t_s) if m else num_s
    Ap, Bp, Cp2, Dp2 = companion_simo(den_s, [num_s, num_T_s])
    Ap, Bp, Cp2 = balance(Ap, Bp, Cp2)
    Cp, Dp = Cp2[:1], Dp2[:1]      # y-part:  P
    Ct, Dt = Cp2[1:], Dp2[1:]      # z2-part: (s + a)^m Pt

    wlead = scale_poly(wden)[0]
    Wn = ct.ss(ct.tf(scale_poly(wnum) / wlead, scale_poly(wden) / wlead))
    Aw, Bw, Cw = balance(np.asarray(Wn.A), np.asarray(Wn.B), np.asarray(Wn.C))
    Dw = np.asarray(Wn.D)

    # --- D12 rank: [Dw Dp; beta Dt] ---------------------------------------------------------
    w_check = np.logspace(-3, 3, 601)  # scaled frequencies
    P12 = np.sqrt(np.abs(freq(Wn, w_check) * np.polyval(num_s, 1j * w_check)
                         / np.polyval(den_s, 1j * w_check)) ** 2
                  + np.abs(beta * np.polyval(num_T_s, 1j * w_check)
                           / np.polyval(den_s, 1j * w_check)) ** 2)
    D12 = np.array([Dw[0, 0] * Dp[0, 0], beta * Dt[0, 0]])
    if ks_weight is None:
        if np.linalg.norm(D12) < d12_rtol * float(np.max(P12)):
            Pmax = float(np.max(np.abs(np.polyval(num_s, 1j * w_check)
                                       / np.polyval(den_s, 1j * w_check))))
            ks_weight = ks_rel * Pmax
        else:
            ks_weight = 0.0
    if ks_weight < 0:
        raise ValueError(f"ks_weight must be >= 0, got {ks_weight!r}")

    npl, nw = Ap.shape[0], Aw.shape[0]
    A = np.block([[Ap, np.zeros((npl, nw))], [Bw @ Cp, Aw]])
    B = np.block([[np.zeros((npl, 1)), Bp], [Bw, Bw @ Dp]])
    Crows = [np.hstack([Dw @ Cp, Cw]), np.hstack([beta * Ct, np.zeros((1, nw))])]
    Drows = [np.hstack([Dw, Dw @ Dp]), np.hstack([np.zeros((1, 1)), beta * Dt])]
    if ks_weight > 0:
        Crows.append(np.zeros((1, npl + nw)))
        Drows.append(np.array([[0.0, ks_weight]]))
    Crows.append(np.hstack([Cp, np.zeros((1, nw))]))
    Drows.append(np.hstack([np.ones((1, 1)), Dp]))
    return GeneralizedPlant(ct.ss(A, B, np.vstack(Crows), np.vstack(Drows)), float(ks_weight),
                            np.abs(freq(Wn, w_check)))


def _exact_objective(K: ct.StateSpace, P: ct.TransferFunction, W: ct.LTI, beta: float, t_corner: float, m: int,
                     ks_weight: float) -> float:
    """``|| [W S ; beta ((s+a)/s)^m T (; ks K S)] ||_inf`` with the exact P on a refined grid:
    the true closed-loop value of the synthesised objective."""
    wgrid = frequency_grid(P, ct.tf(K), ct.tf(W), extra_w=[t_corner] if m else [], points=3000)

    def objective(ww: np.ndarray) -> np.ndarray:
        kf, pf = freq(K, ww), freq(P, ww)
        S = 1.0 / (1.0 + kf * pf)
        T = kf * pf * S
        wt = beta * (((1j * ww + t_corner) / (1j * ww)) ** m if m else 1.0)
        return np.sqrt(np.abs(freq(W, ww) * S) ** 2 + np.abs(wt * T) ** 2 + np.abs(ks_weight * kf * S) ** 2)

    return refined_peak(objective, wgrid)[0]
