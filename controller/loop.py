"""The SISO loop ``u = -k y`` checked with the exact plant: closed-loop poles and the weighted
norms (:func:`verify`), and the classical margins of ``L = k P`` (:func:`loop_margins`)."""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from sprayboom.common.errors import SynthesisError
from sprayboom.controller.linear_systems import (all_stable, freq, frequency_grid, origin_zero_count, pole_scale, refined_peak,
                                                 siso_polys)


@dataclass(frozen=True, eq=False)
class Verification:
    """Result of :func:`verify` (paper convention u = -k y).

    Attributes
    ----------
    stable : bool
        All closed-loop poles of the loop (exact P, k) in the open left half plane and the loop
        well posed (1 + k(inf) P(inf) != 0).
    closed_loop_poles : np.ndarray
        Poles of the loop [rad/s] (states of P and k).
    max_real_pole : float
        Right-most pole's real part [rad/s].
    norm : float
        ``|| [W S ; beta T] ||_inf`` on the refined grid (the paper's objective).
    weighted_norm : float
        Same with the design T weight ``beta ((s + a)/s)^m`` (what gamma bounds); equals ``norm``
        when ``t_corner == 0``.
    peak_hz : float
        Frequency of the ``weighted_norm`` peak [Hz].
    S_max, T_max : float
        ``||S||_inf`` and ``||T||_inf`` on the grid.
    gamma : float | None
        Level the result was compared with.
    ok : bool
        ``stable`` and (gamma is None or ``weighted_norm <= gamma (1 + rtol)``).
    reason : str
        Why not ok ("ok" otherwise).
    """

    stable: bool
    closed_loop_poles: np.ndarray
    max_real_pole: float
    norm: float
    weighted_norm: float
    peak_hz: float
    S_max: float
    T_max: float
    gamma: float | None
    ok: bool
    reason: str


def _loop_poles(P: ct.LTI, k: ct.LTI) -> tuple[np.ndarray, bool]:
    """Poles of the negative-feedback loop u = -k y, y = P u; (poles, well_posed)."""
    Ps = ct.ss(P)
    ks = ct.ss(k)
    dp, dk = float(Ps.D[0, 0]), float(ks.D[0, 0])
    e = 1.0 + dk * dp
    if abs(e) < 1e-12 * max(1.0, abs(dk * dp)):
        return np.array([np.inf]), False
    # y = Cp x + Dp u,  u = -(Ck xi + Dk y)  =>  u = -(Ck xi + Dk Cp x) / e
    Fx = -dk * Ps.C / e  # u = Fx x + Fxi xi
    Fxi = -ks.C / e
    y_x = Ps.C + dp * Fx
    y_xi = dp * Fxi
    A = np.block([[Ps.A + Ps.B @ Fx, Ps.B @ Fxi],
                  [ks.B @ y_x, ks.A + ks.B @ y_xi]])
    return (np.linalg.eigvals(A) if A.size else np.zeros(0)), True


