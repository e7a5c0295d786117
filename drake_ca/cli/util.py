"""Helpers shared by the CLI's subcommand modules: output, and input checks done up front.

Every handler checks all of its options (ranges, files, output folders) before it starts
any work, with the checks below; each raises :class:`drake_ca.core.errors.InputError`
(a ValueError) whose one-line message names the option and its allowed range or kind.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import InputError, check_int, check_range
from drake_ca.core.input_bounds import (
    MAX_ANGLES,
    MAX_SEED,
    MAX_WORKERS,
    MIN_TOLERANCE_M,
    max_tolerance_m,
)
from drake_ca.core.vehicle_choice import VehicleChoice, vehicle_choice
from drake_ca.core.vehicles import PRESETS
from drake_ca.flyability.spec import FlyabilitySpec


def parse_angles(spec: str, *, name: str = "angles") -> np.ndarray:
    """``"5:180:5"`` (start:stop:step, inclusive), ``"1:180"`` (step 1) or ``"10,20,30"``.

    At most :data:`~drake_ca.core.input_bounds.MAX_ANGLES` angles, each in (0, 180] deg; the count
    is checked before any array is made.
    """
    text = str(spec).strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
            start, stop = parts[0], parts[1]
            step = parts[2] if len(parts) == 3 else 1.0
            if not all(math.isfinite(p) for p in (start, stop, step)) or step <= 0 or stop < start:
                raise ValueError
            _check_angle_values(name, [start, stop])
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > MAX_ANGLES:
                raise InputError(f"{name}={spec!r} gives {count} angles; at most {MAX_ANGLES} are allowed "
                                 "(use a larger step)")
            angles = np.arange(start, stop + 1e-9 * max(1.0, abs(stop)), step)
        else:
            items = text.split(",")
            if len(items) > MAX_ANGLES:
                raise InputError(f"{name} lists {len(items)} angles; at most {MAX_ANGLES} are allowed")
            angles = np.array([float(p) for p in items])
    except InputError:
        raise
    except ValueError:
        raise InputError(
            f"{name}={_short(spec)} is not a valid spec; use START:STOP[:STEP] or a comma list, in (0, 180] deg"
        ) from None
    _check_angle_values(name, angles)
    return angles


def _check_angle_values(name: str, values) -> None:
    try:
        check_range("angle_deg", values, 0.0, 180.0, low_open=True)
    except ValueError as exc:
        raise InputError(f"{name}: {exc}") from None


def check_angles_subset(name: str, subset: np.ndarray, full: np.ndarray, full_name: str) -> None:
    """Every angle of ``subset`` must be one of ``full`` (within 1e-9 deg)."""
    for a in np.asarray(subset, dtype=float).ravel():
        if not np.any(np.abs(full - a) <= 1e-9):
            raise InputError(f"{name}: angle {a:g} deg is not one of {full_name} "
                             f"({_describe_angles(full)}); give a subset of {full_name}")


def _describe_angles(angles: np.ndarray) -> str:
    if angles.size <= 6:
        return ", ".join(f"{a:g}" for a in angles)
    return f"{angles.size} angles from {angles.min():g} to {angles.max():g}"


def check_tolerance(name: str, value: float, config: EncounterConfig | None = None,
                    *, low: float = MIN_TOLERANCE_M) -> float:
    """A search tolerance in [low, TOLERANCE_FRACTION_OF_DCOL x d_col] (m)."""
    check_range(f"{name} (m)", value, low, max_tolerance_m(config))
    return float(value)


def check_workers(name: str, value) -> int:
    """A worker count in [1, MAX_WORKERS]."""
    return check_int(name, value, 1, MAX_WORKERS)


def check_seed(name: str, value) -> int | None:
    """A seed in [0, MAX_SEED] (or None: no override)."""
    return None if value is None else check_int(name, value, 0, MAX_SEED)


def check_input_file(name: str, path, what: str = "file") -> Path:
    """``path`` must be an existing regular file; a directory is named as such."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{name}={str(p)!r} is a directory; {_a(what)} is required")
    if not p.exists():
        raise InputError(f"{name}={str(p)!r} does not exist; {_a(what)} is required")
    if not p.is_file():
        raise InputError(f"{name}={str(p)!r} is not a regular file; {_a(what)} is required")
    if not os.access(p, os.R_OK):
        raise InputError(f"{name}={str(p)!r} cannot be read (permission denied)")
    return p


def check_input_dir(name: str, path, what: str = "folder") -> Path:
    """``path`` must be an existing directory; a file is named as such."""
    p = Path(path)
    if p.is_file():
        raise InputError(f"{name}={str(p)!r} is a file; {_a(what)} is required")
    if not p.is_dir():
        raise InputError(f"{name}={str(p)!r} does not exist; {_a(what)} is required")
    return p


_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://\S+$|^[A-Za-z0-9.\-\[\]:]+:\d{1,5}$")


def check_scheduler_address(option: str, address) -> None:
    """A Dask scheduler address ``tcp://host:port`` (or ``host:port``)."""
    if address is not None and not _ADDRESS.match(str(address)):
        raise InputError(f"{option}={str(address)[:60]!r} is not a scheduler address; use tcp://HOST:PORT")


VEHICLE_HELP = (f"vehicle preset ({', '.join(PRESETS)}; default paper) or a TOML file with a "
                "[vehicle] table (docs/vehicles.md)")
