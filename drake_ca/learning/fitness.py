"""The paper's training objective: R_min with its mean-r* tie-break (:class:`RminTieBreakFitness`).

The fitness of a genome is R_min + ``mean_range_weight`` x mean r*, rounded to
:data:`FITNESS_RESOLUTION_M`. R_min = max over the 36 training angles of r*_theta, from the
batched geometric search with the flyability veto (a :mod:`drake_ca.flyability.spec`; by
default the rotor-thrust predicate) vetoing maneuvers the controller cannot fly (docs/model.md,
Training objective). Lower is better; 400 m is the penalty. The robust objective on the
encounter distribution is :mod:`drake_ca.learning.robust_fitness`; the run that uses either is
:mod:`drake_ca.learning.training`.

Reproduction across machines: a fitness, R_min or mean r* agrees to
:data:`FITNESS_RESOLUTION_M` (docs/training.md, "Reproduction").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig, config_document
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.network import NetworkBatch
from drake_ca.flyability.spec import FlyabilitySpec

FITNESS_VERSION = 2
"""Version of what :class:`RminTieBreakFitness` computes. Bump it whenever a change to the
fitness code (the search, the veto, the objective) changes fitness values: checkpoints record
it and ``resume`` refuses a checkpoint of another version. 2: values rounded to
:data:`FITNESS_RESOLUTION_M`."""
FITNESS_DECIMALS = 9
FITNESS_RESOLUTION_M = 10.0**-FITNESS_DECIMALS
"""Resolution of every fitness value and of the recorded R_min and mean r* (m): 1e-9 m.

They are rounded to it where they enter selection and the run's files, so that they do not
carry the last bits that differ between machines. Those differences are about 1e-13 m at
R_min ~ 20 m (a few ulp: numpy's AVX-512, AVX2 and baseline code paths for exp, log, sin, ...
round differently; docs/training.md), 10,000 times below the resolution; the resolution is a
million times finer than the r* search's tolerance (1 mm) and than anything physical."""


def quantise_m(value):
    """``value`` (m, a number or an array) rounded to :data:`FITNESS_RESOLUTION_M`.

    ``np.round`` computes ``rint(x * 1e9) / 1e9``: three IEEE operations, each correctly
    rounded, so the result has the same bits on every machine for the same ``x``.
    """
    return np.round(value, FITNESS_DECIMALS)


@dataclass(frozen=True)
class RminTieBreakFitness:
    """Picklable fitness: list of genomes -> R_min + ``mean_range_weight`` x mean r* per
    genome (m), rounded to :data:`FITNESS_RESOLUTION_M`; deterministic.

    Attributes:
        flyability: a :class:`~drake_ca.flyability.spec.FlyabilitySpec` or its name
            (``"default"`` = ``"flat"``, ``"classifier"``, ``"none"`` or a models folder),
            parsed once, when the fitness is made (the attribute then holds the spec; loaded
            once per process).
        angles_deg: training angles.
        encounter: encounter configuration.
        search: r* search settings.
    """

    flyability: str | FlyabilitySpec = "default"
    angles_deg: tuple = tuple(TRAINING_ANGLES_DEG.tolist())
    encounter: EncounterConfig = field(default_factory=EncounterConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    mean_range_weight: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "flyability", FlyabilitySpec.parse(self.flyability))

    def search_ranges(self, policy):
        """The batched r* search of a batch policy at the training angles (a DetectionResult).

        One BLAS thread: the batched matrices are small (threads only add overhead), and the
        result then cannot depend on the machine's core count.
        """
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            return detection_ranges(
                policy,
                np.asarray(self.angles_deg),
                config=self.encounter,
                search=self.search,
                flyability=self.flyability.load(self.encounter),
            )

    def objective(self, result) -> np.ndarray:
        """R_min + mean_range_weight x mean r*, per policy of a search result, rounded to
        :data:`FITNESS_RESOLUTION_M` (the value selection compares and the files record)."""
        return quantise_m(result.r_min() + self.mean_range_weight * result.r_star_m.mean(axis=-1))

    @property
    def label(self) -> str:
        """What the values are, as ``best.json`` records it."""
        return f"R_min + {self.mean_range_weight:g} x mean r* (m), minimised"

    def provenance(self) -> dict:
        """What the values mean (:func:`fitness_provenance`), for the run's checkpoints."""
        return fitness_provenance(self)

    def __call__(self, genomes) -> np.ndarray:

        if len(genomes) == 0:
            return np.zeros(0)
        return self.objective(self.search_ranges(NetworkBatch(list(genomes))))

    def ranges(self, genome):
        """(R_min, per-angle r*) of one genome searched alone, unrounded, for reports
        (:func:`recorded_ranges` gives the numbers a run records)."""

        res = self.search_ranges(NetworkBatch([genome]))
        return float(res.r_min()[0]), res.r_star_m[0]


def flyability_sha256(spec) -> str:
    """The ``flyability_sha256`` a checkpoint records for ``spec`` (a spec or its name):
    :meth:`drake_ca.flyability.spec.FlyabilitySpec.sha256` (ModelFileError if its files are
    missing)."""
    return FlyabilitySpec.parse(spec).sha256()


RminFitness = RminTieBreakFitness
"""The former name (it computes more than R_min), kept for existing callers."""


def recorded_ranges(r_min_m: float, r_star_m) -> dict:
    """``r_min_m`` and ``mean_r_star_m`` as a run's summary records them (rounded to
    :data:`FITNESS_RESOLUTION_M`)."""
    return {
        "r_min_m": float(quantise_m(r_min_m)),
        "mean_r_star_m": float(quantise_m(np.mean(r_star_m))),
    }


def provenance_document(what: str, version: int, fitness, objective: dict) -> dict:
    """The provenance a checkpoint records for any objective: what it computes (``what``,
    rounded and minimised), its version, the veto's models, the angles and the objective's own
    settings (``resume`` compares them key by key, :mod:`drake_ca.learning.checkpoint`)."""
    return {
        "fitness": f"{what}, rounded to {FITNESS_RESOLUTION_M:g} m, minimised",
        "fitness_version": version,
        "flyability_sha256": flyability_sha256(fitness.flyability),
        "angles_deg": [float(a) for a in fitness.angles_deg],
        "objective": objective,
    }


def fitness_provenance(fitness: RminTieBreakFitness) -> dict:
    """What the fitness values of a run mean, recorded in every checkpoint (through
    :func:`drake_ca.learning.checkpoint.run_provenance`)."""
    return provenance_document(
        "RminTieBreakFitness: R_min + mean_range_weight x mean r* (m)", FITNESS_VERSION, fitness,
        {"mean_range_weight": float(fitness.mean_range_weight), "encounter": config_document(fitness.encounter),
         "search": dataclasses.asdict(fitness.search)})


__all__ = ["FITNESS_DECIMALS", "FITNESS_RESOLUTION_M", "FITNESS_VERSION", "RminFitness", "RminTieBreakFitness",
           "fitness_provenance", "flyability_sha256", "provenance_document", "quantise_m", "recorded_ranges"]
