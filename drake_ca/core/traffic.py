"""Traffic scenarios of n UAVs (issue 26): their geometry, pure numpy (docs/traffic.md).

Every UAV flies a straight nominal line at the cruise speed ``V``, all at one altitude; a
scenario is where each is at time 0 and its velocity (:class:`Scenario`). Three families:

* :func:`circle`: n UAVs equally spaced on a circle of radius R, each flying through the centre
  to the antipodal point. UAV k's course is ``2 pi k / n`` (UAV 0 flies along +x from
  ``(-R, 0)``), so every pair's closest approach is the centre, at ``R / V``, at zero distance;
  n = 2 is :func:`drake_ca.core.encounter.standard_encounter` at 180 deg and range 2R, bit for
  bit.
* :func:`streams`: two streams crossing at the origin at ``angle_deg``: stream A (the first
  ``ceil(n / 2)`` UAVs) along +x, stream B (the others) along the course ``angle_deg``, each
  stream's UAVs ``spacing_m`` apart along their line, the first ``lead_m`` before the crossing.
  The k-th UAV of each stream reaches the crossing at the same time (the worst case).
* :func:`random_traffic`: n UAVs in a square box of ``n / density`` km^2, each with a uniform
  origin in the box and a uniform course, its destination ``V T`` ahead also in the box
  (rejection sampling, seeded), origins at least d_col apart.

Bad input raises :class:`drake_ca.core.errors.InputError` (one line naming the setting): fewer
than 2 (or more than :data:`MAX_UAVS`) UAVs, neighbours on a circle closer than d_col, a stream
spacing below d_col, a density whose box is shorter than one flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.errors import InputError, check_int, check_range

MAX_UAVS = 64
"""Most UAVs of one scenario (each is a Drake UAV with its own pipeline)."""
SETTLE_S = 3.0
"""Flown past the nominal flight time (the maneuvers' braking, hold and return)."""
MAX_TRIES = 10_000
"""Rejection-sampling draws per UAV of :func:`random_traffic` before it gives up."""
SCENARIOS = ("circle", "streams", "random")


@dataclass(frozen=True)
class Scenario:
    """Where every UAV is at time 0 and how it flies (module docstring).

    ``positions`` and ``velocities`` are ``(n, 2)`` world x-y; ``flight_time_s`` is the nominal
    flight to the destinations, ``t_end_s`` the flown time (``flight_time_s + SETTLE_S``).
    """

    name: str
    positions: np.ndarray = field(repr=False)
    velocities: np.ndarray = field(repr=False)
    flight_time_s: float
    parameters: dict
    """The stated inputs (radius, spacing, density, box side, seed, ...), JSON-ready."""

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    @property
    def names(self) -> tuple:
        """The UAVs' names, ``u00``, ``u01``, ... (UAV k is row k)."""
        return tuple(f"u{k:02d}" for k in range(self.n))

    @property
    def t_end_s(self) -> float:
        return float(self.flight_time_s + SETTLE_S)

    def placements(self) -> dict:
        """``{name: (p0, v)}`` for :meth:`drake_ca.systems.world.WorldHandles.SetWorld`."""
        return {k: (self.positions[i].copy(), self.velocities[i].copy()) for i, k in enumerate(self.names)}


def check_uavs(n) -> int:
    """A UAV count in [2, :data:`MAX_UAVS`] (one line naming ``--uavs`` otherwise)."""
    return check_int("--uavs (UAVs)", n, 2, MAX_UAVS)


def circle(n: int, radius_m: float, *, speed_m_s: float, collision_distance_m: float) -> Scenario:
    """n UAVs on a circle of radius ``radius_m`` flying to their antipodal points (module docstring).

    Raises:
        InputError: n outside [2, MAX_UAVS], or neighbours closer than ``collision_distance_m``.
    """
    n = check_uavs(n)
    check_range("--radius (m)", radius_m, 0.0, 1e5, low_open=True)
    chord = 2.0 * radius_m * math.sin(math.pi / n)
    if chord < collision_distance_m:
        need = collision_distance_m / (2.0 * math.sin(math.pi / n))
        raise InputError(f"--radius (m)={radius_m:g} puts the {n} UAVs' neighbours {chord:.3g} m apart, closer "
                         f"than d_col = {collision_distance_m:g} m; use --radius >= {need:.4g}")
    course = 2.0 * np.pi * np.arange(n) / n
    u = np.stack([np.cos(course), np.sin(course)], axis=-1)
    return Scenario("circle", -float(radius_m) * u, float(speed_m_s) * u, 2.0 * radius_m / speed_m_s,
                    {"radius_m": float(radius_m), "neighbour_spacing_m": chord})


def streams(n: int, *, spacing_m: float, angle_deg: float = 90.0, lead_m: float = 60.0, speed_m_s: float,
            collision_distance_m: float) -> Scenario:
    """Two crossing streams (module docstring); the flight ends when the last UAV is ``lead_m`` past
    the crossing.

    Raises:
        InputError: n outside [2, MAX_UAVS], a spacing below ``collision_distance_m``, an angle
            outside (0, 180] deg or a lead below the spacing.
    """
    n = check_uavs(n)
    check_range("--spacing (m)", spacing_m, collision_distance_m, 1e4)
    check_range("--angle (deg)", angle_deg, 0.0, 180.0, low_open=True)
    check_range("--lead (m)", lead_m, spacing_m, 1e5)
    n_a = (n + 1) // 2
    theta = math.radians(angle_deg)
    rows_p, rows_v = [], []
    for stream, count in ((np.array([1.0, 0.0]), n_a), (np.array([math.cos(theta), math.sin(theta)]), n - n_a)):
        for k in range(count):
            rows_p.append(-(lead_m + k * spacing_m) * stream)
            rows_v.append(speed_m_s * stream)
    last = lead_m + (n_a - 1) * spacing_m
    return Scenario("streams", np.array(rows_p), np.array(rows_v), (last + lead_m) / speed_m_s,
                    {"spacing_m": float(spacing_m), "angle_deg": float(angle_deg), "lead_m": float(lead_m),
                     "stream_a": n_a, "stream_b": n - n_a})


def random_traffic(n: int, *, density_per_km2: float, flight_time_s: float, seed: int, speed_m_s: float,
                   collision_distance_m: float) -> Scenario:
    """n UAVs with random origins and destinations in a box (module docstring).

    Raises:
        InputError: n outside [2, MAX_UAVS], a density or flight time out of range, a box
            (side ``sqrt(n / density)`` km) shorter than one flight ``V T``, or no placement found.
    """
    n = check_uavs(n)
    check_range("--density (UAVs per km^2)", density_per_km2, 0.0, 1e6, low_open=True)
    check_range("--flight-time (s)", flight_time_s, 0.0, 3600.0, low_open=True)
    side = 1000.0 * math.sqrt(n / density_per_km2)
    length = speed_m_s * flight_time_s
    if length > side:
        most = n / (length / 1000.0) ** 2
        raise InputError(f"--density={density_per_km2:g} UAVs per km^2: {n} UAVs fill a box of side {side:.4g} m, "
                         f"shorter than one flight ({flight_time_s:g} s at {speed_m_s:g} m/s = {length:.4g} m); "
                         f"use --density <= {most:.4g} or a shorter --flight-time")
    rng = np.random.default_rng(seed)
    origins, courses = [], []
    half = side / 2.0
    for k in range(n):
        for _ in range(MAX_TRIES):
            p = rng.uniform(-half, half, 2)
            c = rng.uniform(0.0, 2.0 * np.pi)
            dest = p + length * np.array([math.cos(c), math.sin(c)])
            clear = all(float(np.hypot(*(p - q))) >= collision_distance_m for q in origins)
            if np.all(np.abs(dest) <= half) and clear:
                origins.append(p)
                courses.append(c)
                break
        else:
            raise InputError(f"--density={density_per_km2:g}: no placement of UAV {k} in {MAX_TRIES} draws; "
                             "use a lower --density")
    u = np.stack([np.cos(courses), np.sin(courses)], axis=-1)
    return Scenario("random", np.array(origins), speed_m_s * u, float(flight_time_s),
                    {"density_per_km2": float(density_per_km2), "box_side_m": side, "seed": int(seed),
                     "flight_time_s": float(flight_time_s)})


def closest_approaches(scenario: Scenario, t_end_s: float | None = None) -> tuple:
    """Every pair's straight-line closest approach over ``[0, t_end_s]`` (default the flown time):
    ``(pairs (P, 2) int, times (P,) s, distances (P,) m)``, pairs ``i < j`` in order."""
    t_end = scenario.t_end_s if t_end_s is None else float(t_end_s)
    i, j = np.triu_indices(scenario.n, k=1)
    p = scenario.positions[j] - scenario.positions[i]
    w = scenario.velocities[j] - scenario.velocities[i]
    ww = np.einsum("ij,ij->i", w, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(ww > 0.0, -np.einsum("ij,ij->i", p, w) / ww, 0.0)
    t = np.clip(t, 0.0, t_end)
    d = np.linalg.norm(p + w * t[:, None], axis=-1)
    return np.stack([i, j], axis=-1), t, d


def conflict_rate_per_uav_hz(density_per_km2: float, *, collision_distance_m: float, speed_m_s: float) -> float:
    """How often one UAV meets a conflict in unbounded random traffic (per second): UAVs at
    ``density`` per km^2, every one at ``speed`` on a uniformly random course.

    A peer is a conflict when its relative track passes within d_col: the UAV sweeps a strip
    2 d_col wide at the relative speed, whose mean over uniform course differences is
    E|v_a - v_b| = E[2 V |sin(dpsi / 2)|] = 4 V / pi. So the rate is rho 2 d_col 4 V / pi (a bounded box
    with its destinations inside holds its UAVs nearer the centre, and differs from this).
    """
    return float(density_per_km2) * 1e-6 * 2.0 * float(collision_distance_m) * 4.0 * float(speed_m_s) / math.pi


def conflict_pairs(scenario: Scenario, distance_m: float) -> list:
    """The pairs ``(i, j)`` whose straight lines come closer than ``distance_m`` in the flown time."""
    pairs, _, d = closest_approaches(scenario)
    return [tuple(int(x) for x in pair) for pair, dist in zip(pairs, d, strict=True) if dist < distance_m]


__all__ = ["MAX_UAVS", "SCENARIOS", "SETTLE_S", "Scenario", "check_uavs", "circle", "closest_approaches",
           "conflict_pairs", "conflict_rate_per_uav_hz", "random_traffic", "streams"]
