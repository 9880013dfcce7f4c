"""SI units used by the variable tables, as exponents of the FMI base units, and their display units.

modelDescription.xml declares every unit a variable uses (FMI 2 and 3 UnitDefinitions); a table
that names a unit not listed here is refused by :mod:`sprayboom.fmubuild.variables`. Unit ``"1"`` marks a
dimensionless quantity (all exponents zero).

A variable chooses its display unit in its table (``display_unit = "mm"``); the unit must be one
of :data:`DISPLAY_UNITS` for the variable's unit. The UnitDefinitions then list, under each unit,
the display units its variables use, with FMI's conversion ``display = factor * value + offset``.
"""

import math

# unit name -> {base unit: exponent}
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "Hz": {"s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Pa/m": {"kg": 1, "m": -2, "s": -2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "Pa/s": {"kg": 1, "m": -1, "s": -3},
    "Pa/s2": {"kg": 1, "m": -1, "s": -4},
    "m3": {"m": 3},
    "m3/s": {"m": 3, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m2": {"kg": 1, "m": 3, "s": -2},
    "1/m": {"m": -1},
    "s2": {"s": 2},
    "1": {},
}

# unit name -> {display unit name: (factor, offset)}, display value = factor * value + offset
DISPLAY_UNITS: dict[str, dict[str, tuple[float, float]]] = {
    "Pa": {"bar": (1e-5, 0.0)},
    "m": {"mm": (1e3, 0.0)},
    "rad": {"deg": (180.0 / math.pi, 0.0)},
    "rad/s": {"deg/s": (180.0 / math.pi, 0.0)},
    "m/s": {"km/h": (3.6, 0.0), "mm/s": (1e3, 0.0)},
    "m3/s": {"l/min": (6e4, 0.0)},
}
