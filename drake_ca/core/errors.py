"""Input validation with messages that name the value and the allowed range."""

from __future__ import annotations

import math

import numpy as np


def check_finite(name: str, value) -> None:
    """Raise ValueError unless every element of ``value`` is finite."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r} is not finite; a finite number is required")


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
        left = "(" if low_open else "["
        right = ")" if high_open or math.isinf(high) else "]"
        hi = "inf" if math.isinf(high) else f"{high:g}"
        raise ValueError(f"{name}={bad:g} is outside the allowed range {left}{low:g}, {hi}{right}")
