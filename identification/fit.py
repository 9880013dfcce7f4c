"""Continuous-time rational fit of a measured FRF (Anthonis & Ramon 2003, section 3, eq. 2).

Model structure (the paper's): equal numerator and denominator degree ``n`` and the two lowest
numerator coefficients fixed at zero, because the plant maps cylinder set-points (positions) to
accelerations, i.e. ``s**2`` times a position transfer function::

    P(s) = B(s) / A(s)
    B(s) = b_n s^n + b_{n-1} s^{n-1} + ... + b_2 s^2          (b_1 = b_0 = 0)
    A(s) = s^n + a_{n-1} s^{n-1} + ... + a_0                  (monic: a_n = 1)

so there are ``(n - 1) + n = 2n - 1`` real parameters.  The paper uses ``n = 5`` for translation
and ``n = 4`` for rotation.

Algorithm (see DESIGN.md section 6 for why each step is there):

1. frequency scaling ``s = w_n * p`` (``w_n`` the geometric mean of the fitted lines' angular
   frequencies) so that the powers of ``p`` on the lines stay near 1;
2. Levy's linearised least squares ``min sum |w_k (B - sigma A)|^2`` as the start;
3. Sanathanan-Koerner (SK) iterations: the same with extra weights ``1 / |A_previous|``;
4. Levenberg-Marquardt (``scipy.optimize.least_squares``) on the paper's cost
   ``sum |w_k (sigma_k - P(j w_k))|^2`` with real and imaginary parts stacked;
5. stability check of the fitted poles.  When the fit is unstable, a restart constrained to
   stable denominators (product of second-order factors with positive coefficients, started
   from the reflected poles) is tried and accepted only if it fits (almost) as well; otherwise
   the unstable model is reported: :class:`~sprayboom.identification.rational.UnstableFitError` or ``stable=False``.

The model and its errors are :mod:`sprayboom.identification.rational`; the choice of order by
MDL is :mod:`sprayboom.identification.order`.

Conventions: frequencies are given in Hz (``f_hz``) and converted to angular frequency
``w = 2 pi f`` [rad/s]; ``s`` is in rad/s.  Coefficient arrays are highest power first, as
``numpy.polyval`` and ``scipy.signal`` use them.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.optimize

from sprayboom.common.checks import readonly
from sprayboom.identification.rational import FitError, RationalFit, damping, require_stable_fit

# Relative fit errors below this are "numerically exact": a stabilised restart that fits this
# well is accepted even if it is not within stabilise_rtol of an (also exact) unstable fit.
_EXACT_FIT_FLOOR = 1e-10


# ----------------------------------------------------------------------------- validation


def check_fit_arguments(
    f_hz: object,
    sigma: object,
    order: object,
    weights: object | None,
    band_hz: tuple[float, float] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Check the arguments; return the selected lines ``(f_hz, sigma, weights, order)``."""
    if isinstance(order, (bool, np.bool_)) or not isinstance(order, (int, np.integer)):
        raise FitError(f"order must be an integer >= 2, got {order!r}")
    order = int(order)
    if order < 2:
        raise FitError(
            f"order must be >= 2 (the numerator holds s^2 ... s^n), got {order}"
        )
    f = np.asarray(f_hz, dtype=float)
    s = np.asarray(sigma, dtype=complex)
    if f.ndim != 1:
        raise FitError(f"f_hz must be one-dimensional, got shape {f.shape}")
    if s.shape != f.shape:
        raise FitError(f"sigma has shape {s.shape} but f_hz has shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise FitError("f_hz contains non-finite values")
    if not np.all(f > 0.0):
        raise FitError("f_hz must be strictly positive [Hz]")
    if not np.all(np.isfinite(s)):
        raise FitError("sigma contains non-finite values")
    if weights is None:
        w = np.ones_like(f)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != f.shape:
            raise FitError(f"weights has shape {w.shape} but f_hz has shape {f.shape}")
        if not np.all(np.isfinite(w)):
            raise FitError("weights contains non-finite values")
        if not np.all(w > 0.0):
            raise FitError("weights must be strictly positive")
    if band_hz is not None:
        lo, hi = (float(x) for x in band_hz)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi):
            raise FitError(
                f"band_hz must be (low, high) with 0 <= low < high [Hz], got {band_hz!r}"
            )
        keep = (f >= lo) & (f <= hi)
        f, s, w = f[keep], s[keep], w[keep]
    n_par = 2 * order - 1
    # Each complex line gives two real equations.
    if 2 * f.size < n_par:
        raise FitError(
            f"f_hz/sigma: {f.size} lines (in band) give {2 * f.size} real equations, fewer than "
            f"the {n_par} parameters of an order-{order} model; "
            f"need at least {(n_par + 1) // 2} lines"
        )
    if not np.any(s != 0.0):
        raise FitError("sigma is identically zero on the fitted lines")
    return f, s, w, order


