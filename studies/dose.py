"""The spray deposit on the ground from the boom's horizontal motion, and how uniform it is.

Why: fore-aft and yaw motion of the boom changes each nozzle's ground speed, and a nozzle with
constant flow lays down flow / ground speed per metre of track, so the dose varies along the
track (DESIGN "Decisions": the longitudinal CV is the agronomic figure). This module turns a
co-simulation result into the deposit on a ground grid and its uniformity figures;
:mod:`sprayboom.reporting.dose` writes them.

The model
---------
Nozzles
    ``n = floor(W / s)`` nozzles every ``s`` = :attr:`DoseSettings.nozzle_spacing_m` (0.5 m),
    centred on the boom of width ``W = 2 (y_hinge + L_arm)`` (12 m with the plant's defaults):
    24 nozzles at ``y = +-0.25, +-0.75, ..., +-5.75`` m (y left positive), all with the same
    constant flow ``Q``.
Fore-aft position of a nozzle (ground frame moving with the mean travel, x forward)
    ``X(y, t) = x_frame - y psi_frame + d(y, t)``: the frame's surge and yaw (DESIGN section 4:
    yaw counter-clockwise, so the left side moves back for psi > 0), plus on the arms
    (``|y| > y_hinge``) the arm's fore-aft deflection from the frame line,
    ``d = sum_i defl_i phi_i(xi)`` with the tip-normalised cantilever shapes
    ``phi_i`` = :func:`sprayboom.plant.arm_modes.mode_shape` and ``xi = (|y| - y_hinge) / L_arm``.
    ``defl_i`` are the columns ``BoomPlant.defl{1,2}_{left,right}`` (the tip's deflection in
    mode i). **Approximation without them:** the whole deflection of the tip from the frame line,
    ``tip_left - (x_frame - (y_hinge + L_arm) psi_frame)`` (right: ``+``), is distributed with
    the first mode shape alone. (Today's plant models an arm as a rigid arm on a hinge spring,
    whose deflection is linear in xi; phi_1 lies below that line, by up to 0.16 of the tip's
    deflection at mid-arm.) Lateral motion of the nozzles (second order in the yaw angle) and the
    fan's rotation with the yaw are neglected.
Ground position and speed
    ``x_g(t) = v t + X(t)``, ground speed ``v + dX/dt``.
Deposit along the track
    Each time step deposits ``Q dt`` uniformly on the ground the nozzle travels over during
    that step (the positions are linear in time between samples; samples are refined so that no
    step moves a nozzle by more than one grid cell). So the deposit per metre is
    ``Q / |v + dX/dt|`` summed over every pass of the nozzle over that ground: where the nozzle
    moves backward (``v + dX/dt < 0``) it passes the same ground again and adds to it, and no
    speed is ever divided by. This is then spread over the footprint's depth.
Static pattern (per nozzle, across the track)
    Triangular, of base ``w = 2 h tan(alpha / 2)`` (1.43 m at h = 0.5 m, alpha = 110 deg): the
    standard tapered flat fan is designed for overlapped use, and its patternator distribution
    falls off roughly linearly from the centre to the edges of the fan; the triangle is the usual
    idealisation of it (a measured pattern would replace it). The full theoretical fan width is
    used (no contraction of the sheet is modelled).
Footprint depth (along the track)
    A flat fan's sheet is thin: a box of depth ``2 h tan(beta / 2)`` with the sheet's thickness
    angle beta = :attr:`DoseSettings.depth_angle_deg` = 10 deg (assumption: the sheet of a
    flat fan is a few degrees to about ten degrees thick near the nozzle), 8.7 cm at 0.5 m. It
    smooths wavelengths shorter than itself only (a 1.5 Hz motion at 5 km/h has a 0.93 m
    wavelength). 0 gives a line footprint.
Boom ends
    The neighbouring pass, driven the other way 12 m beside this one, lays its edge next to
    ours; it is taken to lay the mirror image of ours, so the part of a tip nozzle's pattern
    that falls beyond ``+-W/2`` is folded back at ``+-W/2``. (So every lane, tip lanes included,
    gets the same static overlap as an inner one, and a tip lane's dose variation is its own.)
Ground grid
    ``dx`` = :attr:`DoseSettings.dx_m` = 2 cm along the track; across it
    :attr:`DoseSettings.cells_per_lane` = 20 cells per lane (2.5 cm at 0.5 m spacing). Each cell
    gets the exact share of each nozzle's triangle over its width. Cells average the deposit,
    so a coarse grid understates the variation: across the track the static ripple's CV is
    6.59 % on 5 cm cells, 6.68 % on 2.5 cm and 6.70 % on 1.25 cm (a patternator's 10 cm grooves,
    ISO 5682-1, would read 6.30 %); along the track halving 2 cm changes the CV by about 0.3 %
    (tests/test_dose.py).
Lanes
    Lane j is nozzle j's strip ``y_j +- s/2`` of the boom's width.
First and last pass (edge effects excluded)
    The ground a nozzle could have sprayed before the record began, or will spray after it ends,
    has an incomplete deposit. Assuming the motion before and after the record stays within the
    fore-aft excursion seen in it, the ground from ``max_j max_t X_j + D/2`` (at the start) to
    ``v T + min_j min_t X_j - D/2`` (at the end, T the duration used) is complete; only the whole
    grid cells in between are evaluated. The first :attr:`DoseSettings.settle_s` seconds (5 s,
    the validation's settling time) are left out as well: the run starts from rest.

Metrics (:class:`DoseMetrics`; ratios to the intended dose ``D0 = Q / (v s)``)
-------------------------------------------------------------------------
- longitudinal CV per lane: std / mean along the track of the lane's deposit (averaged across
  the lane);
- ``cv_longitudinal``: the longitudinal CV over the whole boom width: the variance along the
  track about each lane's mean, pooled over all lanes, over the mean dose (the RMS of the lane
  CVs when the lanes' means are equal);
- ``cv_overall``: the CV of all cells of the evaluated area (longitudinal and transverse
  variation together);
- min and max of the cell dose as a ratio of D0 (cells of dx x dy: they depend on the grid);
- ``within_10``, ``within_20``: the share of the area within +-10 % and +-20 % of D0;
- the static pattern's transverse CV (:func:`static_pattern`) as the baseline, and the
  transverse CV of the deposit averaged along the track (equal to it for a boom at rest).

Analytic checks (tests/test_dose.py)
------------------------------------
A rigid fore-aft ``X = A sin(2 pi f t)`` gives ``D / D0 = 1 / (1 + eps cos phi)``,
``eps = 2 pi f A / v`` (phi the phase at which the nozzle passes), whose CV over the ground is
``sqrt((1 - eps^2)^(-1/2) - 1)`` (about ``eps / sqrt 2``). A yaw ``psi = Psi sin(2 pi f t)``
moves a nozzle at y by ``-y Psi sin``: the same with ``eps(y) = 2 pi f Psi |y| / v``, so the
lane CV grows linearly with the distance from the centre, ``CV ~ 2 pi f Psi |y| / (v sqrt 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import convolve1d

from sprayboom.common.checks import check_positive
from sprayboom.common.errors import StudyError
from sprayboom.plant.arm_modes import N_MODES, mode_shape
from sprayboom.plant.parameters import default_parameters
from sprayboom.studies.stability import SETTLE_S

#: Columns of a simulation result the deposit model needs.
REQUIRED_COLUMNS = ("time", "BoomPlant.x_frame", "BoomPlant.psi_frame", "BoomPlant.tip_left", "BoomPlant.tip_right")
#: The tips' modal deflections from the frame line [m]; used when all four are present.
DEFLECTION_COLUMNS = tuple(f"BoomPlant.defl{i}_{side}" for side in ("left", "right") for i in range(1, N_MODES + 1))
#: The outputs a validation run must record for the dose (the time comes with every result); add
#: :data:`DEFLECTION_COLUMNS` once the plant has them.
DOSE_COLUMNS = REQUIRED_COLUMNS[1:]


class DoseError(StudyError):
    """The dose cannot be computed: a missing column, a bad value or file; the message names it."""


def _plant_geometry() -> tuple[float, float]:
    p = default_parameters()
    return float(p["y_hinge"]), float(p["L_arm"])


@dataclass(frozen=True)
class DoseSettings:
    """The sprayer and the ground grid.

    Attributes
    ----------
    nozzle_spacing_m : nozzle spacing along the boom [m] (0.5 m: the common spacing of field
        sprayers, and the issue's)
    height_m : nozzle height above the target [m] (0.5 m: the usual setting for 110 deg fans at
        0.5 m spacing)
    fan_angle_deg : flat fan angle [deg] (110 deg)
    flow_l_min : flow of one nozzle [l/min] (1.2 l/min: an ISO 10625 size 03 nozzle at 3 bar;
        it only scales the dose in l/ha, not the ratios)
    depth_angle_deg : thickness angle of the fan sheet [deg], sets the footprint depth
        (assumption, see the module docstring); 0 for a line footprint
    dx_m : grid cell along the track [m]
    cells_per_lane : grid cells across one lane (dy = spacing / cells_per_lane)
    settle_s : start of the record left out [s] (the run starts from rest)
    y_hinge_m, arm_length_m : hinge position and arm length [m] (the plant's defaults)
    """

    nozzle_spacing_m: float = 0.5
    height_m: float = 0.5
    fan_angle_deg: float = 110.0
    flow_l_min: float = 1.2
    depth_angle_deg: float = 10.0
    dx_m: float = 0.02
    cells_per_lane: int = 20
    settle_s: float = SETTLE_S
    y_hinge_m: float = field(default_factory=lambda: _plant_geometry()[0])
    arm_length_m: float = field(default_factory=lambda: _plant_geometry()[1])

    def __post_init__(self) -> None:
        for name in ("nozzle_spacing_m", "height_m", "flow_l_min", "dx_m", "y_hinge_m", "arm_length_m"):
            check_positive(getattr(self, name), name, DoseError)
        if not 0 < self.fan_angle_deg < 180:
            raise DoseError(f"fan_angle_deg must be between 0 and 180 degrees, got {self.fan_angle_deg!r}")
        if not 0 <= self.depth_angle_deg < 180:
            raise DoseError(f"depth_angle_deg must be in [0, 180) degrees, got {self.depth_angle_deg!r}")
        if isinstance(self.cells_per_lane, bool) or not isinstance(self.cells_per_lane, int) or self.cells_per_lane < 1:
            raise DoseError(f"cells_per_lane must be an integer >= 1, got {self.cells_per_lane!r}")
        if not self.settle_s >= 0:
            raise DoseError(f"settle_s must be >= 0 [s], got {self.settle_s!r}")
        if self.n_nozzles < 1:
            raise DoseError(f"nozzle spacing {self.nozzle_spacing_m} m is wider than the boom "
                            f"({2 * (self.y_hinge_m + self.arm_length_m):g} m)")
        if self.footprint_width_m / 2 > self.boom_width_m:
            raise DoseError(f"the fan's footprint ({self.footprint_width_m:.3g} m wide at {self.height_m} m height) is "
                            f"more than twice the sprayed width ({self.boom_width_m:g} m)")

    @property
    def n_nozzles(self) -> int:
        return int(math.floor(2 * (self.y_hinge_m + self.arm_length_m) / self.nozzle_spacing_m + 1e-9))

    @property
    def boom_width_m(self) -> float:
        """The sprayed width: n nozzles times the spacing [m]."""
        return self.n_nozzles * self.nozzle_spacing_m

    @property
    def footprint_width_m(self) -> float:
        """Width of one fan's pattern on the target, ``2 h tan(alpha / 2)`` [m]."""
        return 2 * self.height_m * math.tan(math.radians(self.fan_angle_deg) / 2)

    @property
    def footprint_depth_m(self) -> float:
        """Depth of one fan's footprint along the track, ``2 h tan(beta / 2)`` [m]."""
        return 2 * self.height_m * math.tan(math.radians(self.depth_angle_deg) / 2)

    @property
    def dy_m(self) -> float:
        return self.nozzle_spacing_m / self.cells_per_lane

    def nozzle_positions(self) -> np.ndarray:
        """Lateral nozzle positions y [m], right (negative) to left, centred on the boom."""
        return (np.arange(self.n_nozzles) + 0.5) * self.nozzle_spacing_m - self.boom_width_m / 2

    def intended_dose_l_m2(self, speed_m_s: float) -> float:
        """``D0 = Q / (v s)`` [l/m^2] (times 1e4 for l/ha)."""
        return self.flow_l_min / 60.0 / (speed_m_s * self.nozzle_spacing_m)


# ------------------------------------------------------------------ across the track

def _triangle_cdf(u: np.ndarray, half_width: float) -> np.ndarray:
    """CDF of the triangular density of half-width ``a`` centred on 0."""
    a = half_width
    u = np.clip(u, -a, a)
    return np.where(u < 0, (u + a) ** 2 / (2 * a * a), 1 - (a - u) ** 2 / (2 * a * a))


def transverse_weights(settings: DoseSettings) -> tuple[np.ndarray, np.ndarray]:
    """Share of each nozzle's flow landing in each cell across the track.

    Returns
    -------
    y_edges : cell edges across the boom [m], from ``-W/2`` to ``W/2``
    weights : (nozzles, cells); each row sums to 1 (the part beyond ``+-W/2`` folded back)
    """
    edges = np.linspace(-settings.boom_width_m / 2, settings.boom_width_m / 2,
                        settings.n_nozzles * settings.cells_per_lane + 1)
    half, width = settings.footprint_width_m / 2, settings.boom_width_m
    u = edges[None, :] - settings.nozzle_positions()[:, None]
    direct = np.diff(_triangle_cdf(u, half), axis=1)
    # the mirror images at +W/2 and -W/2: ground y beyond the end lands at +-W - y
    folded_left = -np.diff(_triangle_cdf(width - edges[None, :] - settings.nozzle_positions()[:, None], half), axis=1)
    folded_right = -np.diff(_triangle_cdf(-width - edges[None, :] - settings.nozzle_positions()[:, None], half), axis=1)
    return edges, direct + folded_left + folded_right


@dataclass(frozen=True)
class StaticPattern:
    """The deposit of the boom at rest across the track (the transverse baseline).

    Attributes
    ----------
    y_edges : cell edges [m]
    ratio : dose of each cell / intended dose [1]
    cv : transverse CV of ``ratio`` [1]
    """

    y_edges: np.ndarray
    ratio: np.ndarray
    cv: float


def static_pattern(settings: DoseSettings) -> StaticPattern:
    """The static transverse pattern: the sum of the nozzles' patterns, as a ratio to D0."""
    edges, weights = transverse_weights(settings)
    ratio = weights.sum(axis=0) * settings.nozzle_spacing_m / settings.dy_m
    return StaticPattern(edges, ratio, float(np.std(ratio) / np.mean(ratio)))


# ------------------------------------------------------------------ the nozzles' motion

def read_result(path: str | Path) -> np.ndarray:
    """A result CSV of ``sprayboom simulate`` (fmpy's format) as a structured array."""
    from fmpy.util import read_csv

    path = Path(path)
    if not path.is_file():
        raise DoseError(f"result file {path} does not exist")
    try:
        return read_csv(str(path))
    except Exception as exc:  # fmpy/numpy raise plain exceptions for malformed CSV
        raise DoseError(f"result file {path} is not a CSV result with a header row: {exc}") from exc


def _column(result: np.ndarray, name: str, source: str) -> np.ndarray:
    values = np.asarray(result[name], dtype=float)
    if values.ndim != 1 or not np.all(np.isfinite(values)):
        raise DoseError(f"{source}: column {name!r} must hold one finite number per row")
    return values


def check_columns(result: np.ndarray, source: str = "result") -> bool:
    """Check that ``result`` has the columns the dose needs; True if it has the deflections.

    Raises
    ------
    DoseError
        naming the first missing column (or the missing deflection columns, which come as a set)
    """
    names = result.dtype.names or ()
    for name in REQUIRED_COLUMNS:
        if name not in names:
            raise DoseError(f"{source} has no column {name!r} (the dose needs {', '.join(REQUIRED_COLUMNS)})")
    present = [n for n in DEFLECTION_COLUMNS if n in names]
    if present and len(present) < len(DEFLECTION_COLUMNS):
        missing = [n for n in DEFLECTION_COLUMNS if n not in names]
        raise DoseError(f"{source} has {', '.join(present)} but no column {missing[0]!r} "
                        f"(the deflection columns are used as a set of {len(DEFLECTION_COLUMNS)})")
    return bool(present)


def nozzle_motion(result: np.ndarray, settings: DoseSettings,
                  source: str = "result") -> tuple[np.ndarray, np.ndarray, bool]:
    """Fore-aft position of every nozzle in the frame moving with the mean travel.

    Returns
    -------
    time : [s], the record after the settling time
    x : (time, nozzles) fore-aft positions [m]
    modal : True if the deflection columns were used (else the first-mode approximation)
    """
    modal = check_columns(result, source)
    t = _column(result, "time", source)
    keep = t >= t[0] + settings.settle_s if t.size else np.zeros(0, bool)
    t = t[keep]
    if t.size < 2:
        raise DoseError(f"{source}: fewer than 2 rows after the settling time of {settings.settle_s:g} s")
    if np.any(np.diff(t) <= 0):
        raise DoseError(f"{source}: the time column must increase")
    col = {n: _column(result, n, source)[keep] for n in REQUIRED_COLUMNS[1:] + (DEFLECTION_COLUMNS if modal else ())}
    y = settings.nozzle_positions()
    x = col["BoomPlant.x_frame"][:, None] - y[None, :] * col["BoomPlant.psi_frame"][:, None]
    r_tip = settings.y_hinge_m + settings.arm_length_m
    for side, sign in (("left", 1.0), ("right", -1.0)):
        on_arm = np.flatnonzero(sign * y > settings.y_hinge_m)
        xi = np.clip((np.abs(y[on_arm]) - settings.y_hinge_m) / settings.arm_length_m, 0.0, 1.0)
        if modal:
            deflection = sum(col[f"BoomPlant.defl{i}_{side}"][:, None] * mode_shape(i, xi)[None, :]
                             for i in range(1, N_MODES + 1))
        else:
            frame_line = col["BoomPlant.x_frame"] - sign * r_tip * col["BoomPlant.psi_frame"]
            deflection = (col[f"BoomPlant.tip_{side}"] - frame_line)[:, None] * mode_shape(1, xi)[None, :]
        x[:, on_arm] += deflection
    return t, x, modal


# ------------------------------------------------------------------ along the track

def _deposit_along(t: np.ndarray, ground: np.ndarray, flow: float, x0: float, dx: float, n_cells: int) -> np.ndarray:
    """Volume [l] per cell along the track laid by each nozzle, from its ground positions.

    Between samples a nozzle moves linearly; each step's volume ``flow dt`` goes uniformly onto
    the ground it crosses in that step (at most two cells: the caller refines the steps).
    """
    n_nozzles = ground.shape[1]
    mass = np.broadcast_to((flow * np.diff(t))[:, None], (t.size - 1, n_nozzles))
    lo = np.minimum(ground[:-1], ground[1:])
    length = np.abs(np.diff(ground, axis=0))
    cell = np.floor((lo - x0) / dx).astype(np.int64)
    boundary = x0 + (cell + 1) * dx
    with np.errstate(divide="ignore", invalid="ignore"):
        first = np.where(length > 0, np.clip((boundary - lo) / length, 0.0, 1.0), 1.0)
    offset = np.arange(n_nozzles)[None, :] * n_cells
    out = np.bincount((cell + offset).ravel(), (mass * first).ravel(), n_nozzles * n_cells)
    out += np.bincount((np.minimum(cell + 1, n_cells - 1) + offset).ravel(), (mass * (1 - first)).ravel(),
                       n_nozzles * n_cells)
    return out.reshape(n_nozzles, n_cells)


def _depth_kernel(depth: float, dx: float) -> np.ndarray:
    """A box of ``depth`` on the grid (cell-overlap weights, sum 1); [1] for a line footprint."""
    if depth <= 0:
        return np.ones(1)
    half_cells = int(math.ceil(depth / 2 / dx + 0.5))
    centres = np.arange(-half_cells, half_cells + 1) * dx
    overlap = np.clip(np.minimum(centres + dx / 2, depth / 2) - np.maximum(centres - dx / 2, -depth / 2), 0, None)
    return overlap / overlap.sum()


@dataclass(frozen=True)
class Deposit:
    """The deposit over the evaluated ground.

    Attributes
    ----------
    x_edges : cell edges along the track [m], ground frame (0: the boom centre's mean position
        at the start of the evaluated record)
    y_edges : cell edges across the boom [m], left positive
    ratio : (y cells, x cells) dose / intended dose [1], evaluated ground only
    lane_y_m : lane centres (nozzle positions) [m]
    speed_m_s : forward speed [m/s]
    intended_l_ha : intended dose D0 [l/ha]
    modal : True if the deflection columns were used, False for the first-mode approximation
    duration_s : length of the record used [s]
    """

    x_edges: np.ndarray
    y_edges: np.ndarray
    ratio: np.ndarray
    lane_y_m: np.ndarray
    speed_m_s: float
    intended_l_ha: float
    modal: bool
    duration_s: float

    def lanes(self) -> np.ndarray:
        """(lanes, x cells): each lane's dose ratio averaged across the lane."""
        n = self.lane_y_m.size
        return self.ratio.reshape(n, self.ratio.shape[0] // n, -1).mean(axis=1)


def deposit(result: np.ndarray, speed_m_s: float, settings: DoseSettings | None = None,
            source: str = "result") -> Deposit:
    """The deposit on the ground of a simulation result at forward speed ``speed_m_s`` [m/s].

    Parameters
    ----------
    result : structured array with :data:`REQUIRED_COLUMNS` (and optionally
        :data:`DEFLECTION_COLUMNS`) [s, m, rad]
    speed_m_s : forward speed of the run [m/s] (the Track's ``speed``; checked against
        ``Track.distance`` when the result has it)
    settings : the sprayer and the grid
    source : what to call the result in error messages (its file name)
    """
    settings = settings or DoseSettings()
    check_positive(speed_m_s, "the speed [m/s]", DoseError)
    t, x, modal = nozzle_motion(result, settings, source)
    _check_speed(result, speed_m_s, source)
    t = t - t[0]
    ground = speed_m_s * t[:, None] + x
    dx, depth = settings.dx_m, settings.footprint_depth_m
    # refine the steps so that no nozzle crosses more than one cell boundary per step
    refine = int(math.ceil(np.abs(np.diff(ground, axis=0)).max() / dx * (1 + 1e-9)))
    if refine > 1:
        fine = np.interp(np.arange((t.size - 1) * refine + 1) / refine, np.arange(t.size), t)
        ground = np.column_stack([np.interp(fine, t, g) for g in ground.T])
        t = fine
    kernel = _depth_kernel(depth, dx)
    pad = (kernel.size // 2 + 2) * dx
    x0 = math.floor((ground.min() - pad) / dx) * dx
    n_cells = int(math.ceil((ground.max() + pad - x0) / dx))
    along = _deposit_along(t, ground, settings.flow_l_min / 60.0, x0, dx, n_cells)
    along = convolve1d(along, kernel[::-1], axis=1, mode="constant")
    # complete ground only: not reachable before the record began or after it ended
    start, end = x.max() + depth / 2, speed_m_s * t[-1] + x.min() - depth / 2
    first, last = int(math.ceil((start - x0) / dx - 1e-9)), int(math.floor((end - x0) / dx + 1e-9))
    if last - first < 2:
        raise DoseError(f"{source}: the record ({t[-1]:.3g} s after settling) is too short for a complete deposit "
                        f"at {speed_m_s:g} m/s")
    y_edges, weights = transverse_weights(settings)
    d0 = settings.intended_dose_l_m2(speed_m_s)
    ratio = weights.T @ along[:, first:last] / (dx * settings.dy_m * d0)
    return Deposit(x0 + dx * np.arange(first, last + 1), y_edges, ratio, settings.nozzle_positions(),
                   float(speed_m_s), d0 * 1e4, modal, float(t[-1]))


def _check_speed(result: np.ndarray, speed_m_s: float, source: str) -> None:
    """A speed that disagrees with the result's own ``Track.distance`` is the usual mistake."""
    if "Track.distance" not in (result.dtype.names or ()):
        return
    rate = np.diff(np.asarray(result["Track.distance"], float)) / np.diff(np.asarray(result["time"], float))
    run_speed = float(np.median(rate)) if rate.size else speed_m_s
    if abs(run_speed - speed_m_s) > 0.01 * speed_m_s:
        raise DoseError(f"{source}: --speed {speed_m_s:g} m/s, but the run's Track.distance advances at "
                        f"{run_speed:.4g} m/s")


# ------------------------------------------------------------------ metrics

def _cv(values: np.ndarray) -> float:
    return float(np.std(values) / np.mean(values))


@dataclass(frozen=True)
class DoseMetrics:
    """Uniformity of a deposit; ratios to the intended dose, CVs and shares as fractions.

    Attributes
    ----------
    cv_longitudinal : longitudinal CV pooled over all lanes [1]
    cv_overall : CV over all cells of the evaluated area [1]
    min_ratio, max_ratio : smallest and largest cell dose / intended dose [1]
    within_10, within_20 : share of the area within +-10 % / +-20 % of the intended dose [1]
    cv_lanes : longitudinal CV of each lane, right to left [1]
    lane_y_m : lane centres [m]
    cv_transverse : transverse CV of the deposit averaged along the track [1]
    cv_transverse_static : the static pattern's transverse CV (the baseline) [1]
    mean_ratio : mean dose / intended dose over the area [1] (1 when the flow is conserved)
    evaluated_m : length of the evaluated ground [m]
    """

    cv_longitudinal: float
    cv_overall: float
    min_ratio: float
    max_ratio: float
    within_10: float
    within_20: float
    cv_lanes: tuple[float, ...]
    lane_y_m: tuple[float, ...]
    cv_transverse: float
    cv_transverse_static: float
    mean_ratio: float
    evaluated_m: float


def dose_metrics(dep: Deposit, settings: DoseSettings | None = None) -> DoseMetrics:
    """The uniformity figures of a deposit (see the module docstring for the definitions)."""
    settings = settings or DoseSettings()
    lanes = dep.lanes()
    pooled = math.sqrt(float(np.mean(np.var(lanes, axis=1)))) / float(np.mean(lanes))
    deviation = np.abs(dep.ratio - 1.0)
    return DoseMetrics(
        cv_longitudinal=pooled, cv_overall=_cv(dep.ratio), min_ratio=float(dep.ratio.min()),
        max_ratio=float(dep.ratio.max()), within_10=float(np.mean(deviation <= 0.1)),
        within_20=float(np.mean(deviation <= 0.2)), cv_lanes=tuple(_cv(lane) for lane in lanes),
        lane_y_m=tuple(float(y) for y in dep.lane_y_m), cv_transverse=_cv(dep.ratio.mean(axis=1)),
        cv_transverse_static=static_pattern(settings).cv, mean_ratio=float(dep.ratio.mean()),
        evaluated_m=float(dep.x_edges[-1] - dep.x_edges[0]))


@dataclass(frozen=True)
class DoseAnalysis:
    """The deposit of one run, its metrics and the settings it was computed with."""

    deposit: Deposit
    metrics: DoseMetrics
    settings: DoseSettings
    source: str


def analyse_dose(result: np.ndarray, speed_m_s: float, settings: DoseSettings | None = None,
                 source: str = "result") -> DoseAnalysis:
    """Deposit and metrics of one simulation result (the entry point of ``sprayboom dose``)."""
    settings = settings or DoseSettings()
    dep = deposit(result, speed_m_s, settings, source)
    return DoseAnalysis(dep, dose_metrics(dep, settings), settings, source)


@dataclass(frozen=True)
class DoseComparison:
    """The dose of a run with the controller off against on.

    Attributes
    ----------
    off, on : the metrics of both runs
    cv_reduction : off / on of the longitudinal CV [1] (2 = halved)
    """

    off: DoseMetrics
    on: DoseMetrics

    @property
    def cv_reduction(self) -> float:
        return self.off.cv_longitudinal / self.on.cv_longitudinal


def compare_dose(off: np.ndarray, on: np.ndarray, speed_m_s: float,
                 settings: DoseSettings | None = None) -> DoseComparison:
    """Dose metrics of two simulation results (controller off and on) at ``speed_m_s`` [m/s].

    ``off`` and ``on`` are structured arrays with :data:`REQUIRED_COLUMNS` (a validation run
    records them when :data:`DOSE_COLUMNS` are among its outputs).

    Returns
    -------
    DoseComparison
        both runs' :class:`DoseMetrics` and ``cv_reduction`` = off / on of the longitudinal CV
    """
    return DoseComparison(analyse_dose(off, speed_m_s, settings, "controller off").metrics,
                          analyse_dose(on, speed_m_s, settings, "controller on").metrics)


def help_text() -> str:
    """What ``sprayboom dose --help`` says about the columns and the model's approximations."""
    d = DoseSettings()
    return (f"RESULT.csv is a result of `sprayboom simulate` (fmpy's CSV format). Columns needed: "
            f"{', '.join(REQUIRED_COLUMNS)} [s, m, rad]. Optional: {', '.join(DEFLECTION_COLUMNS)} [m], the "
            f"tips' deflections in bending modes 1 and 2 from the frame line; without them the arm's deflection "
            f"(tip minus frame line) is distributed along the arm with the first mode shape alone (an "
            f"approximation). Triangular transverse pattern of width 2 h tan(angle/2), footprint depth "
            f"2 h tan({d.depth_angle_deg / 2:g} deg) along the track (a {d.depth_angle_deg:g} deg thick sheet); "
            f"flow {d.flow_l_min:g} l/min per nozzle; "
            f"ground grid {100 * d.dx_m:g} cm along the track, {d.cells_per_lane} cells per lane across it; "
            f"the tails beyond the boom's ends folded back (the neighbouring pass). The first {d.settle_s:g} s "
            f"(--settle) and the ground the first and last pass leave incomplete are left out.")


__all__ = ["DEFLECTION_COLUMNS", "DOSE_COLUMNS", "REQUIRED_COLUMNS", "Deposit", "DoseAnalysis", "DoseComparison",
           "DoseError", "DoseMetrics", "DoseSettings", "StaticPattern", "analyse_dose", "check_columns",
           "compare_dose", "deposit", "dose_metrics", "nozzle_motion", "read_result", "static_pattern",
           "transverse_weights"]
