"""AGENT hyperparameters: :class:`AgentConfig`, its TOML files and the mutation rates.

:class:`AgentConfig` holds every setting of a run (training/agent.toml; the TOML tables
only group the settings and are flattened by :func:`load_agent_config`), checked on
construction. :class:`MutationRates` holds the per-gene rates the controller adapts
(:func:`drake_ca.learning.agent_select.update_mutation_rates`).
:mod:`drake_ca.learning.agent` re-exports everything defined here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import InputError, check_choice, check_int, check_number, check_range
from drake_ca.core.family import FAMILIES
from drake_ca.core.input_bounds import (
    MAX_GENERATIONS,
    MAX_INPUT_FILE_BYTES,
    MAX_NETWORK_HIDDEN_NODES,
    MAX_POPULATION,
    MAX_SEED,
)
from drake_ca.core.required_range import SensorModel

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

RATE_NAMES = ("weight", "add_node", "add_edge", "activation")
OBJECTIVES = ("r_star", "r_req")
"""The training objectives (:attr:`AgentConfig.objective`)."""


@dataclass(frozen=True, kw_only=True)
class AgentConfig:
    """AGENT hyperparameters (training/agent.toml). Rates are per gene and per generation."""

    population: int = 100
    """Genomes per generation."""
    generations: int = 30
    """Generations evaluated, the initial one included."""
    seed: int = 0
    """Seed of the run's ``np.random.default_rng``."""
    weight_rate: float = 0.10
    """Initial probability that an edge's weight mutates."""
    weight_rate_bounds: tuple[float, float] = (0.01, 0.2)
    add_node_rate: float = 0.003
    """Initial probability that an enabled edge is split by a new hidden node."""
    add_node_rate_bounds: tuple[float, float] = (0.002, 0.05)
    add_edge_rate: float = 0.007
    """Initial probability that an absent (from, to) pair gets an edge (if acyclic)."""
    add_edge_rate_bounds: tuple[float, float] = (0.005, 0.1)
    activation_rate: float = 0.01
    """Initial probability that a hidden node switches to another activation."""
    activation_rate_bounds: tuple[float, float] = (0.01, 0.15)
    removal_factor: float = 0.8
    """Edge / node removal rates are this times the add-edge / add-node rates."""
    weight_nudge_probability: float = 0.9
    """A weight mutation is a Gaussian nudge with this probability, else a fresh uniform draw."""
    weight_nudge_std: float = 0.1
    """Standard deviation of the nudge (weights are clipped to [-1, 1])."""
    max_hidden_nodes: int = 20
    """No node is added to a genome that has this many hidden nodes."""
    crossover_probability: float = 0.85
    crossover_retries: int = 3
    """Crossovers tried before a child falls back to a copy of the fitter parent."""
    genomes_per_niche: int = 10
    """Niches = min(ceil(population / genomes_per_niche), max_niches)."""
    max_niches: int = 8
    node_distance_weight: float = 1.0
    """Weight of node-count differences (by node type) in the topology distance."""
    edge_distance_weight: float = 1.0
    """Weight of edge-count differences (by type pair) in the topology distance."""
    elite_fraction: float = 0.05
    """Fraction of the population (at least one) copied unchanged, best first."""
    goodness_floor: float = 0.01
    """Goodness of the worst genome in fitness sharing (the best has 1 + floor)."""
    tournament_entrants: int = 5
    tournament_winners: int = 2
    """Initial winners-to-entrants ratio = tournament_winners / tournament_entrants."""
    tournament_ratio_bounds: tuple[float, float] = (0.1, 0.6)
    max_tournament_entrants: int = 10
    diversity_target_per_genome: float = 1.0
    """Initial diversity target divided by (population - 1): the mean MST edge length."""
    diversity_gain: float = 1.0
    diversity_step_cap: float = 0.5
    """|log change| of the tournament ratio per generation is at most gain x cap."""
    improvement_window: int = 5
    """Generations over which the best's and the mean's improvements are compared."""
    mutation_gain: float = 1.0
    mutation_step_cap: float = 0.5
    """|log change| of every mutation rate per generation is at most gain x cap."""
    eval_chunk_size: int = 50
    """Genomes per evaluation task (fixed, so results do not depend on the worker count)."""
    eval_retries: int = 2
    """Resubmissions of a failed evaluation chunk before the run fails."""
    nonfinite_fitness: float = 1.0e6
    """Fitness given to a genome whose fitness came back NaN or infinite."""
    mean_range_weight: float = 0.03
    """Objective = R_min + this x mean r* over the training angles (0: the paper's R_min;
    training/agent_paper.toml).

    A small weight keeps R_min first and breaks its ties by how good the maneuver is at the
    other angles, which R_min alone does not see (docs/training.md).
    """

    objective: str = "r_star"
    """``"r_star"``: the paper's R_min (+ the tie-break above); ``"r_req"``: the robust range on
    the encounter distribution of the TOML's ``[sensor]`` table (``vc`` only;
    :mod:`drake_ca.learning.robust_fitness`)."""
    r_req_quantile: float = 1.0
    """With ``objective = "r_req"``: the share of each angle's draws its range must keep, in (0, 1]
    (1: every draw)."""

    def __post_init__(self) -> None:
        _check_types(self)
        check_choice("objective", self.objective, OBJECTIVES)
        check_range("r_req_quantile", self.r_req_quantile, 0.0, 1.0, low_open=True)
        check_range("population", self.population, 2, MAX_POPULATION)
        check_range("generations", self.generations, 1, MAX_GENERATIONS)
        check_range("seed", self.seed, 0, MAX_SEED)
        check_range("max_hidden_nodes", self.max_hidden_nodes, 0, MAX_NETWORK_HIDDEN_NODES)
        for name in ("crossover_retries", "eval_retries"):
            check_range(name, getattr(self, name), 0, 100)
        for name in ("genomes_per_niche", "max_niches", "improvement_window"):
            check_range(name, getattr(self, name), 1, MAX_POPULATION)
        for name in ("weight_nudge_std", "node_distance_weight", "edge_distance_weight",
                     "goodness_floor", "diversity_target_per_genome", "diversity_gain",
                     "diversity_step_cap", "mutation_gain", "mutation_step_cap"):
            check_range(name, getattr(self, name), 0.0, 1.0e6)
        check_range("nonfinite_fitness", self.nonfinite_fitness, 0.0, 1.0e12)
        check_range("tournament_entrants", self.tournament_entrants, 2, self.max_tournament_entrants)
        check_range("max_tournament_entrants", self.max_tournament_entrants, 2, MAX_POPULATION)
        check_range("mean_range_weight", self.mean_range_weight, 0.0, 1.0)
        for name in RATE_NAMES:
            lo, hi = getattr(self, f"{name}_rate_bounds")
            check_range(f"{name}_rate_bounds", [lo, hi], 0.0, 1.0)
            check_range(f"{name}_rate", getattr(self, f"{name}_rate"), lo, hi)
        for name in ("removal_factor", "weight_nudge_probability", "crossover_probability"):
            check_range(name, getattr(self, name), 0.0, 1.0)
        check_range("elite_fraction", self.elite_fraction, 0.0, 1.0, high_open=True)
        lo, hi = self.tournament_ratio_bounds
        check_range("tournament_ratio_bounds", [lo, hi], 0.0, 1.0, low_open=True)
        check_range("tournament_winners", self.tournament_winners, 1, self.tournament_entrants - 1)
        check_range("eval_chunk_size", self.eval_chunk_size, 1, MAX_POPULATION)

    @property
    def n_niches(self) -> int:
        """min(ceil(N / genomes_per_niche), max_niches)."""
        return min(math.ceil(self.population / self.genomes_per_niche), self.max_niches)

    @property
    def n_elites(self) -> int:
        """Genomes copied unchanged into the next generation."""
        return max(1, round(self.elite_fraction * self.population))

    def to_dict(self) -> dict:
        """JSON-ready field values."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> AgentConfig:
        """Build from flat field values (tuples may be lists); unknown keys are an error."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown AGENT settings {unknown}; allowed: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _check_types(config: AgentConfig) -> None:
    """Every field has its exact type: integers, numbers (not booleans or strings), pairs."""
    for f in fields(config):
        value = getattr(config, f.name)
        if f.type == "int":
            check_int(f.name, value, -math.inf, math.inf)
        elif f.type == "float":
            check_number(f.name, value)
        elif f.type.startswith("tuple"):
            if not isinstance(value, (tuple, list)) or len(value) != 2:
                raise InputError(f"{f.name}={value!r} is not a pair; a list of two numbers [lo, hi] is required")
            for v in value:
                check_number(f.name, v)


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


