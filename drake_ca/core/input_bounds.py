"""Upper bounds of user inputs (docs/cli.md, "Input bounds").

Every numeric CLI option and file field is checked against one of these before any work starts, so no
input can make a run hang or grow memory without bound.
"""

from __future__ import annotations

from drake_ca.core.config import EncounterConfig

MAX_ANGLES = 3600
"""Most approach angles one command takes (a 0.05 deg grid over (0, 180])."""
MAX_EXTRA_SIM_TIME_S = 60.0
"""A simulation may run at most this long past the encounter's default end (t5 + 3 s)."""
TOLERANCE_FRACTION_OF_DCOL = 0.1
"""Search tolerances (r* bracket, ORCA bisection) must be below this fraction of d_col."""
MIN_TOLERANCE_M = 1e-6
"""Smallest search tolerance accepted (a micrometre; finer is below float resolution of r*)."""
MAX_WORKERS = 256
"""Most worker processes (or Dask workers) a command starts."""
MAX_POPULATION = 10_000
"""Largest training population."""
MAX_GENERATIONS = 10_000
"""Most training generations."""
MAX_GRID_POINTS = 10_001
"""Most offline-grid magnitudes per strategy (dV step 0.5 mm/s)."""
MAX_OPTIMIZER_EVALS = 10_000
"""Most NLopt evaluations per strategy."""
MAX_SAMPLES = 1_000_000
"""Most flyability samples per strategy."""
MAX_SEED = 2**63 - 1
"""Seeds are integers in [0, MAX_SEED] (numpy's default_rng takes any of them)."""
MAX_DIAGRAM_DEPTH = 100
"""Deepest Graphviz nesting asked of a diagram (the diagrams nest a few levels)."""
MAX_NETWORK_HIDDEN_NODES = 1000
"""Most hidden nodes a network file may hold (AGENT's ``max_hidden_nodes`` is capped too)."""
MAX_NETWORK_EDGES = 100_000
"""Most edge genes a network file may hold."""
MAX_INPUT_FILE_BYTES = 64 * 2**20
"""Largest JSON or TOML input file read (64 MiB)."""


def max_tolerance_m(config: EncounterConfig | None = None) -> float:
    """Largest search tolerance: ``TOLERANCE_FRACTION_OF_DCOL`` x d_col (0.142 m)."""
    config = EncounterConfig() if config is None else config
    return TOLERANCE_FRACTION_OF_DCOL * config.collision_distance_m
