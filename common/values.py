"""Typed values of FMU variables: one parser for every place a user gives one, one formatter.

A value reaches a variable from the command line (``--set Track.speed=2``), from an SSP file
(``<ssv:Real value="2"/>``), from a campaign spec or from Python. All of them go through
:func:`parse_value`, so the same text means the same thing everywhere:

* Float64 (FMI 2: Real): a finite decimal number (``2``, ``-1.5e-3``); ``nan`` and ``inf`` are
  refused.
* Int32 (Integer, Enumeration): an integer, or a number with no fractional part (``2``,
  ``2.0``); ``1.5`` is refused, not truncated. An Enumeration also takes the name of one of its
  items (``smooth`` for Track.track = 1) where the caller gives the items.
* Boolean: ``true``/``false`` in any case, or ``1``/``0``; anything else (``off``, ``no``,
  ``False `` with a space) is refused rather than guessed.
* String: any text.

A refusal is an :class:`~sprayboom.common.errors.InputError` that names the variable, the value and the
accepted forms.
"""

from __future__ import annotations

import math
import re
from numbers import Integral, Real
from typing import Any, Mapping

from sprayboom.common.errors import InputError

#: FMI 2 and FMI 3 type names to the four kinds of value this project knows.
_KINDS = {"Real": "Float64", "Float64": "Float64", "Float32": "Float64",
          "Integer": "Int32", "Int32": "Int32", "Enumeration": "Int32",
          "Boolean": "Boolean", "String": "String"}
_ACCEPTED = {
    "Float64": "a finite decimal number such as 2 or -1.5e-3",
    "Int32": "an integer such as 2 (a number with a fractional part is not truncated)",
    "Boolean": "true or false (any case), or 1 or 0",
    "String": "any text",
}
_INT32 = (-2**31, 2**31 - 1)
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def value_kind(type_name: str) -> str:
    """``"Float64"``, ``"Int32"``, ``"Boolean"`` or ``"String"`` for an FMI 2 or 3 type name."""
    try:
        return _KINDS[type_name]
    except KeyError:
        raise InputError(f"variables of type {type_name!r} cannot be given a value here") from None


def _refuse(where: str, value: Any, kind: str) -> InputError:
    return InputError(f"{where} = {value!r} is not a valid {kind} value: give {_ACCEPTED[kind]}")


def parse_value(value: Any, type_name: str, where: str, finite: bool = True,
                items: Mapping[str, int] | None = None) -> Any:
    """``value`` (text or a Python value) as the Python value of an FMU variable of ``type_name``.

    Parameters
    ----------
    value : str, bool, int or float
        Text as a user typed it (command line, SSP, spec file) or an already typed value.
    type_name : str
        The variable's FMI type ("Real", "Float64", "Integer", "Int32", "Enumeration",
        "Boolean", "String").
    where : str
        How to name the variable in a message, e.g. ``"Track.speed"``.
    finite : bool
        Refuse non-finite numbers (default). The FMU wrapper passes False for numbers given as
        numbers, so that the FMU itself judges them and logs why.
    items : mapping, optional
        An Enumeration's items by name: text naming one is its value.

    Returns
    -------
    float, int, bool or str

    Raises
    ------
    InputError
        naming ``where``, the value and the accepted forms.
    """
    kind = value_kind(type_name)
    if kind == "String":
        if isinstance(value, str):
            return value
        raise _refuse(where, value, kind)
    if kind == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, Integral) and int(value) in (0, 1):
            return bool(value)
        if isinstance(value, str):
            text = value.lower()
            if text in ("true", "1"):
                return True
            if text in ("false", "0"):
                return False
        raise _refuse(where, value, kind)
    if items and isinstance(value, str) and value.strip() in items:
        return int(items[value.strip()])
    number = _number(value)
    if number is None:
        if items:
            names = ", ".join(f"{n} ({v})" for n, v in items.items())
            raise InputError(f"{where} = {value!r} is not a valid Enumeration value: give an integer or one of "
                             f"the items {names}")
        raise _refuse(where, value, kind)
    if kind == "Float64":
        if isinstance(number, int):
            number = float(number)
        if finite and not math.isfinite(number):
            raise InputError(f"{where} = {value!r} is not a finite number")
        return number
    if isinstance(number, float):
        if not math.isfinite(number) or number != math.floor(number):
            raise _refuse(where, value, kind)
        number = int(number)
    if not _INT32[0] <= number <= _INT32[1]:
        raise InputError(f"{where} = {value!r} is outside the Int32 range {_INT32[0]}..{_INT32[1]}")
    return number


def _number(value: Any) -> int | float | None:
    """An int or float from a number or from decimal text; None for anything else (bools too)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if re.fullmatch(r"[+-]?\d+", text):
            return int(text)
        if _DECIMAL.fullmatch(text):
            return float(text)
        if text.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "-infinity"):
            return float(text)
    return None


def format_value(value: Any, type_name: str) -> str:
    """The text of a typed value as modelDescription.xml, SSP and TOML files write it:
    ``true``/``false``, an integer, the shortest round-trip decimal of a float, or the text."""
    kind = value_kind(type_name)
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Int32":
        return str(int(value))
    if kind == "Float64":
        return repr(float(value))
    return str(value)