SENSOR_TABLE = "sensor"
"""The TOML table of the robust objective's encounter distribution (fields of
:class:`~drake_ca.core.required_range.SensorModel`: perturbations, speeds, draws and their seed)."""
ENCOUNTER_TABLE = "encounter"
"""The TOML table that sets the training encounter (fields of EncounterConfig or, with
``maneuver_family = "vc"``, VerticalEncounterConfig); every other table only groups AGENT
settings."""


def _read_toml(path: str | Path) -> dict:
    p = Path(path)
    if p.is_dir():
        raise InputError(f"config {str(p)!r} is a directory; an AGENT TOML file is required")
    if not p.is_file():
        raise InputError(f"config {str(p)!r} does not exist; an AGENT TOML file is required")
    if p.stat().st_size > MAX_INPUT_FILE_BYTES:
        raise InputError(f"config {str(p)!r} is larger than {MAX_INPUT_FILE_BYTES} bytes")
    try:
        with open(p, "rb") as fh:
            raw = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"config {str(p)!r} is not valid TOML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise InputError(f"config {str(p)!r} is nested too deeply") from None
    return raw


def _settings_table(path, name: str, cls_of, *, strings: bool) -> dict | None:
    """The ``[name]`` table of a TOML file (None when it has none), each key a field of
    ``cls_of(table)`` and each value a number (or, with ``strings``, a string): else a one-line
    error naming the key."""
    table = _read_toml(path).get(name)
    if table is None:
        return None
    if not isinstance(table, dict):
        raise InputError(f"{path}: {name} must be a table")
    cls = cls_of(table)
    allowed = sorted(f.name for f in fields(cls) if f.name != "vehicle")
    wrong = (dict, list, bool) if strings else (dict, list, bool, str)
    for key, value in table.items():
        if key not in allowed:
            raise InputError(f"{path}: [{name}] {key!r} is not a setting of {cls.__name__}; "
                             f"use one of {', '.join(allowed)}")
        if isinstance(value, wrong):
            raise InputError(f"{path}: [{name}] {key}={value!r} must be a number"
                             + (" or a string" if strings else ""))
    return table


