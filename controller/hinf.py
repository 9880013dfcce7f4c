"""Mixed-sensitivity H-infinity design of one SISO channel (Anthonis & Ramon 2003, section 4).

Loop convention (the paper's, used everywhere in this module unless a name says otherwise)::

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
  of zeros of P at the origin) and realised *together with the plant*: the output
  ``z2 = beta (s + a)^m Pt u`` shares the plant's states, and ``(s + a)^m Pt`` has no zero at 0.
  Above ``a`` (a decade below the band by default) the extra factor ``|1 + a/(j w)|^m`` is within
  1-2 % of one; below ``a`` it only asks for the roll-off ``|T| ~ w^2`` that ``P(0) = 0`` forces
  anyway. Nothing is perturbed, so the controller is exact for the exact plant.
* D12 must have full column rank. For a biproper P it has; for a strictly proper P a small
  weight on ``k S`` (control effort) is added and reported.
* The gamma reported by sb10ad is not trusted: every controller is checked (closed-loop poles,
  the norm by slycot's ab13dd *and* by a fine frequency grid). If the check fails the controller
  is re-synthesised sub-optimally (sb10ad ``job=4``) a few percent above sb10ad's estimate, and,
  because that estimate was seen 3-5 times too low, the optimum is then located by a bisection
  on log(gamma) with ``job=4`` and the check as the oracle. :class:`SynthesisError` lists every
  attempt when nothing passes. The returned controller sits 1 % above the verified optimum by
  default (the optimal central controller has a pole that runs off to infinity).

Units: frequencies in Hz are called ``f_*``/``*_hz``; angular frequencies [rad/s] are ``w``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import control as ct
import numpy as np
import scipy.linalg
import slycot

__all__ = [
    "SynthesisError",
    "PlantStructureError",
    "SynthesisAttempt",
    "LftSolution",
    "Verification",
    "Margins",
    "loop_margins",
    "ChannelDesign",
    "sensitivity_weight",
    "hinf_lft",
    "mixed_sensitivity",
    "verify",
    "origin_zero_count",
    "frequency_grid",
]


class SynthesisError(RuntimeError):
    """The H-infinity synthesis did not produce a verified, stabilising controller."""


class PlantStructureError(ValueError):
    """The plant (or weight) does not have the structure the design assumes."""


# --------------------------------------------------------------------------------------------
# Weights
# --------------------------------------------------------------------------------------------


def sensitivity_weight(f_low_hz: float, f_high_hz: float, depth: float, peak: float,
                       order: int = 2) -> ct.TransferFunction:
    """Band-stop shaping weight W(s) for S; ``1/|W(jw)|`` is the target for ``|S(jw)|``.

    The weight is the low-pass -> band-pass transform of Skogestad's performance weight
    ``W_lp(p) = ((p / peak^(1/m) + wb) / (p + wb depth^(1/m)))^m`` (m = order/2) with
    ``p = (s^2 + w0^2) / (s B)``, ``w0 = 2 pi sqrt(f_low f_high)``, ``B = 2 pi (f_high - f_low)``.
    Each band-pass section is ``(1/c) (s^2 + c wb B s + w0^2) / (s^2 + d wb B s + w0^2)`` with
    ``c = peak^(1/m)``, ``d = depth^(1/m)``: for m = 1 the form
    ``(1/peak)(s^2 + 2 zp w0 s + w0^2)/(s^2 + 2 zz w0 s + w0^2)`` with ``zp = peak wb B/(2 w0)``
    and ``zz = depth wb B/(2 w0)``. ``wb`` is chosen so that ``|W| = 1`` exactly at ``f_low``
    and ``f_high`` (the transform maps both band edges to ``p = +-j``).

    Parameters
    ----------
    f_low_hz, f_high_hz : float
        Edges of the attenuation band [Hz]: the target ``1/|W|`` for ``|S|`` is below one
        strictly between them and equals one at them. Below ``f_low`` the loop lets slow
        tractor manoeuvres through (S -> 1), above ``f_high`` the loop gives up (S -> 1).
    depth : float
        Target ``|S|`` at the band centre ``sqrt(f_low f_high)`` [-], 0 < depth < 1.
    peak : float
        Target ``|S|`` far outside the band [-], > 1: the allowed waterbed amplification.
        ``|W(0)| = |W(inf)| = 1/peak``.
    order : {2, 4}
        2: one band-pass section (a notch-like target that touches ``depth`` only at the
        centre). 4: two sections; the target is flatter in the band and steeper at its edges
        (``|W|^2`` rolls off as ``w^{+-4}``), at the price of two more controller states.

    Returns
    -------
    control.TransferFunction
        Stable, minimum-phase, biproper W(s).
    """
    if not (0.0 < f_low_hz < f_high_hz) or not np.isfinite(f_high_hz):
        raise ValueError(f"need 0 < f_low_hz < f_high_hz, got {f_low_hz!r}, {f_high_hz!r}")
    if not (0.0 < depth < 1.0):
        raise ValueError(f"depth must lie in (0, 1), got {depth!r}")
    if not (peak > 1.0) or not np.isfinite(peak):
        raise ValueError(f"peak must be a finite number > 1, got {peak!r}")
    if order not in (2, 4):
        raise ValueError(f"order must be 2 or 4, got {order!r}")
    m = order // 2
    w0 = 2 * np.pi * np.sqrt(f_low_hz * f_high_hz)
    bw = 2 * np.pi * (f_high_hz - f_low_hz)
    c, d = peak ** (1.0 / m), depth ** (1.0 / m)
    # |W_lp(j)| = 1: (1/c^2 + wb^2) = (1 + wb^2 d^2)  ->  wb^2 = (1 - 1/c^2) / (1 - d^2)
    wb = np.sqrt((1.0 - c ** -2) / (1.0 - d ** 2))
    section = ct.tf([1.0 / c, wb * bw, w0 ** 2 / c], [1.0, d * wb * bw, w0 ** 2])
    w = section
    for _ in range(m - 1):
        w = w * section
    return w


# --------------------------------------------------------------------------------------------
# Helpers on polynomials and systems
# --------------------------------------------------------------------------------------------


def _siso_polys(sys: ct.LTI) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of a SISO system, den monic, leading zeros of num stripped."""
    if isinstance(sys, ct.StateSpace):
        sys = ct.ss2tf(sys)
    if not isinstance(sys, ct.TransferFunction):
        raise PlantStructureError(f"expected a python-control TransferFunction or StateSpace, "
                                  f"got {type(sys).__name__}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise PlantStructureError(f"expected a SISO system, got {sys.noutputs}x{sys.ninputs}")
    if not sys.isctime():
        raise PlantStructureError("expected a continuous-time system")
    num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
    den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if den.size == 0:
        raise PlantStructureError("zero denominator")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise PlantStructureError("improper system (numerator degree > denominator degree)")
    return num / den[0], den / den[0]


def _pole_scale(den: np.ndarray) -> float:
    """Geometric mean of the magnitudes of the non-zero roots of ``den`` [rad/s] (1 if none)."""
    r = np.abs(np.roots(den)) if den.size > 1 else np.zeros(0)
    r = r[r > 1e-12]
    return float(np.exp(np.mean(np.log(r)))) if r.size else 1.0


def origin_zero_count(num: np.ndarray, w_ref: float, rtol: float = 1e-9) -> int:
    """Number of zeros at s = 0 of the polynomial ``num`` (highest power first).

    A trailing coefficient ``b_k`` counts as zero when ``|b_k| w_ref^k`` is below ``rtol`` times
    the largest ``|b_j| w_ref^j``: this compares the terms at the reference frequency
    ``w_ref`` [rad/s], so the test does not depend on the time unit.
    """
    num = np.asarray(num, dtype=float)
    deg = num.size - 1
    terms = np.abs(num) * w_ref ** np.arange(deg, -1, -1)
    scale = terms.max()
    if scale == 0.0:
        raise PlantStructureError("plant numerator is identically zero")
    count = 0
    for k in range(deg, 0, -1):  # coefficient of s^(deg-k) sits at index k
        if terms[k] <= rtol * scale:
            count += 1
        else:
            break
    return count


def _companion_simo(den: np.ndarray, nums: Sequence[np.ndarray]):
    """Controllable-canonical realisation of the single-input system [num_i / den].

    Returns (A, B, C, D) with one row of C, D per numerator. ``den`` monic, each numerator of
    degree <= deg(den).
    """
    n = den.size - 1
    A = np.zeros((n, n))
    if n:
        A[0, :] = -den[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    if n:
        B[0, 0] = 1.0
    C = np.zeros((len(nums), n))
    D = np.zeros((len(nums), 1))
    for i, num in enumerate(nums):
        full = np.concatenate([np.zeros(n + 1 - num.size), num])
        D[i, 0] = full[0]
        C[i, :] = full[1:] - full[0] * den[1:]
    return A, B, C, D


def _balance(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Diagonal similarity that balances A (improves the conditioning of Riccati solvers)."""
    if A.size == 0:
        return A, B, C
    _, (scale, _perm) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ti = 1.0 / scale
    return (Ti[:, None] * A * scale[None, :], Ti[:, None] * B, C * scale[None, :])


def frequency_grid(*systems: ct.LTI, extra_w: Sequence[float] = (), points: int = 2000,
                   decades: float = 2.0) -> np.ndarray:
    """Log grid of angular frequencies [rad/s] covering the poles/zeros of ``systems``.

    From ``10**-decades`` times the smallest to ``10**decades`` times the largest non-zero
    pole/zero magnitude (and ``extra_w``).
    """
    mags: list[float] = [float(w) for w in extra_w if w > 0]
    for s in systems:
        for r in np.concatenate([np.atleast_1d(s.poles()), np.atleast_1d(s.zeros())]):
            if np.isfinite(r) and abs(r) > 1e-9:
                mags.append(abs(r))
    if not mags:
        mags = [1.0]
    lo, hi = min(mags) / 10 ** decades, max(mags) * 10 ** decades
    return np.logspace(np.log10(lo), np.log10(hi), points)


def _ss_freqresp(A, B, C, D, w: np.ndarray) -> np.ndarray:
    """Frequency response H(jw) as an array (len(w), p, m); batched solves, no eigenvectors."""
    n = A.shape[0]
    w = np.asarray(w, dtype=float)
    if n == 0:
        return np.broadcast_to(np.asarray(D, dtype=complex), (w.size,) + np.shape(D)).copy()
    M = 1j * w[:, None, None] * np.eye(n)[None] - np.asarray(A)[None]
    X = np.linalg.solve(M, np.broadcast_to(np.asarray(B, dtype=complex), (w.size,) + B.shape))
    return np.asarray(C)[None] @ X + np.asarray(D)[None]


def _max_sv(H: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix in a stack (len(w), p, m)."""
    if H.shape[1] == 1 or H.shape[2] == 1:
        return np.sqrt(np.sum(np.abs(H) ** 2, axis=(1, 2)))
    return np.linalg.svd(H, compute_uv=False)[:, 0]


def _all_stable(poles: np.ndarray, rel_tol: float) -> bool:
    """Every pole finite with ``Re p < -rel_tol |p|`` (a damping-ratio test, so that a
    near-optimal controller's pole at 1e9 rad/s does not set the scale for the others)."""
    poles = np.asarray(poles, dtype=complex)
    if not np.all(np.isfinite(poles)):
        return False
    return bool(np.all(poles.real < -rel_tol * np.maximum(np.abs(poles), 1e-300)))


def _refined_peak(fun, w: np.ndarray) -> tuple[float, float]:
    """Max of the scalar function ``fun(w_array)`` on the grid ``w`` refined around its peak."""
    vals = fun(w)
    i = int(np.argmax(vals))
    best_w, best_v = float(w[i]), float(vals[i])
    lo = w[max(i - 1, 0)]
    hi = w[min(i + 1, w.size - 1)]
    for _ in range(3):  # three nested local grids: 201^3 resolution around the peak
        wl = np.geomspace(lo, hi, 201)
        vl = fun(wl)
        j = int(np.argmax(vl))
        if vl[j] > best_v:
            best_w, best_v = float(wl[j]), float(vl[j])
        lo, hi = wl[max(j - 1, 0)], wl[min(j + 1, wl.size - 1)]
    return best_v, best_w


# --------------------------------------------------------------------------------------------
# Generic LFT synthesis with verification
# --------------------------------------------------------------------------------------------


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
    if not _all_stable(poles, stab_tol):
        return np.nan, np.nan, max_re, False, f"closed loop unstable (max Re pole {max_re:.3g})"
    cl = ct.ss(Ac, Bc, Cc, Dc)
    try:
        n_ab = float(ct.norm(cl, "inf", tol=1e-8, print_warning=False))
    except Exception:  # noqa: BLE001 -- ab13dd can fail on bad data; the grid still decides
        n_ab = np.inf
    mags = np.abs(poles[np.abs(poles) > 1e-9]) if poles.size else np.ones(1)
    w = np.logspace(np.log10(mags.min()) - 3, np.log10(mags.max()) + 3, 1500)
    n_grid, _ = _refined_peak(lambda ww: _max_sv(_ss_freqresp(Ac, Bc, Cc, Dc, ww)), w)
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


# --------------------------------------------------------------------------------------------
# Verification of a SISO loop with the exact plant
# --------------------------------------------------------------------------------------------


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


def _freq(sys: ct.LTI, w: np.ndarray) -> np.ndarray:
    """Complex SISO response at angular frequencies w [rad/s]."""
    w = np.asarray(w, dtype=float)
    if isinstance(sys, ct.TransferFunction):
        num, den = _siso_polys(sys)
        s = 1j * w
        return np.polyval(num, s) / np.polyval(den, s)
    ss = ct.ss(sys)
    return _ss_freqresp(np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), np.asarray(ss.D),
                        w)[:, 0, 0]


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
    num, den = _siso_polys(P)
    if origin_zeros is None:
        origin_zeros = origin_zero_count(num, _pole_scale(den)) if t_corner > 0 else 0
    poles, well_posed = _loop_poles(P, k)
    max_re = float(np.max(poles.real)) if poles.size else -np.inf
    stable = bool(well_posed and _all_stable(poles, 1e-9))
    if w is None:
        extra = [t_corner] if t_corner > 0 else []
        w = frequency_grid(ct.tf(P), ct.tf(k), ct.tf(W), extra_w=extra, points=3000)

    def objective(ww: np.ndarray, weighted: bool) -> np.ndarray:
        L = _freq(k, ww) * _freq(P, ww)
        S = 1.0 / (1.0 + L)
        T = L / (1.0 + L)
        wt = beta * np.ones_like(ww, dtype=complex)
        if weighted and t_corner > 0 and origin_zeros:
            wt = wt * ((1j * ww + t_corner) / (1j * ww)) ** origin_zeros
        return np.sqrt(np.abs(_freq(W, ww) * S) ** 2 + np.abs(wt * T) ** 2)

    norm, _ = _refined_peak(lambda ww: objective(ww, False), w)
    wnorm, wpeak = _refined_peak(lambda ww: objective(ww, True), w)
    L = _freq(k, w) * _freq(P, w)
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
    L = _freq(k, w) * _freq(P, w)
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


# --------------------------------------------------------------------------------------------
# The channel design
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ChannelDesign:
    """Mixed-sensitivity design of one channel (translation or rotation).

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
        sb10ad's own estimate of the optimum (not trusted; see :func:`hinf_lft`).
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
        return _freq(self.K, w) * _freq(self.P, w)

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
        Wf = _freq(self.W, 2 * np.pi * f)
        return {"f_hz": f, "S": np.abs(S), "T": np.abs(T), "WS": np.abs(Wf * S),
                "betaT": self.beta * np.abs(T), "target_S": 1.0 / np.abs(Wf)}


def _default_t_corner(W: ct.LTI, w_scale: float) -> float:
    """A decade below the lowest frequency where |W| reaches one (the lower band edge)."""
    w = np.logspace(np.log10(w_scale) - 4, np.log10(w_scale) + 4, 4001)
    mag = np.abs(_freq(W, w))
    above = np.nonzero(mag >= 1.0)[0]
    w_edge = w[above[0]] if above.size else w_scale
    return 0.1 * float(w_edge)


def mixed_sensitivity(P: ct.LTI, W: ct.LTI, beta: float, *, t_corner: float | None = None,
                      origin_zeros: int | None = None, ks_weight: float | None = None,
                      ks_rel: float = 1e-2, d12_rtol: float = 1e-6, backoff: float = 0.01,
                      gamma_max: float | None = None, gtol: float | None = None,
                      rtol: float = 1e-3) -> ChannelDesign:
    """Minimise ``|| [W S ; beta T] ||_inf`` for one channel (paper eq. 10).

    The generalised plant (inputs ``[a_d; u]``, outputs ``[z1; z2 (; z3); y]``)::

        y  = a_d + P u
        z1 = W y                                   (= W S a_d)
        z2 = beta (s + a)^m Pt u,  P = s^m Pt      (= -beta ((s+a)/s)^m T a_d)
        z3 = ks_weight u                           (only if D12 would be rank deficient)

    is realised with one set of plant states (the single-input system ``[P; (s+a)^m Pt]`` in
    controllable canonical form, after normalising frequency by ``frequency_scale`` and
    balancing), then the W states. See the module docstring for why.

    Parameters
    ----------
    P : control LTI
        Plant [m/s^2 per m] with ``m >= 0`` zeros at s = 0; proper.
    W : control LTI
        Sensitivity weight (e.g. :func:`sensitivity_weight`); stable, biproper or proper.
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
        Passed to :func:`hinf_lft`: the controller is computed at ``(1 + backoff)`` times the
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
    ChannelDesign

    Raises
    ------
    PlantStructureError
        P or W improper, non-SISO, discrete, or with poles on the imaginary axis.
    SynthesisError
        No verified stabilising controller.
    """
    if not (beta > 0.0 and np.isfinite(beta)):
        raise ValueError(f"beta must be a finite number > 0, got {beta!r}")
    num, den = _siso_polys(P)
    wnum, wden = _siso_polys(W)
    for name, d in (("P", den), ("W", wden)):
        r = np.roots(d) if d.size > 1 else np.zeros(0)
        scale = max(1.0, float(np.max(np.abs(r)))) if r.size else 1.0
        if r.size and np.min(np.abs(r.real)) < 1e-9 * scale:
            raise PlantStructureError(f"{name} has a pole on the imaginary axis "
                                      f"({r[np.argmin(np.abs(r.real))]:.4g}); sb10ad needs none")
    if wden.size > 1 and np.any(np.roots(wden).real >= 0):
        raise PlantStructureError("W must be stable")
    ws = _pole_scale(wden) if wden.size > 1 else _pole_scale(den)
    if origin_zeros is None:
        origin_zeros = origin_zero_count(num, ws)
    m = int(origin_zeros)
    if m:
        num = num.copy()
        num[num.size - m:] = 0.0  # exact zeros at s = 0 (they were numerically negligible)
    num_t = num[: num.size - m] if m else num
    if t_corner is None:
        t_corner = _default_t_corner(W, ws) if m else 0.0
    if m and not t_corner > 0:
        raise ValueError(f"t_corner must be > 0 for a plant with zeros at 0, got {t_corner!r}")

    # --- frequency normalisation s = ws * s~ : coefficient of s^k gets ws^k, then monic -----
    def scale_poly(p: np.ndarray) -> np.ndarray:
        deg = p.size - 1
        return p * ws ** np.arange(deg, -1, -1)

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
    Ap, Bp, Cp2, Dp2 = _companion_simo(den_s, [num_s, num_T_s])
    Ap, Bp, Cp2 = _balance(Ap, Bp, Cp2)
    Cp, Dp = Cp2[:1], Dp2[:1]      # y-part:  P
    Ct, Dt = Cp2[1:], Dp2[1:]      # z2-part: (s + a)^m Pt

    wlead = scale_poly(wden)[0]
    Wn = ct.ss(ct.tf(scale_poly(wnum) / wlead, scale_poly(wden) / wlead))
    Aw, Bw, Cw = _balance(np.asarray(Wn.A), np.asarray(Wn.B), np.asarray(Wn.C))
    Dw = np.asarray(Wn.D)

    # --- D12 rank: [Dw Dp; beta Dt] ---------------------------------------------------------
    w_check = np.logspace(-3, 3, 601)  # scaled frequencies
    P12 = np.sqrt(np.abs(_freq(Wn, w_check) * np.polyval(num_s, 1j * w_check)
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
    G = ct.ss(A, B, np.vstack(Crows), np.vstack(Drows))

    # Bounds that make sb10ad's bisection short. Lower: S + T = 1 pointwise, so
    # |W S|^2 + |beta T|^2 >= |W|^2 beta^2 / (|W|^2 + beta^2) (the extra T-weight factor and
    # the KS row only add). Upper: for a stable P, k = 0 (S = 1, T = 0) achieves ||W||_inf.
    wmag = np.abs(_freq(Wn, w_check))
    lower = float(np.max(wmag * beta / np.sqrt(wmag**2 + beta**2)))
    plant_stable = den.size == 1 or bool(np.all(np.roots(den).real < 0))
    if gamma_max is None:
        gamma_max = (1.5 * float(np.max(wmag)) if plant_stable
                     else 1e3 * max(1.0, float(np.max(wmag)), beta))
    sol = hinf_lft(G, 1, 1, gamma_max=gamma_max, backoff=backoff, rtol=rtol,
                   gtol=1e-4 * lower if gtol is None else gtol)

    # --- back to physical time, paper sign convention: k = -K_sb ----------------------------
    Ks = sol.K
    K = ct.ss(np.asarray(Ks.A) * ws, np.asarray(Ks.B) * ws, -np.asarray(Ks.C), -np.asarray(Ks.D))
    Ptf = ct.tf(num, den)

    ver = verify(Ptf, K, W, beta, t_corner=t_corner, origin_zeros=m)
    wgrid = frequency_grid(Ptf, ct.tf(K), ct.tf(W), extra_w=[t_corner] if m else [], points=3000)
    # gamma_verified: the synthesised objective including the KS row, exact P
    def full_obj(ww: np.ndarray) -> np.ndarray:
        kf, pf = _freq(K, ww), _freq(Ptf, ww)
        S = 1.0 / (1.0 + kf * pf)
        T = kf * pf * S
        wt = beta * (((1j * ww + t_corner) / (1j * ww)) ** m if m else 1.0)
        return np.sqrt(np.abs(_freq(W, ww) * S) ** 2 + np.abs(wt * T) ** 2
                       + np.abs(ks_weight * kf * S) ** 2)
    gamma_verified, _ = _refined_peak(full_obj, wgrid)
    if not ver.stable:
        raise SynthesisError(f"controller from sb10ad (gamma {sol.gamma:.6g}) does not stabilise "
                             f"the exact plant: {ver.reason}")
    if gamma_verified > sol.gamma * (1.0 + max(rtol, 1e-3)) + 1e-12:
        raise SynthesisError(f"exact-plant objective {gamma_verified:.6g} exceeds gamma "
                             f"{sol.gamma:.6g}")
    return ChannelDesign(K=K, P=Ptf, W=ct.tf(W), beta=float(beta), t_corner=float(t_corner),
                         origin_zeros=m, ks_weight=float(ks_weight), gamma=sol.gamma,
                         gamma_opt=sol.gamma_opt, gamma_sb10ad=sol.gamma_sb10ad,
                         gamma_verified=float(gamma_verified), paper_norm=ver.norm,
                         order=K.nstates, closed_loop_poles=ver.closed_loop_poles,
                         stable=ver.stable,
                         frequency_scale=ws, attempts=sol.attempts)