def verify(P: ct.LTI, k: ct.LTI, W: ct.LTI, beta: float, *, gamma: float | None = None,
           t_corner: float = 0.0, origin_zeros: int | None = None, rtol: float = 0.02,
           w: np.ndarray | None = None, raise_on_failure: bool = False) -> Verification:
    """Check a SISO loop ``u = -k y`` with the EXACT plant P (its zeros at s = 0 included).

    Parameters
    ----------
    P : control LTI
        Plant [m/s^2 per m], SISO continuous-time.
    k : control LTI
        Controller [m per m/s^2] in the paper's convention u = -k y.
    W : control LTI
        Sensitivity weight.
    beta : float
        Scalar T weight.
    gamma : float, optional
        If given, the check also requires ``weighted_norm <= gamma (1 + rtol)``.
    t_corner : float
        ``a`` [rad/s] of the design T weight ``beta ((s + a)/s)^m``; 0 for the plain ``beta``.
    origin_zeros : int, optional
        m above; detected from P if None.
    rtol : float
        Relative tolerance on the comparison with gamma.
    w : np.ndarray, optional
        Angular frequencies [rad/s]; default: a grid from the poles/zeros of P, k, W.
    raise_on_failure : bool
        Raise :class:`SynthesisError` instead of returning a result with ``ok=False``.
    """
    num, den = siso_polys(P)
    if origin_zeros is None:
        origin_zeros = origin_zero_count(num, pole_scale(den)) if t_corner > 0 else 0
    poles, well_posed = _loop_poles(P, k)
    max_re = float(np.max(poles.real)) if poles.size else -np.inf
    stable = bool(well_posed and all_stable(poles, 1e-9))
    if w is None:
        extra = [t_corner] if t_corner > 0 else []
        w = frequency_grid(ct.tf(P), ct.tf(k), ct.tf(W), extra_w=extra, points=3000)

    def objective(ww: np.ndarray, weighted: bool) -> np.ndarray:
        L = freq(k, ww) * freq(P, ww)
        S = 1.0 / (1.0 + L)
        T = L / (1.0 + L)
        wt = beta * np.ones_like(ww, dtype=complex)
        if weighted and t_corner > 0 and origin_zeros:
            wt = wt * ((1j * ww + t_corner) / (1j * ww)) ** origin_zeros
        return np.sqrt(np.abs(freq(W, ww) * S) ** 2 + np.abs(wt * T) ** 2)

    norm, _ = refined_peak(lambda ww: objective(ww, False), w)
    wnorm, wpeak = refined_peak(lambda ww: objective(ww, True), w)
    L = freq(k, w) * freq(P, w)
    S_max = float(np.max(np.abs(1.0 / (1.0 + L))))
    T_max = float(np.max(np.abs(L / (1.0 + L))))
    reasons = []
    if not well_posed:
        reasons.append("loop not well posed (1 + k(inf) P(inf) = 0)")
    elif not stable:
        reasons.append(f"closed loop unstable (max Re pole {max_re:.4g} rad/s)")
    if gamma is not None and not wnorm <= gamma * (1.0 + rtol):
        reasons.append(f"weighted norm {wnorm:.6g} exceeds gamma {gamma:.6g} (rtol {rtol})")
    ok = not reasons
    res = Verification(stable=stable, closed_loop_poles=poles, max_real_pole=max_re, norm=norm,
                       weighted_norm=wnorm, peak_hz=wpeak / (2 * np.pi), S_max=S_max,
                       T_max=T_max, gamma=gamma, ok=ok, reason="; ".join(reasons) or "ok")
    if raise_on_failure and not ok:
        raise SynthesisError("verification failed: " + res.reason)
    return res


@dataclass(frozen=True)
class Margins:
    """Classical margins of a loop L = k P in the convention u = -k y.

    Attributes
    ----------
    gain_margin : float
        Smallest factor > 1 by which the loop gain can grow before the Nyquist curve passes
        through -1 (min of 1/|L| over crossings of the negative real axis with |L| < 1;
        inf if there is none) [-].
    gain_reduction_margin : float
        Smallest factor > 1 by which the loop gain can shrink before that happens (min of |L|
        over negative-real-axis crossings with |L| > 1; inf if none) [-].
    phase_margin : float
        Smallest phase change, either sign, that brings L to -1 at a gain crossover
        (``180 - |angle L|``, angle in (-180, 180]) [deg]; inf if |L| never crosses one.
    modulus_margin : float
        ``min |1 + L| = 1 / ||S||_inf`` [-].
    crossover_hz : tuple[float, ...]
        Gain crossover frequencies [Hz].
    """

    gain_margin: float
    gain_reduction_margin: float
    phase_margin: float
    modulus_margin: float
    crossover_hz: tuple[float, ...]


def loop_margins(k: ct.LTI, P: ct.LTI, w: np.ndarray | None = None) -> Margins:
    """Margins of ``L = k P`` (u = -k y) from a dense grid [rad/s] with linear refinement.

    python-control's ``stability_margins`` reports a negative phase margin when L crosses the
    unit circle with a positive phase (e.g. at +90 deg, which is 90 deg away from -1), which is
    common for these band-stop loops; this function measures the distance either way.
    """
    if w is None:
        w = frequency_grid(ct.tf(P), ct.tf(k), points=20000, decades=2.0)
    L = freq(k, w) * freq(P, w)
    mag = np.abs(L)
    gm, grm = np.inf, np.inf
    im = L.imag
    for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        t = im[i] / (im[i] - im[i + 1])  # linear interpolation of the zero of Im L
        re = L[i].real + t * (L[i + 1].real - L[i].real)
        if re < 0:
            r = -re
            if r < 1:
                gm = min(gm, 1.0 / r)
            elif r > 1:
                grm = min(grm, r)
    pm = np.inf
    cross = []
    lm = np.log(mag)
    for i in np.nonzero(np.sign(lm[:-1]) * np.sign(lm[1:]) < 0)[0]:
        t = lm[i] / (lm[i] - lm[i + 1])
        ph = np.angle(L[i] + t * (L[i + 1] - L[i]), deg=True)
        pm = min(pm, 180.0 - abs(ph))
        cross.append(float(np.exp(np.log(w[i]) + t * np.log(w[i + 1] / w[i])) / (2 * np.pi)))
    return Margins(gain_margin=float(gm), gain_reduction_margin=float(grm),
                   phase_margin=float(pm), modulus_margin=float(np.min(np.abs(1.0 + L))),
                   crossover_hz=tuple(cross))