def load_encounter_config(path: str | Path) -> EncounterConfig:
    """The training encounter of a TOML file's ``[encounter]`` table (the default
    EncounterConfig when it has none); an unknown key or bad value is a one-line error."""
    def family(table):
        name = table.get("maneuver_family", EncounterConfig().maneuver_family)
        return FAMILIES[name].config_class if name in FAMILIES else EncounterConfig

    table = _settings_table(path, ENCOUNTER_TABLE, family, strings=True) or {}
    try:
        return family(table)(**table)
    except TypeError as exc:  # a string where a number belongs
        raise InputError(f"{path}: [{ENCOUNTER_TABLE}] {exc}") from None


def load_sensor_model(path: str | Path) -> SensorModel | None:
    """The ``[sensor]`` table of a TOML file as a SensorModel (None when it has none); an unknown
    key or bad value is a one-line error."""
    table = _settings_table(path, SENSOR_TABLE, lambda _: SensorModel, strings=False)
    if table is None:
        return None
    for key in ("draws", "seed"):
        if key in table:
            check_int(f"[{SENSOR_TABLE}] {key}", table[key], 0, 2**63 - 1)
    return SensorModel(**table)


def load_agent_config(path: str | Path, **overrides) -> AgentConfig:
    """Read a TOML file (its tables are only grouping and are flattened, except
    ``[encounter]``: :func:`load_encounter_config`) plus overrides."""
    raw = _read_toml(path)
    flat: dict = {}
    for key, value in raw.items():
        if key in (ENCOUNTER_TABLE, SENSOR_TABLE):
            continue
        items = value.items() if isinstance(value, dict) else [(key, value)]
        for k, v in items:
            if k in flat:
                raise ValueError(f"{path}: setting {k!r} appears twice")
            if isinstance(v, dict):
                raise InputError(f"{path}: table {k!r} is nested too deeply; settings sit at the top "
                                 "or in one level of tables")
            flat[k] = v
    flat.update({k: v for k, v in overrides.items() if v is not None})
    return AgentConfig.from_dict(flat)


@dataclass(frozen=True, kw_only=True)
class MutationRates:
    """Current per-gene mutation rates (removal rates follow the add rates)."""

    weight: float
    add_node: float
    add_edge: float
    activation: float

    @classmethod
    def initial(cls, config: AgentConfig) -> MutationRates:
        """The rates the configuration starts with."""
        return cls(**{n: getattr(config, f"{n}_rate") for n in RATE_NAMES})