# ----------------------------------------------------------------------------- model helpers


def _powers(p: np.ndarray, n: int) -> np.ndarray:
    """Vandermonde matrix ``V[k, i] = p_k ** (n - i)``, i = 0..n (highest power first)."""
    return p[:, None] ** np.arange(n, -1, -1)[None, :]


def _split(theta: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Parameter vector -> (numerator, denominator), highest power first, length n + 1."""
    num = np.concatenate([theta[: n - 1], [0.0, 0.0]])
    den = np.concatenate([[1.0], theta[n - 1 :]])
    return num, den


def _response(
    theta: np.ndarray, V: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model response on the lines: (P, B, A), all complex (N,)."""
    num, den = _split(theta, n)
    B = V @ num.astype(complex)
    A = V @ den.astype(complex)
    return B / A, B, A


def _stack(z: np.ndarray) -> np.ndarray:
    """Complex (N, ...) -> real (2N, ...): real parts above imaginary parts."""
    return np.concatenate([z.real, z.imag], axis=0)


def _linear_step(
    V: np.ndarray, sigma: np.ndarray, w: np.ndarray, n: int, A_prev: np.ndarray | None
) -> tuple[np.ndarray, float]:
    """One Levy (A_prev None) or Sanathanan-Koerner step; returns (theta, condition).

    Solves ``min sum |w_k / A_prev_k (B_k - sigma_k A_k)|^2`` with ``A`` monic, linear in theta.
    """
    r = w if A_prev is None else w / np.abs(A_prev)
    M = np.concatenate([V[:, : n - 1], -sigma[:, None] * V[:, 1:]], axis=1) * r[:, None]
    rhs = sigma * V[:, 0] * r
    Mr, rr = _stack(M), _stack(rhs)
    cond = float(np.linalg.cond(Mr))
    # Column equilibration on top of the frequency scaling: cheap, and it keeps lstsq's rank
    # decisions meaningful when sigma's magnitude is far from 1.
    c = np.linalg.norm(Mr, axis=0)
    c[c == 0.0] = 1.0
    x, *_ = np.linalg.lstsq(Mr / c, rr, rcond=None)
    return x / c, cond


def _residual_and_jacobian(
    theta: np.ndarray, V: np.ndarray, sigma: np.ndarray, w: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Stacked real residual w (sigma - P), shape (2N,), and its Jacobian, (2N, 2n - 1)."""
    P, B, A = _response(theta, V, n)
    res = w * (sigma - P)
    # dP/db_i = p^i / A ; dP/da_i = -P p^i / A ; residual = w (sigma - P).
    J = np.concatenate([V[:, : n - 1] / A[:, None], -(P / A)[:, None] * V[:, 1:]], axis=1)
    J = -w[:, None] * J
    return _stack(res), _stack(J)


def _nonlinear_ls(
    theta0: np.ndarray,
    V: np.ndarray,
    sigma: np.ndarray,
    w: np.ndarray,
    n: int,
    method: str,
    max_nfev: int | None,
) -> scipy.optimize.OptimizeResult:
    """Minimise the paper's cost (weighted) over the coefficient vector, from theta0."""

    def fun(t: np.ndarray) -> np.ndarray:
        return _residual_and_jacobian(t, V, sigma, w, n)[0]

    def jac(t: np.ndarray) -> np.ndarray:
        return _residual_and_jacobian(t, V, sigma, w, n)[1]

    sol = scipy.optimize.least_squares(
        fun, theta0, jac=jac, method=method, x_scale="jac",
        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev,
    )
    return sol


# ----------------------------------------------------------------------------- stabilisation


def _reflect(roots: np.ndarray, min_damping: float = 0.0) -> np.ndarray:
    """Mirror right-half-plane (and imaginary-axis) roots into the open left half plane, with at
    least 1.5 times ``min_damping`` (so the constrained restart starts strictly inside)."""
    r = np.asarray(roots, dtype=complex).copy()  # real input roots may become complex pairs
    floor = max(1e-3, 1.5 * min_damping)
    bad = (r.real >= 0.0) | (damping(r) < floor)
    mag = np.maximum(np.abs(r[bad]), 1e-6)
    re = np.maximum(np.abs(r[bad].real), floor * mag)
    im = np.sign(r[bad].imag) * np.sqrt(np.maximum(mag**2 - re**2, 0.0))
    r[bad] = -re + 1j * im
    return r


def _factor_params(roots: np.ndarray, min_damping: float = 0.0) -> np.ndarray:
    """Stable roots -> log-parameters of second-order factors (p^2 + c1 p + c0) [and (p + c)],
    with c0 = exp(phi_2), c1 = 2 min_damping sqrt(c0) + exp(phi_1) (damping >= min_damping).

    Complex pairs give one quadratic each, real roots are paired in sorted order; with an
    odd count one linear factor remains (it is put last).
    """
    tol = 1e-9 * max(1.0, float(np.max(np.abs(roots))))
    upper = roots[roots.imag > tol]
    reals = np.sort(roots[np.abs(roots.imag) <= tol].real)
    quads = [(-2.0 * q.real, abs(q) ** 2) for q in upper]
    for i in range(0, len(reals) - 1, 2):
        quads.append((-(reals[i] + reals[i + 1]), reals[i] * reals[i + 1]))
    phi = []
    for c1, c0 in quads:
        phi += [np.log(c1 - 2.0 * min_damping * np.sqrt(c0)), np.log(c0)]
    if len(reals) % 2:
        phi.append(np.log(-reals[-1]))
    return np.array(phi, dtype=float)


def _den_from_factors(phi: np.ndarray, n: int, min_damping: float = 0.0) -> np.ndarray:
    den = np.array([1.0])
    e = np.exp(phi)
    for k in range(n // 2):
        c0 = e[2 * k + 1]
        den = np.convolve(den, [1.0, 2.0 * min_damping * np.sqrt(c0) + e[2 * k], c0])
    if n % 2:
        den = np.convolve(den, [1.0, e[-1]])
    return den


def _stable_ls(
    b0: np.ndarray,
    phi0: np.ndarray,
    V: np.ndarray,
    p: np.ndarray,
    sigma: np.ndarray,
    w: np.ndarray,
    n: int,
    max_nfev: int | None,
    min_damping: float = 0.0,
) -> tuple[np.ndarray, scipy.optimize.OptimizeResult]:
    """Nonlinear LS with the denominator constrained to a product of stable factors, each
    quadratic damped by at least ``min_damping``."""
    nb = n - 1
    zeta = min_damping

    def parts(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b, phi = x[:nb], x[nb:]
        e = np.exp(phi)
        num = np.concatenate([b, [0.0, 0.0]])
        den = _den_from_factors(phi, n, zeta)
        B = V @ num.astype(complex)
        A = V @ den.astype(complex)
        return b, e, B, A

    def fun(x: np.ndarray) -> np.ndarray:
        _, _, B, A = parts(x)
        return _stack(w * (sigma - B / A))

    def jac(x: np.ndarray) -> np.ndarray:
        _, e, B, A = parts(x)
        P = B / A
        cols = [V[:, :nb] / A[:, None]]
        for k in range(n // 2):
            c0 = e[2 * k + 1]
            root_c0 = np.sqrt(c0)
            q = p**2 + (2.0 * zeta * root_c0 + e[2 * k]) * p + c0
            # d log(A) / d phi = (d q / d phi) / q, and dP = -P dlog(A).
            cols.append((-P * e[2 * k] * p / q)[:, None])
            cols.append((-P * (c0 + zeta * root_c0 * p) / q)[:, None])
        if n % 2:
            cols.append((-P * e[-1] / (p + e[-1]))[:, None])
        return _stack(-w[:, None] * np.concatenate(cols, axis=1))

    # trial steps of the factor parameters may overflow exp(); the solver rejects those steps
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        sol = scipy.optimize.least_squares(
            fun, np.concatenate([b0, phi0]), jac=jac, method="lm", x_scale="jac",
            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev,
        )
    den = _den_from_factors(sol.x[nb:], n, zeta)
    theta = np.concatenate([sol.x[:nb], den[1:]])
    return theta, sol


def _numerator_for(
    den: np.ndarray, V: np.ndarray, sigma: np.ndarray, w: np.ndarray, n: int
) -> np.ndarray:
    """Best numerator (linear LS on the paper's cost) for a fixed denominator."""
    A = V @ den.astype(complex)
    M = _stack(w[:, None] * V[:, : n - 1] / A[:, None])
    b, *_ = np.linalg.lstsq(M, _stack(w * sigma), rcond=None)
    return b


def fit_rational(
    f_hz: Sequence[float] | np.ndarray,
    sigma: Sequence[complex] | np.ndarray,
    order: int,
    *,
    weights: Sequence[float] | np.ndarray | None = None,
    band_hz: tuple[float, float] | None = None,
    scale_rad_s: float | None = None,
    sk_iterations: int = 8,
    method: str = "lm",
    max_nfev: int | None = None,
    require_stable: bool = True,
    stabilise: bool = True,
    stabilise_rtol: float = 0.1,
    min_damping: float = 0.0,
) -> RationalFit:
    """Fit ``P(s) = (b_n s^n + ... + b_2 s^2) / (s^n + ... + a_0)`` to FRF data.

    Parameters
    ----------
    f_hz : array_like, shape (N,)
        Frequency lines [Hz], strictly positive.
    sigma : array_like of complex, shape (N,)
        Measured FRF ``sigma(j 2 pi f)`` on those lines (e.g. m/s^2 per m).
    order : int
        Degree ``n >= 2`` of numerator and denominator (paper: 5 translation, 4 rotation).
    weights : array_like, shape (N,), optional
        Positive per-line weights ``w_k`` on the residual, e.g. ``1 / std(sigma_k)``; the cost is
        ``sum |w_k (sigma_k - P_k)|^2``.  Default: all ones (the paper's eq. 2).
    band_hz : (float, float), optional
        Fit only lines with ``low <= f <= high`` [Hz].
    scale_rad_s : float, optional
        Frequency scale ``w_n`` [rad/s]; default the geometric mean of ``2 pi f`` on the lines.
    sk_iterations : int
        Maximum Sanathanan-Koerner iterations after the Levy start (stops early when the
        parameters settle).
    method : {"lm", "trf"}
        ``scipy.optimize.least_squares`` method for the final nonlinear step.
    max_nfev : int, optional
        Evaluation budget of that step (scipy's default when None).
    require_stable : bool
        If True (default) an unstable final model raises :class:`~sprayboom.identification.rational.UnstableFitError`; if False it
        is returned with ``stable=False`` and the caller must check.
    stabilise : bool
        If the fit is unstable, try a stability-constrained restart from the reflected poles
        (of the nonlinear and of the SK result) before giving up.
    stabilise_rtol : float
        The restart is accepted when its weighted relative error is at most
        ``(1 + stabilise_rtol)`` times that of the unstable fit (or below 1e-10).
    min_damping : float
        Poles damped less than this (-Re/|p|) count as unstable too: the restart keeps every
        quadratic factor at least this damped. A measured plant has damped poles; a fit pole
        on the imaginary axis is an artefact (typically at the band edge). Default 0.

    Returns
    -------
    RationalFit

    Raises
    ------
    FitError
        Bad arguments (the message names the argument) or a diverged fit.
    UnstableFitError
        ``require_stable`` and the final model has a pole with ``Re >= 0``.
    """
    f, sig, w, n = check_fit_arguments(f_hz, sigma, order, weights, band_hz)
    if isinstance(sk_iterations, bool) or int(sk_iterations) != sk_iterations or sk_iterations < 0:
        raise FitError(f"sk_iterations must be a non-negative integer, got {sk_iterations!r}")
    if method not in ("lm", "trf"):
        raise FitError(f"method must be 'lm' or 'trf', got {method!r}")
    if not (np.isfinite(stabilise_rtol) and stabilise_rtol >= 0.0):
        raise FitError(f"stabilise_rtol must be >= 0, got {stabilise_rtol!r}")
    omega = 2.0 * np.pi * f
    if scale_rad_s is None:
        wn = float(np.exp(np.mean(np.log(omega))))
    else:
        wn = float(scale_rad_s)
        if not (np.isfinite(wn) and wn > 0.0):
            raise FitError(f"scale_rad_s must be a positive finite number [rad/s], got {scale_rad_s!r}")
    p = 1j * omega / wn
    V = _powers(p, n)

    theta_sk, levy_cond, n_sk = _linear_start(V, sig, w, n, int(sk_iterations))
    sol = _nonlinear_ls(theta_sk, V, sig, w, n, method, max_nfev)
    if not np.all(np.isfinite(sol.x)):
        raise FitError(f"order-{n} fit: nonlinear least squares diverged ({sol.message})")
    theta, sol, stabilised, notes = sol.x, sol, False, []
    if stabilise and not _acceptable(np.roots(_split(theta, n)[1]), min_damping):
        theta, sol, stabilised, notes = _stabilise(theta, theta_sk, sol, V, p, sig, w, n, max_nfev, min_damping,
                                                   stabilise_rtol)
    fit = _report(theta, sol, V, f, sig, w, n, wn, levy_cond, n_sk, stabilised, notes)
    if require_stable:
        require_stable_fit(fit)
    return fit


def _linear_start(V: np.ndarray, sig: np.ndarray, w: np.ndarray, n: int, sk_iterations: int
                  ) -> tuple[np.ndarray, float, int]:
    """Levy's linear least squares, then up to ``sk_iterations`` Sanathanan-Koerner steps (until
    the parameters settle): (theta, Levy's condition number, SK steps done)."""
    theta, levy_cond = _linear_step(V, sig, w, n, None)
    n_sk = 0
    for _ in range(sk_iterations):
        A_prev = V @ _split(theta, n)[1].astype(complex)
        if not np.all(np.isfinite(A_prev)) or np.any(A_prev == 0.0):
            break
        new, _ = _linear_step(V, sig, w, n, A_prev)
        n_sk += 1
        change = np.linalg.norm(new - theta) / max(np.linalg.norm(new), 1e-300)
        theta = new
        if change < 1e-12:
            break
    return theta, levy_cond, n_sk


def _acceptable(roots: np.ndarray, min_damping: float) -> bool:
    return bool(np.all(roots.real < 0.0) and np.all(damping(roots) >= min_damping))


def _stabilise(theta: np.ndarray, theta_sk: np.ndarray, sol: scipy.optimize.OptimizeResult, V: np.ndarray,
               p: np.ndarray, sig: np.ndarray, w: np.ndarray, n: int, max_nfev: int | None, min_damping: float,
               stabilise_rtol: float) -> tuple[np.ndarray, scipy.optimize.OptimizeResult, bool, list[str]]:
    """Restarts constrained to stable denominators, from the reflected poles of the nonlinear and
    of the SK result; the best is taken if it fits (almost) as well. (theta, sol, stabilised, notes)."""
    notes: list[str] = []
    sw = np.sqrt(np.sum(np.abs(w * sig) ** 2))
    err_unstable = np.sqrt(2.0 * sol.cost) / sw
    best = None
    for label, start in (("nonlinear", theta), ("SK", theta_sk)):
        roots = _reflect(np.roots(_split(start, n)[1]), min_damping)
        den0 = np.real(np.poly(roots))
        b0 = _numerator_for(den0, V, sig, w, n)
        try:
            th, sol_st = _stable_ls(b0, _factor_params(roots, min_damping), V, p, sig, w, n, max_nfev, min_damping)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            notes.append(f"stabilised restart from the {label} poles failed: {exc}")
            continue
        err = np.sqrt(2.0 * sol_st.cost) / sw
        if not (np.isfinite(err) and np.all(np.isfinite(th))):
            notes.append(f"stabilised restart from the {label} poles diverged")
            continue
        if _acceptable(np.roots(_split(th, n)[1]), min_damping):
            if best is None or err < best[0]:
                best = (err, th, sol_st, label)
    if best is None:
        notes.append("stabilised restarts gave no stable model")
    elif best[0] <= (1.0 + stabilise_rtol) * err_unstable or best[0] <= _EXACT_FIT_FLOOR:
        notes.append(f"unstable fit (weighted rel. error {err_unstable:.3e}) replaced by a stable "
                     f"restart from the reflected {best[3]} poles (error {best[0]:.3e})")
        return best[1], best[2], True, notes
    else:
        notes.append(f"best stable restart (from the reflected {best[3]} poles) has weighted rel. "
                     f"error {best[0]:.3e} against {err_unstable:.3e} unstable: not accepted")
    return theta, sol, False, notes


def _report(theta: np.ndarray, sol: scipy.optimize.OptimizeResult, V: np.ndarray, f: np.ndarray, sig: np.ndarray,
            w: np.ndarray, n: int, wn: float, levy_cond: float, n_sk: int, stabilised: bool,
            notes: list[str]) -> RationalFit:
    """The :class:`RationalFit` of the final parameters (scaled variable p = s / wn)."""
    res, J = _residual_and_jacobian(theta, V, sig, w, n)
    num_p, den_p = _split(theta, n)
    P = (V @ num_p.astype(complex)) / (V @ den_p.astype(complex))
    err = np.abs(sig - P)
    with np.errstate(divide="ignore", invalid="ignore"):
        line_error = np.where(np.abs(sig) > 0.0, err / np.abs(sig), np.inf)
    powers = wn ** np.arange(0, n + 1)  # coefficient of s^i = (scaled coefficient) * wn^(n-i)
    poles = np.roots(den_p) * wn
    zeros = np.roots(num_p) * wn if np.any(num_p != 0.0) else np.array([], dtype=complex)
    return RationalFit(
        order=n, numerator=readonly(num_p * powers), denominator=readonly(den_p * powers),
        poles=readonly(poles.astype(complex)), zeros=readonly(np.asarray(zeros, dtype=complex)),
        fit_error=float(np.sqrt(np.sum(err**2) / np.sum(np.abs(sig) ** 2))),
        max_error=float(np.max(line_error)), line_error=readonly(line_error),
        stable=bool(np.all(poles.real < 0.0)), condition=float(np.linalg.cond(J)), levy_condition=levy_cond,
        band_hz=(float(f.min()), float(f.max())), n_lines=int(f.size), n_parameters=2 * n - 1, scale_rad_s=wn,
        numerator_scaled=readonly(num_p), denominator_scaled=readonly(den_p),
        weighted_cost=float(np.sum(res**2)), sk_iterations=n_sk,
        lm_iterations=int(sol.njev) if sol.njev is not None else int(sol.nfev), lm_nfev=int(sol.nfev),
        converged=bool(sol.status > 0), stabilised=stabilised, notes=tuple(notes),
    )
