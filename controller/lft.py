"""Verified H-infinity synthesis on a generalised plant with SLICOT's sb10ad (through slycot).

The gamma reported by sb10ad is not trusted (DESIGN.md section 6): every controller is checked
(closed-loop poles, the norm by slycot's ab13dd *and* by a fine frequency grid). If the check
fails the controller is re-synthesised sub-optimally (sb10ad ``job=4``) a few percent above
sb10ad's estimate, and, because that estimate was seen 3-5 times too low, the optimum is then
located by a bisection on log(gamma) with ``job=4`` and the check as the oracle.
:class:`~sprayboom.common.errors.SynthesisError` lists every attempt when nothing passes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control as ct
import numpy as np
import slycot

from sprayboom.common.errors import SynthesisError
from sprayboom.controller.linear_systems import all_stable, max_sv, refined_peak, ss_freqresp


@dataclass(frozen=True)
class SynthesisAttempt:
    """One call of sb10ad and what the check found.

    ``gamma`` is the level sb10ad returned (job=1: the bisection's estimate of the optimum;
    job=4: the level asked for). ``norm_ab13dd`` / ``norm_grid`` are the closed-loop norms
    measured afterwards, ``max_real_pole`` [rad/s] the right-most closed-loop pole.
    """

    job: int
    gamma_requested: float
    gamma: float
    norm_ab13dd: float
    norm_grid: float
    max_real_pole: float
    accepted: bool
    reason: str


@dataclass(frozen=True, eq=False)
class LftSolution:
    """A verified H-infinity controller for a generalised plant (slycot convention u = K y).

    Attributes
    ----------
    K : control.StateSpace
        Controller, lower LFT ``u = K y`` (positive feedback, SLICOT's convention).
    gamma : float
        Level the returned controller is verified to achieve: the level asked for (job=4),
        sb10ad's estimate (job=1), or the controller's measured norm when that exceeded the
        level asked for but the controller was otherwise sound (stable, norms agreeing).
    gamma_opt : float
        Lowest level that passed the closed-loop check (the verified optimum, to the
        bisection's resolution).
    gamma_sb10ad : float
        sb10ad's own (job=1) estimate of the optimum, kept to show how far off it can be.
    norm : float
        Verified closed-loop H-infinity norm (max of ab13dd and the refined grid).
    closed_loop : control.StateSpace
        Closed loop w -> z as returned by sb10ad.
    closed_loop_poles : np.ndarray
        Its poles [rad/s].
    attempts : tuple[SynthesisAttempt, ...]
        Every synthesis tried, in order.
    """

    K: ct.StateSpace
    gamma: float
    gamma_opt: float
    gamma_sb10ad: float
    norm: float
    closed_loop: ct.StateSpace
    closed_loop_poles: np.ndarray
    attempts: tuple[SynthesisAttempt, ...]


def _sb10ad(G: ct.StateSpace, nmeas: int, ncon: int, gamma: float, job: int, gtol: float):
    n, m, p = G.nstates, G.ninputs, G.noutputs
    return slycot.sb10ad(n, m, p, ncon, nmeas, gamma, G.A, G.B, G.C, G.D, job=job, gtol=gtol)


def _check_closed_loop(Ac, Bc, Cc, Dc, gamma: float, rtol: float,
                       stab_tol: float) -> tuple[float, float, float, bool, str]:
    """(norm_ab13dd, norm_grid, max_re, ok, reason) of a closed loop against a level gamma."""
    poles = np.linalg.eigvals(Ac) if Ac.size else np.zeros(0)
    max_re = float(np.max(poles.real)) if poles.size else -np.inf
    if not all_stable(poles, stab_tol):
        return np.nan, np.nan, max_re, False, f"closed loop unstable (max Re pole {max_re:.3g})"
    cl = ct.ss(Ac, Bc, Cc, Dc)
    try:
        n_ab = float(ct.norm(cl, "inf", tol=1e-8, print_warning=False))
    except Exception:  # noqa: BLE001 -- ab13dd can fail on bad data; the grid still decides
        n_ab = np.inf
    mags = np.abs(poles[np.abs(poles) > 1e-9]) if poles.size else np.ones(1)
    w = np.logspace(np.log10(mags.min()) - 3, np.log10(mags.max()) + 3, 1500)
    n_grid, _ = refined_peak(lambda ww: max_sv(ss_freqresp(Ac, Bc, Cc, Dc, ww)), w)
    if not np.isfinite(n_ab):
        return n_ab, n_grid, max_re, False, "ab13dd failed on the closed loop"
    if abs(n_ab - n_grid) > rtol * max(n_ab, n_grid):
        return n_ab, n_grid, max_re, False, (f"ab13dd {n_ab:.6g} and grid {n_grid:.6g} "
                                             f"disagree")
    norm = max(n_ab, n_grid)
    if norm > gamma * (1.0 + rtol):
        return n_ab, n_grid, max_re, False, (f"norm {norm:.6g} exceeds gamma {gamma:.6g}")
    return n_ab, n_grid, max_re, True, "ok"


def hinf_lft(G: ct.StateSpace, nmeas: int = 1, ncon: int = 1, *, gamma_max: float = 1e4,
             backoff: float = 0.0, retry_factors: Sequence[float] = (1.01, 1.02, 1.05, 1.1, 1.2),
             gamma_rtol: float = 1e-3, rtol: float = 1e-3, stab_tol: float = 1e-9,
             gtol: float = 0.0) -> LftSolution:
    """Verified H-infinity synthesis on a generalised plant with sb10ad.

    A level gamma counts as *achieved* only if the controller sb10ad returns for it gives a
    stable closed loop whose norm (ab13dd and a refined grid, agreeing within ``rtol``) does not
    exceed gamma by more than ``rtol``. By definition of the optimum this cannot happen below
    it, so the check turns sb10ad into a reliable oracle. SB10AD itself only tests closed-loop
    *stability* while it searches (see its source), and was seen to return levels 3-5 times
    below the achieved norm (DESIGN.md section 6).

    1. sb10ad ``job=1`` (bisection only) from ``gamma_max``. ``job=3`` is avoided: its scanning
       phase steps gamma down by an absolute 0.1 all the way to zero (very slow from a large
       gamma, meaningless for a small one). If its controller passes the check and
       ``backoff == 0`` it is returned as is.
    2. Otherwise the optimum is located with sb10ad ``job=4`` (no search) as the oracle: a
       bisection on log(gamma) between the highest level that failed (initially sb10ad's
       estimate) and the lowest level achieved, to a relative width ``gamma_rtol``. A stable
       controller whose trusted norm exceeds the level asked for still achieves its own norm,
       so it tightens the upper end. If no usable controller exists yet, ``job=4`` is tried at
       ``gamma_sb * f`` for f in ``retry_factors`` (a few percent above sb10ad's estimate),
       then at doubling levels up to ``gamma_max``.
    3. With ``backoff > 0`` the returned controller is computed at ``(1 + backoff)`` times the
       lowest achieved level (near the optimum the central controller has a pole that runs to
       infinity, seen at 3e8 rad/s, which no sampled implementation wants).

    Parameters
    ----------
    G : control.StateSpace
        Generalised plant with inputs ``[w; u]`` and outputs ``[z; y]`` (u the last ``ncon``
        inputs, y the last ``nmeas`` outputs).
    nmeas, ncon : int
        Numbers of measurements and control inputs.
    gamma_max : float
        Start of sb10ad's bisection and the largest level tried.
    backoff : float
        Relative margin above the optimum for the returned controller.
    retry_factors : sequence of float
        Levels relative to sb10ad's estimate tried first when its own controller fails.
    gamma_rtol : float
        Relative resolution of the verified optimum.
    rtol : float
        Relative tolerance of the norm checks.
    stab_tol : float
        Required damping ratio of every closed-loop pole (``Re p < -stab_tol |p|``).
    gtol : float
        sb10ad's gamma tolerance (<= 0: sqrt(eps)).

    Returns
    -------
    LftSolution

    Raises
    ------
    SynthesisError
        sb10ad failed everywhere or no level passed the check; the message lists every attempt.
    """
    attempts: list[SynthesisAttempt] = []

    def attempt(gamma_req: float, job: int) -> tuple[bool, _Candidate | None]:
        """(passed, candidate): candidate is any stable controller with a trusted norm."""
        try:
            out = _sb10ad(G, nmeas, ncon, gamma_req, job, gtol)
        except slycot.exceptions.SlycotError as exc:  # arithmetic or parameter errors
            attempts.append(SynthesisAttempt(job, gamma_req, np.nan, np.nan, np.nan, np.nan,
                                             False, "sb10ad: " + " ".join(str(exc).split())[:160]))
            return False, None
        gam, Ak, Bk, Ck, Dk, Ac, Bc, Cc, Dc, _rcond = out
        level = float(gam) if job != 4 else float(gamma_req)
        n_ab, n_grid, max_re, ok, why = _check_closed_loop(Ac, Bc, Cc, Dc, level, rtol,
                                                           stab_tol)
        attempts.append(SynthesisAttempt(job, gamma_req, level, n_ab, n_grid, max_re, ok, why))
        norm = max(n_ab, n_grid)
        trusted = (np.isfinite(norm) and max_re < 0
                   and abs(n_ab - n_grid) <= rtol * max(n_ab, n_grid))
        if not trusted:
            return False, None
        # a stable controller whose norm exceeds the level still achieves its own norm
        cand = _Candidate(ct.ss(Ak, Bk, Ck, Dk), level if ok else norm, norm,
                          ct.ss(Ac, Bc, Cc, Dc))
        return ok, cand

    passed, best = attempt(gamma_max, 1)
    gamma_sb = attempts[-1].gamma
    if not np.isfinite(gamma_sb):
        raise SynthesisError(_attempt_table("sb10ad found no admissible controller", attempts))
    if not passed or backoff > 0.0:
        lo = gamma_sb  # highest level known to fail (or sb10ad's estimate)
        if best is None:  # nothing usable yet: a few percent above, then doubling
            levels = [gamma_sb * f for f in retry_factors]
            g = levels[-1] if levels else gamma_sb
            while g * 2.0 < gamma_max:
                g *= 2.0
                levels.append(g)
            levels.append(gamma_max)
            for g in levels:
                passed, cand = attempt(g, 4)
                if cand is not None:
                    best = cand
                    break
                lo = g
            if best is None:
                raise SynthesisError(_attempt_table("no controller passed the closed-loop "
                                                    "check", attempts))
        if not passed:  # bisection on log(gamma), job=4 with the check as the oracle
            while best.level / lo - 1.0 > gamma_rtol:
                mid = float(np.sqrt(lo * best.level))
                passed, cand = attempt(mid, 4)
                if not passed:
                    lo = mid
                if cand is not None and cand.level < best.level:
                    best = cand
    gamma_opt = best.level
    if backoff > 0.0:
        final = None
        for f in [1.0 + backoff] + [r for r in retry_factors if r > 1.0 + backoff]:
            passed, cand = attempt(gamma_opt * f, 4)
            if passed:
                final = cand
                break
        if final is None:
            raise SynthesisError(_attempt_table(f"no controller at {backoff:.3g} above the "
                                                f"optimum passed the check", attempts))
        best = final
    return LftSolution(K=best.K, gamma=best.level, gamma_opt=gamma_opt,
                       gamma_sb10ad=float(gamma_sb), norm=best.norm,
                       closed_loop=best.closed_loop,
                       closed_loop_poles=np.linalg.eigvals(best.closed_loop.A),
                       attempts=tuple(attempts))


@dataclass(frozen=True, eq=False)
class _Candidate:
    K: ct.StateSpace
    level: float          # a level this controller is verified to achieve
    norm: float           # its measured closed-loop norm (<= level * (1 + rtol))
    closed_loop: ct.StateSpace


def _attempt_table(title: str, attempts: Sequence[SynthesisAttempt]) -> str:
    rows = [f"{title}:"]
    for a in attempts:
        rows.append(f"  job={a.job} gamma_req={a.gamma_requested:.6g} gamma={a.gamma:.6g} "
                    f"ab13dd={a.norm_ab13dd:.6g} grid={a.norm_grid:.6g} "
                    f"maxRe={a.max_real_pole:.3g}: {a.reason}")
    return "\n".join(rows)
