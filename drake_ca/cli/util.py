"""Helpers shared by the CLI's subcommand modules."""

from __future__ import annotations

import json

import numpy as np

from drake_ca.core.errors import check_range


def parse_angles(spec: str) -> np.ndarray:
    """``"5:180:5"`` (start:stop:step, inclusive), ``"1:180"`` (step 1) or ``"10,20,30"``."""
    text = str(spec).strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
            start, stop = parts[0], parts[1]
            step = parts[2] if len(parts) == 3 else 1.0
            if step <= 0 or stop < start:
                raise ValueError
            angles = np.arange(start, stop + 1e-9 * max(1.0, abs(stop)), step)
        else:
            angles = np.array([float(p) for p in text.split(",")])
    except ValueError:
        raise ValueError(
            f"angles={spec!r} is not a valid spec; use START:STOP[:STEP] or a comma list, in (0, 180] deg"
        ) from None
    check_range("angle_deg", angles, 0.0, 180.0, low_open=True)
    return angles


def emit(args, payload: dict, text: str) -> None:
    """Print the JSON object with --json, else the human-readable text."""
    if getattr(args, "json", False):
        print(json.dumps(payload, default=_json_default))
    else:
        print(text)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


