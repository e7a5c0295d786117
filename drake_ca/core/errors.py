"""Input validation with messages that name the value and the allowed range.

Every check raises :class:`ValueError` (or its subclass :class:`InputError`) whose message
names the setting, the offending value (formatted as a plain number, never a numpy repr)
and the allowed range or type. The CLI prints such a message as one line and exits 2.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


class InputError(ValueError):
    """A bad user input (option, file or file field); the message says which and why."""


def _fmt(value) -> str:
    """A number as ``1.5``/``inf``/``nan``; anything else by its short repr."""
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (numbers.Real, np.floating)):
        return repr(float(value))
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}={_fmt(value)} is not a number") from None
    return arr


def check_finite(name: str, value) -> None:
    """Raise ValueError unless every element of ``value`` is finite."""
    arr = _as_float_array(name, value)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0] if arr.ndim else float(arr)
        raise InputError(f"{name}={bad:g} is not finite; a finite number is required")


def check_range(
    name: str,
    value,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """Raise ValueError unless every element of ``value`` lies in the given interval.

    Args:
        name: Name of the quantity, with its unit, used in the message.
        value: Scalar or array to check.
        low: Lower limit.
        high: Upper limit (may be ``math.inf``).
        low_open: Exclude ``low`` itself.
        high_open: Exclude ``high`` itself.
    """
    check_finite(name, value)
    arr = np.asarray(value, dtype=float)
    ok_low = arr > low if low_open else arr >= low
    ok_high = arr < high if high_open else arr <= high
    if not np.all(ok_low & ok_high):
        bad = arr[~(ok_low & ok_high)].ravel()[0] if arr.ndim else float(arr)
        raise InputError(f"{name}={bad:g} is outside the allowed range "
                         f"{interval(low, high, low_open=low_open, high_open=high_open)}")


def interval(low: float, high: float, *, low_open: bool = False, high_open: bool = False) -> str:
    """``[0, 5]``, ``(0, inf)`` ...: the interval as the messages print it."""
    left = "(" if low_open or math.isinf(low) else "["
    right = ")" if high_open or math.isinf(high) else "]"
    return f"{left}{_bound(low)}, {_bound(high)}{right}"


def _bound(x) -> str:
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"


def _required(kind: str, low, high, **kw) -> str:
    if math.isinf(low) and math.isinf(high):
        return f"{kind} is required"
    return f"{kind} in {interval(low, high, **kw)} is required"


def check_int(name: str, value, low: float, high: float) -> int:
    """An exact integer (bool is not one) in ``[low, high]``; returns it as ``int``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}={_fmt(value)} is not an integer; {_required('an integer', low, high)}")
    if not low <= int(value) <= high:
        raise InputError(f"{name}={int(value)} is outside the allowed range {interval(low, high)}")
    return int(value)


def check_number(name: str, value, low: float = -math.inf, high: float = math.inf, *,
                 low_open: bool = False, high_open: bool = False) -> float:
    """An exact JSON/TOML number (int or float, not bool or str) in the interval."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.number)):
        raise InputError(f"{name}={_fmt(value)} is not a number; "
                         f"{_required('a number', low, high, low_open=low_open, high_open=high_open)}")
    check_range(name, float(value), low, high, low_open=low_open, high_open=high_open)
    return float(value)


def check_type(name: str, value, kind: type | tuple[type, ...], what: str):
    """``value`` if it is an instance of ``kind`` (bool never counts as a number)."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        raise InputError(f"{name}={_fmt(value)} has the wrong type; {what} is required")
    return value


def check_choice(name: str, value, choices) -> None:
    """Raise unless ``value`` is one of ``choices``."""
    if value not in tuple(choices):
        raise InputError(f"{name}={_fmt(value)} is not allowed; use one of "
                         f"{', '.join(str(c) for c in choices)}")
