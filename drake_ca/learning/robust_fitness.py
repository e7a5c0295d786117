"""The robust training objective: R_req on the encounter distribution, not r* of one encounter.

:class:`RreqFitness` (``objective = "r_req"`` in an AGENT TOML, docs/training.md "The robust
objective") scores a ``vc`` genome by the range it needs on the distribution of
:class:`~drake_ca.core.required_range.SensorModel`: miss distances on both sides, unequal speeds
(10-16.67 m/s by default), near-parallel and overtaking geometry (angles from 1 deg, where the
faster UAV overtakes), position and velocity errors of each UAV's view, a world heading. Each
UAV decides from its own perturbed view; the separation is measured on the true motion
(:func:`drake_ca.core.required_range.draw_ranges`).

**Common random numbers.** The draws come from the sensor model's seed alone: every genome of
every generation meets the same draws, so two genomes differ in fitness only through what they
do, and a genome's fitness does not depend on the batch it is evaluated in (the elite copy and
resume rely on that).

**A scenario's required range** is the draw's smallest range r (bisection to
:attr:`RreqFitness.tolerance_m`) at which the true separation keeps d_col + the separation
margin. Per angle the fitness takes the ``quantile`` (1: every draw) of the draws' ranges at
the nominal closing speed (each draw's time to go x the cruise closing speed, plus latency and
sensor period), at least R_req's floor. Draws whose roles come out the same on both UAVs (the
role rule's, not the network's) and draws that neither view reads as a conflict at any range up
to the largest tried (the one-shot view) are left out, as in R_req; a draw in which a UAV maneuvers and
no range saves counts as the largest range tried (``r_max_m``, and near parallel at most
``max_time_to_go_s`` of closing): the network failed there.

**Value** = max over the angles of that range + ``mean_range_weight`` x its mean, rounded to
:data:`~drake_ca.learning.fitness.FITNESS_RESOLUTION_M`. The flyability veto stays: a genome
whose r* search (:class:`~drake_ca.learning.fitness.RminTieBreakFitness`, the paper's objective,
which stays the default) reaches the penalty at any training angle gets the penalty.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig, config_document
from drake_ca.core.detection import SearchConfig
from drake_ca.core.errors import InputError, check_range
from drake_ca.core.family import family_of
from drake_ca.core.network import NetworkBatch
from drake_ca.core.required_range import SensorModel, draw_ranges, nominal_closing_speed_m_s
from drake_ca.flyability.spec import FlyabilitySpec
from drake_ca.learning.fitness import (
    RminTieBreakFitness,
    provenance_document,
    quantise_m,
)

ROBUST_ANGLES_DEG = (1.0, 3.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0)
"""Angles of the robust objective: near parallel (1-5 deg) to head-on."""
TRAINING_SENSOR = SensorModel(draws=10)
"""The training distribution when an AGENT TOML has no ``[sensor]`` table: R_req's nominal
model (docs/safety.md) with 10 draws per angle."""
ROBUST_FITNESS_VERSION = 1
"""Version of what :class:`RreqFitness` computes (recorded in checkpoints; bump on change)."""


def scenario_ranges_m(draws, angles_deg, config: EncounterConfig, sensor: SensorModel):
    """(range (angles, draws) at the nominal closing speed, included (angles, draws)): each
    draw's required range as the objective counts it (module docstring)."""
    nominal = nominal_closing_speed_m_s(angles_deg, config)[:, None]
    t_go = np.where(draws.saved, draws.range_m, draws.upper_m) / draws.closing_m_s
    included = draws.coherent & (draws.saved | draws.active_at_max)
    return (t_go + sensor.latency_s + sensor.sensor_period_s) * nominal, included


def robust_range_m(draws, angles_deg, config: EncounterConfig, sensor: SensorModel, *, quantile: float) -> np.ndarray:
    """Per angle the ``quantile`` of the included draws' ranges (the next higher draw: 1 is the
    largest), at least R_req's floor; an angle without included draws is at the floor."""
    ranges, included = scenario_ranges_m(draws, angles_deg, config, sensor)
    floor = config.required_separation_m + config.separation_margin_m
    out = np.full(ranges.shape[0], floor)
    for i in range(ranges.shape[0]):
        kept = ranges[i][included[i]]
        if kept.size:
            out[i] = max(floor, float(np.quantile(kept, quantile, method="higher")))
    return out


