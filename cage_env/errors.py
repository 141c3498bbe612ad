"""The one error type users see for bad input.

`InputError` is a `ValueError` so that Python callers can catch the usual
type; the command line turns it into exit code 2 and a short message.
"""
from __future__ import annotations

import math
from numbers import Real


class InputError(ValueError):
    """Bad user input. `field` names the offending input."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self):
        # rebuilt from both arguments: a worker process's InputError reaches the parent intact
        return type(self), (self.field, self.message)


def check_number(field: str, value, lo: float | None = None, hi: float | None = None,
                 unit: str = "", lo_open: bool = False, hi_open: bool = False) -> float:
    """Return `value` as a float, or raise InputError naming the field and the range.

    Booleans and non-numbers are refused (a bool is an int in Python, but a
    load of `True` newtons is a mistake, not an input).
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        try:
            if isinstance(value, str):
                value = float(value)
            else:
                raise TypeError
        except (TypeError, ValueError):
            raise InputError(field, f"expected a number, got {value!r}{_range_text(lo, hi, unit, lo_open, hi_open)}") from None
    value = float(value)
    if not math.isfinite(value):
        raise InputError(field, f"must be finite, got {value}{_range_text(lo, hi, unit, lo_open, hi_open)}")
    bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
    bad_hi = hi is not None and (value >= hi if hi_open else value > hi)
    if bad_lo or bad_hi:
        raise InputError(field, f"{value:g} {unit} is out of range{_range_text(lo, hi, unit, lo_open, hi_open)}".replace("  ", " "))
    return value


def _range_text(lo, hi, unit, lo_open, hi_open) -> str:
    if lo is None and hi is None:
        return ""
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    u = f" {unit}" if unit else ""
    return f"; allowed {left}{lo_s}, {hi_s}{right}{u}"
