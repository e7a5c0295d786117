"""Graphviz pictures of the UAV and encounter diagrams.

``drake-ca diagram --out diagrams/`` writes ``uav.dot`` and ``encounter.dot``
(``GetGraphvizString``) and, when the ``dot`` binary exists, ``uav.svg`` / ``encounter.svg``.
The subcommand is registered by :func:`drake_ca.cli.simulate.add_simulate_subcommands`.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from drake_ca.core.atomic import atomic_path, write_text_atomic
from drake_ca.core.config import VehicleConfig
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.systems import ControllerGains, MakeUavDiagram
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.world import MakeEncounterDiagram


def _diagrams():
    import numpy as np


    vehicle = VehicleConfig()
    uav, _ = MakeUavDiagram(name="uav", vehicle=vehicle, gains=ControllerGains(),
                            initial_plan=straight_plan(np.zeros(2), np.array([16.67, 0.0])))
    enc, _ = MakeEncounterDiagram(policy=FixedManeuver(DC, 20.0))
    return {"uav": uav, "encounter": enc}


def write_diagrams(out_dir, *, max_depth: int = 1) -> list[Path]:
    """Write the ``.dot`` files (and ``.svg`` when ``dot`` is installed); return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dot = shutil.which("dot")
    written = []
    for name, diagram in _diagrams().items():
        path = write_text_atomic(out / f"{name}.dot", diagram.GetGraphvizString(max_depth=max_depth))
        written.append(path)
        if dot:
            svg = out / f"{name}.svg"
            with atomic_path(svg) as tmp:
                subprocess.run([dot, "-Tsvg", str(path), "-o", str(tmp)], check=True)
            written.append(svg)
    return written
