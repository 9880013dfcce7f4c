"""Helpers on SISO systems and frequency responses shared by the synthesis, its verification and
the margins: polynomials of a transfer function, realisations, frequency grids, batched
frequency responses and peak search.

Units: frequencies in Hz are called ``f_*``/``*_hz``; angular frequencies [rad/s] are ``w``.
"""

from __future__ import annotations

from typing import Sequence

import control as ct
import numpy as np
import scipy.linalg

from sprayboom.common.errors import SynthesisError


class PlantStructureError(SynthesisError, ValueError):
    """The plant (or weight) does not have the structure the design assumes."""


def siso_polys(sys: ct.LTI) -> tuple[np.ndarray, np.ndarray]:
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


def pole_scale(den: np.ndarray) -> float:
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


def companion_simo(den: np.ndarray, nums: Sequence[np.ndarray]):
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


def balance(A: np.ndarray, B: np.ndarray, C: np.ndarray):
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


def ss_freqresp(A, B, C, D, w: np.ndarray) -> np.ndarray:
    """Frequency response H(jw) as an array (len(w), p, m); batched solves, no eigenvectors."""
    n = A.shape[0]
    w = np.asarray(w, dtype=float)
    if n == 0:
        return np.broadcast_to(np.asarray(D, dtype=complex), (w.size,) + np.shape(D)).copy()
    M = 1j * w[:, None, None] * np.eye(n)[None] - np.asarray(A)[None]
    X = np.linalg.solve(M, np.broadcast_to(np.asarray(B, dtype=complex), (w.size,) + B.shape))
    return np.asarray(C)[None] @ X + np.asarray(D)[None]


def max_sv(H: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix in a stack (len(w), p, m)."""
    if H.shape[1] == 1 or H.shape[2] == 1:
        return np.sqrt(np.sum(np.abs(H) ** 2, axis=(1, 2)))
    return np.linalg.svd(H, compute_uv=False)[:, 0]


def all_stable(poles: np.ndarray, rel_tol: float) -> bool:
    """Every pole finite with ``Re p < -rel_tol |p|`` (a damping-ratio test, so that a
    near-optimal controller's pole at 1e9 rad/s does not set the scale for the others)."""
    poles = np.asarray(poles, dtype=complex)
    if not np.all(np.isfinite(poles)):
        return False
    return bool(np.all(poles.real < -rel_tol * np.maximum(np.abs(poles), 1e-300)))


def refined_peak(fun, w: np.ndarray) -> tuple[float, float]:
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



def freq(sys: ct.LTI, w: np.ndarray) -> np.ndarray:
    """Complex SISO response at angular frequencies w [rad/s]."""
    w = np.asarray(w, dtype=float)
    if isinstance(sys, ct.TransferFunction):
        num, den = siso_polys(sys)
        s = 1j * w
        return np.polyval(num, s) / np.polyval(den, s)
    ss = ct.ss(sys)
    return ss_freqresp(np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), np.asarray(ss.D), w)[:, 0, 0]