"""The ``--vehicle`` option's help."""


def add_vehicle_option(parser) -> None:
    """Add ``--vehicle NAME|FILE.toml`` (default: the paper's vehicle) to a subcommand's parser."""
    parser.add_argument("--vehicle", default=None, help=VEHICLE_HELP)


def check_vehicle(args) -> VehicleChoice:
    """The vehicle of ``--vehicle`` (:func:`drake_ca.core.vehicle_choice.vehicle_choice`): one
    line on an unknown preset, a bad file, a value out of range or a vehicle that cannot hover."""
    return vehicle_choice(getattr(args, "vehicle", None))


FLYABILITY_HELP = ("default (= flat, the flatness controller's rotor-thrust predicate), "
                   "classifier (= model, the committed classifiers), none, or a models folder")
"""The ``--flyability`` values, for the options' help (docs/cli.md)."""


def check_flyability_spec(name: str, spec: str, *, load: bool = False) -> FlyabilitySpec:
    """The :class:`~drake_ca.flyability.spec.FlyabilitySpec` option ``name`` gives: a name
    (``default`` = ``flat``, ``flat``, ``classifier`` = ``model``, ``none``) or a models folder
    holding ``flyability_{dc,sc}.json`` (ModelFileError, one line naming the allowed values).

    With ``load`` the veto is loaded (and its model files checked) now, so a bad folder fails
    before any work starts rather than in a worker.
    """
    parsed = FlyabilitySpec.parse(spec, setting=name)
    if load:
        parsed.load()
    return parsed


def check_models_folder(name: str, path) -> FlyabilitySpec:
    """A flyability spec that names classifiers: a models folder, or ``classifier``/``model``
    (the committed ones); ``flat``, ``default`` and ``none`` are refused (one line)."""
    parsed = check_flyability_spec(name, path)
    if parsed.kind != "models":
        raise InputError(f"{name}={str(path)!r} names no classifiers; give a models folder written "
                         "by `drake-ca classifier fit`, or classifier (the committed ones)")
    return parsed


def _check_creatable(name: str, p: Path) -> None:
    """The first existing ancestor of ``p`` must be a writable directory."""
    for parent in p.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise InputError(f"{name}={str(p)!r} is under {str(parent)!r}, which is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError(f"{name}={str(p)!r} cannot be created: {str(parent)!r} is not writable")
            return


def check_output_dir(name: str, path) -> Path:
    """``path`` is a folder or can be made one (nothing is created here)."""
    if path is None or str(path) == "":
        raise InputError(f"{name} is empty; a folder path is required")
    p = Path(path)
    _check_name_lengths(name, p)
    if p.exists() or p.is_symlink():
        if not p.is_dir():
            raise InputError(f"{name}={str(p)!r} is a file; a folder is required")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InputError(f"{name}={str(p)!r} is not writable")
        return p
    _check_creatable(name, p)
    return p


def check_output_file(name: str, path) -> Path:
    """``path`` is a file that can be written (nothing is created here)."""
    if path is None or str(path) == "":
        raise InputError(f"{name} is empty; a file path is required")
    p = Path(path)
    _check_name_lengths(name, p)
    if p.is_dir():
        raise InputError(f"{name}={str(p)!r} is a directory; a file path is required")
    if p.exists():
        if not os.access(p, os.W_OK) or not os.access(p.parent, os.W_OK | os.X_OK):
            raise InputError(f"{name}={str(p)!r} is not writable")
        return p
    _check_creatable(name, p)
    return p


def _check_name_lengths(name: str, p: Path) -> None:
    if "\x00" in str(p):
        raise InputError(f"{name} contains a NUL character")
    for part in p.parts:
        # room for the atomic writer's temporary name (".NAME.tmpPID.SUFFIX")
        if len(os.fsencode(part)) > 200:
            raise InputError(f"{name}: the path component {part[:20]!r}... is longer than 200 bytes")


_TMP_NAME = re.compile(r"(^|/)\.([^/]+?)\.tmp\d+(\.[^/.]*)?$")


def real_name(path: str) -> str:
    """The file the atomic writer's temporary ``path`` stands for (else ``path``)."""
    m = _TMP_NAME.search(str(path))
    return str(path)[:m.start()] + m.group(1) + m.group(2) if m else str(path)


def describe_error(exc: BaseException) -> str:
    """One line for an exception: no temporary names, no tracebacks."""
    if isinstance(exc, MemoryError):
        return "out of memory; use a smaller input (fewer angles, samples or a smaller network)"
    if isinstance(exc, RecursionError):
        return "input nested too deeply (maximum recursion depth exceeded)"
    if isinstance(exc, OSError) and exc.strerror:
        where = f": {real_name(exc.filename)!r}" if exc.filename else ""
        return f"{exc.strerror}{where}"
    text = str(exc).strip()
    if isinstance(exc, KeyError) and text:
        text = f"missing key {text}"
    line = text.splitlines()[0] if text else type(exc).__name__
    line = re.sub(r"[^\s'\"]*/\.([^/\s'\"]+?)\.tmp\d+(\.[^/\s'\".]*)?", lambda m: real_name(m.group(0)), line)
    return line if len(line) <= 500 else line[:497] + "..."


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "...'"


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


def _a(what: str) -> str:
    return ("an " if what[:1].lower() in "aeiou" else "a ") + what