@dataclass(frozen=True)
class RreqFitness:
    """Picklable fitness: list of ``vc`` genomes -> robust value per genome (m, module
    docstring), rounded to :data:`~drake_ca.learning.fitness.FITNESS_RESOLUTION_M`; deterministic, lower is better.

    Attributes:
        flyability: the veto's flyability spec (as :class:`RminTieBreakFitness`).
        angles_deg: angles of the robust objective.
        encounter: the ``vc`` encounter configuration.
        sensor: the draws (their number and seed) and the perturbations' sizes.
        quantile: the share of included draws each angle's range must keep, in (0, 1].
        mean_range_weight: weight of the mean over the angles (ties of the worst angle).
        veto_angles_deg: angles of the r* search that carries the flyability veto.
        search: r* search settings of the veto.
        tolerance_m: bisection tolerance of each draw's range.
        samples: time samples per separation.
        r_max_m: the largest range tried.
        max_time_to_go_s: per draw the largest range tried is also at most this time to go x
            its closing speed (near parallel, where ranges mean minutes of one-shot prediction).
    """

    flyability: str | FlyabilitySpec = "default"
    angles_deg: tuple = ROBUST_ANGLES_DEG
    encounter: EncounterConfig = field(default_factory=EncounterConfig)
    sensor: SensorModel = TRAINING_SENSOR
    quantile: float = 1.0
    mean_range_weight: float = 0.0
    veto_angles_deg: tuple = tuple(TRAINING_ANGLES_DEG.tolist())
    search: SearchConfig = field(default_factory=SearchConfig)
    tolerance_m: float = 0.02
    samples: int = 500
    r_max_m: float = 30.0
    max_time_to_go_s: float = 15.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "flyability", FlyabilitySpec.parse(self.flyability))
        if not family_of(self.encounter).has_required_range:
            raise InputError(f"objective='r_req' needs maneuver_family='vc' (R_req's family); "
                             f"this encounter is {self.encounter.maneuver_family!r}")
        check_range("r_req_quantile", self.quantile, 0.0, 1.0, low_open=True)
        check_range("mean_range_weight", self.mean_range_weight, 0.0, 1.0)
        check_range("robust angles_deg", np.asarray(self.angles_deg, dtype=float), 0.0, 180.0, low_open=True)
        check_range("r_max_m", self.r_max_m, 1.0, 1000.0)
        check_range("max_time_to_go_s", self.max_time_to_go_s, 0.1, 1000.0)

    def _veto(self) -> RminTieBreakFitness:
        return RminTieBreakFitness(flyability=self.flyability, angles_deg=self.veto_angles_deg,
                                   encounter=self.encounter, search=self.search)

    def robust_ranges(self, genome) -> np.ndarray:
        """Per angle of :attr:`angles_deg` the robust range of one genome (m, unrounded)."""
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):  # small matrices; the result must not depend on cores
            draws = draw_ranges(NetworkBatch([genome]), self.angles_deg, config=self.encounter, sensor=self.sensor,
                                tolerance_m=self.tolerance_m, r_max_m=self.r_max_m, samples=self.samples,
                                max_time_to_go_s=self.max_time_to_go_s)
        return robust_range_m(draws, np.asarray(self.angles_deg), self.encounter, self.sensor,
                              quantile=self.quantile)

    def objective(self, robust: np.ndarray) -> float:
        """max + mean_range_weight x mean of per-angle robust ranges, rounded."""
        return float(quantise_m(robust.max() + self.mean_range_weight * robust.mean()))

    def __call__(self, genomes) -> np.ndarray:
        if len(genomes) == 0:
            return np.zeros(0)
        veto = self._veto()
        r_min = veto.search_ranges(NetworkBatch(list(genomes))).r_min()
        penalty = self.encounter.penalty_range_m
        return np.array([penalty if r >= penalty else self.objective(self.robust_ranges(g))
                         for g, r in zip(genomes, r_min, strict=True)])

    def ranges(self, genome):
        """(R_min, per-angle r*) of one genome by the veto's r* search, for the run summary."""
        return self._veto().ranges(genome)

    @property
    def label(self) -> str:
        """What the values are, as ``best.json`` records it."""
        q = "every draw" if self.quantile == 1.0 else f"quantile {self.quantile:g}"
        return f"max robust range ({q}) + {self.mean_range_weight:g} x mean (m), minimised"

    def provenance(self) -> dict:
        """What the values mean, for the run's checkpoints (resume refuses another)."""
        return provenance_document(
            "RreqFitness: max over angles of the robust required range + mean_range_weight x mean (m)",
            ROBUST_FITNESS_VERSION, self,
            {"quantile": float(self.quantile), "mean_range_weight": float(self.mean_range_weight),
             "sensor": dataclasses.asdict(self.sensor), "encounter": config_document(self.encounter),
             "veto_angles_deg": [float(a) for a in self.veto_angles_deg], "search": dataclasses.asdict(self.search),
             "tolerance_m": self.tolerance_m, "samples": self.samples, "r_max_m": self.r_max_m,
             "max_time_to_go_s": self.max_time_to_go_s})


__all__ = ["ROBUST_ANGLES_DEG", "ROBUST_FITNESS_VERSION", "TRAINING_SENSOR", "RreqFitness", "robust_range_m",
           "scenario_ranges_m"]
