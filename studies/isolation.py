"""The isolation bound: what a perfect controller in the design band could give.

A controller that made S = 0 over the band of its sensitivity weight (0.3-4 Hz by default) and
left everything else as it is would remove the controller-off tip motion in that band and keep
the rest. Applied to the controller-off tip displacement (about its mean, after settling), the
bound on the tip RMS reduction is ``RMS(all) / RMS(outside the band)``, from the periodogram of
the whole record (no window: its lines are the record's own, and the record is long against
the band's lower edge). The fraction of the bound that a controller reaches is its reduction
divided by the bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sprayboom.studies.stability import SETTLE_S

SIDES = ("left", "right")


@dataclass(frozen=True)
class IsolationBound:
    """``per_tip`` (left, right) and ``both_tips`` (RMS over both tips) reduction bounds [-] for
    S = 0 over ``band_hz``."""

    band_hz: tuple[float, float]
    per_tip: tuple[float, float]
    both_tips: float

    def fraction(self, reduction_both_tips: float) -> float:
        """Share of the bound that a reduction reaches."""
        return float(reduction_both_tips / self.both_tips)


def isolation_bound(off: np.ndarray, band_hz: tuple[float, float], settle_s: float = SETTLE_S) -> IsolationBound:
    """The bound from a controller-off run (``time`` and ``BoomPlant.tip_<side>`` [m]).

    Parameters
    ----------
    off : the recorded controller-off run
    band_hz : the band where S would be zero [Hz]
    settle_s : start of the record used [s]
    """
    t = np.asarray(off["time"], dtype=float)
    after = t >= settle_s
    dt = float(np.median(np.diff(t)))
    totals, outside = [], []
    for side in SIDES:
        x = np.asarray(off[f"BoomPlant.tip_{side}"], dtype=float)[after]
        x = x - x.mean()
        power = np.abs(np.fft.rfft(x)) ** 2
        f = np.fft.rfftfreq(x.size, dt)
        keep = (f < band_hz[0]) | (f > band_hz[1])
        totals.append(float(power.sum()))
        outside.append(float(power[keep].sum()))
    per_tip = tuple(float(np.sqrt(a / b)) for a, b in zip(totals, outside))
    return IsolationBound((float(band_hz[0]), float(band_hz[1])), per_tip, float(np.sqrt(sum(totals) / sum(outside))))
