"""Weights of the mixed-sensitivity design: the band-stop S weight W(s), and the washout in
series with the accelerometers.

Units: frequencies in Hz are called ``f_*``/``*_hz``; angular frequencies [rad/s] are ``w``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from sprayboom.common.errors import SynthesisError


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
        raise SynthesisError(f"need 0 < f_low_hz < f_high_hz, got {f_low_hz!r}, {f_high_hz!r}")
    if not (0.0 < depth < 1.0):
        raise SynthesisError(f"depth must lie in (0, 1), got {depth!r}")
    if not (peak > 1.0) or not np.isfinite(peak):
        raise SynthesisError(f"peak must be a finite number > 1, got {peak!r}")
    if order not in (2, 4):
        raise SynthesisError(f"order must be 2 or 4, got {order!r}")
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



def washout_filter(corner_hz: float, order: int) -> ct.TransferFunction:
    """(s / (s + w))^order with w = 2 pi corner_hz; 1 for order 0."""
    if order < 0 or (order > 0 and not corner_hz > 0):
        raise SynthesisError(f"washout needs order >= 0 and corner_hz > 0, got {order}, {corner_hz}")
    h = ct.tf([1.0], [1.0])
    for _ in range(order):
        h = h * ct.tf([1.0, 0.0], [1.0, 2 * np.pi * corner_hz])
    return h
