"""The ``vehicles`` subcommand: the vehicle presets, each value with its source (docs/vehicles.md)."""

from __future__ import annotations

from drake_ca.cli.util import emit
from drake_ca.core.vehicles import PRESETS, VehiclePreset

COLUMNS = (  # (field, header, format)
    ("mass_kg", "mass_kg", "{:.3f}"),
    ("thrust_to_weight", "T/W", "{:.3f}"),
    ("motor_time_constant_s", "tau_s", "{:.3f}"),
    ("diameter_m", "diam_m", "{:.4f}"),
    ("collision_distance_m", "d_col_m", "{:.4f}"),
    ("cruise_speed_m_s", "cruise", "{:.2f}"),
    ("max_speed_m_s", "max_m_s", "{:.2f}"),
    ("max_tilt_deg", "tilt_deg", "{:.1f}"),
)
"""The table's numeric columns; a chosen (not published) value carries a ``*``."""


def _cell(p: VehiclePreset, name: str, fmt: str) -> str:
    return fmt.format(getattr(p, name)) + ("*" if name in p.chosen else " ")


def format_vehicles_table(presets) -> str:
    """One row per preset; ``*`` marks a value the project chose rather than a source published."""
    rows = [[p.name, *(_cell(p, name, fmt) for name, _, fmt in COLUMNS)] for p in presets]
    header = ["name", *(head + " " for _, head, _ in COLUMNS)]
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]

    def line(cells) -> str:
        name, *numbers = cells
        return " ".join([name.ljust(widths[0]), *(c.rjust(w) for c, w in zip(numbers, widths[1:], strict=True))])

    lines = [line(header) + " source"]
    lines += [line(row) + " " + p.source for row, p in zip(rows, presets, strict=True)]
    lines.append("* chosen, not published: `drake-ca vehicles --json` gives each value's source or "
                 "reason (docs/vehicles.md)")
    return "\n".join(lines)


def _cmd_vehicles(args) -> None:
    presets = list(PRESETS.values())
    emit(args, {"vehicles": [p.as_dict() for p in presets]}, format_vehicles_table(presets))


def add_vehicles_subcommands(sub) -> None:
    p = sub.add_parser("vehicles", help="the vehicle presets: parameters with units and their sources")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_vehicles)
