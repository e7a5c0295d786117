"""Who takes which altitude level: the conflict cluster and its total order (docs/traffic.md).

With the levels protocol (:attr:`drake_ca.core.sensing.ProtocolConfig.levels`) a UAV that
decides looks at every UAV it senses, not only at its threat:

* **Trigger graph** (:func:`conflict_edges` with a range): two UAVs are linked when the
  decision's trigger holds between them: within the detection range, and their horizontal
  straight lines predict a conflict within the horizon
  (:func:`drake_ca.core.encounter.predict_collision` with the conflict distance d_col + the
  conflict margin and the vertical family's horizon time).
* **Cluster** (:func:`cluster_of`): the UAVs linked to the own one by a chain of such links.
  Every member's trigger holds, so with perfect sensing every member decides now: the levels
  are planned by UAVs that decide together (a UAV whose conflict is still out of range is not a
  member; it is a new threat when it comes in, docs/traffic.md). A cluster of two is the two-UAV
  encounter and keeps its two-level decision; three or more take one level each, held from the
  first to the last predicted conflict among the members (:func:`cluster_times`, any range).
* **Total order** (:func:`order_keys`, :func:`ranks`): by world course angle in [0, 2 pi), as the
  course rule orders two UAVs (the larger course is the upper), rank 0 the lowest level. The
  course is quantised to :data:`COURSE_QUANTUM_RAD` before it is compared, so that a velocity
  that rounding leaves a few 1e-27 m/s off an axis (a UAV flying course 0 whose descent has
  begun) does not wrap to 2 pi; equal courses are ordered by the position along the course, then
  across it.

Every UAV computes the same graph, cluster and ranks from what it senses: each pair's prediction
is the same arithmetic on exactly negated relative states whichever UAV computes it, and the keys
are per UAV. With perfect sensing they are bitwise equal on every UAV; under noise two observers
can disagree where two courses lie within the noise of each other or one lies near the 0 / 2 pi
wrap (docs/traffic.md gives the rates). No order computed from the geometry alone can be
invariant when the world is rotated: in the symmetric circle the rotation by 2 pi / n maps every
UAV onto its neighbour, so an invariant rule would give them all one level. The course order
turns with the world as far as no course crosses the wrap, and mirroring the world reverses it.
"""

from __future__ import annotations

import math

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import RANGE_TOLERANCE_M, Encounter, predict_collision
from drake_ca.core.portable import arctan2

COURSE_QUANTUM_RAD = 1e-9
"""Courses are compared as integer multiples of this (rad)."""
_TURN = round(2.0 * math.pi / COURSE_QUANTUM_RAD)


def course_key(v_xy) -> int:
    """The world course atan2(v_y, v_x) in [0, 2 pi) as an integer count of quanta.

    Args:
        v_xy: The horizontal velocity ``(v_x, v_y)`` (m/s, world frame).

    Returns:
        The course in units of :data:`COURSE_QUANTUM_RAD`, in ``[0, 2 pi / quantum)``; a course a
        hair below 0 is 0, not 2 pi, and -pi and +pi are one course.
    """
    v = np.asarray(v_xy, dtype=float)
    c = float(arctan2(v[1], v[0]))
    if c < 0.0:  # into [0, 2 pi] first: -pi and +pi (a -0.0 or +0.0 across) are one course
        c += 2.0 * math.pi
    return round(c / COURSE_QUANTUM_RAD) % _TURN


def order_keys(positions, velocities) -> list:
    """Each UAV's key of the total order (module docstring).

    Args:
        positions: ``(n, 2)`` world x-y positions (m), at one instant.
        velocities: ``(n, 2)`` world x-y velocities (m/s), at the same instant.

    Returns:
        One key per UAV, ``(course key, position along the course, position across it)``: the
        keys compare as the order does (the smallest is the lowest level).
    """
    keys = []
    for p, v in zip(
        np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float), strict=True
    ):
        speed = math.hypot(float(v[0]), float(v[1]))
        u = (float(v[0]) / speed, float(v[1]) / speed) if speed > 0.0 else (1.0, 0.0)
        keys.append(
            (
                course_key(v),
                float(p[0]) * u[0] + float(p[1]) * u[1],
                float(p[1]) * u[0] - float(p[0]) * u[1],
            )
        )
    return keys


def conflict_edges(
    positions, velocities, *, config: EncounterConfig, range_m: float | None = None
) -> list:
    """The links of the trigger graph: the pairs for which the decision's trigger holds.

    Args:
        positions: ``(n, 2)`` world x-y positions (m).
        velocities: ``(n, 2)`` world x-y velocities (m/s).
        config: The encounter's settings (its horizon and conflict distance).
        range_m: The detection range (m; :data:`RANGE_TOLERANCE_M` of slack); None: any range.

    Returns:
        ``[(i, j, t_min), ...]`` with i < j for every pair whose straight lines predict a conflict
        within ``config.horizon_s`` (and, with ``range_m``, that is within range); ``t_min`` is the
        time to their horizontal closest approach (s from now).
    """
    p = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    i, j = np.triu_indices(p.shape[0], k=1)
    if i.size == 0:
        return []
    pred = predict_collision(
        Encounter(p[i], v[i], p[j], v[j]),
        horizon_s=config.horizon_s,
        collision_distance_m=config.conflict_distance_m,
        config=config,
    )
    hit = np.asarray(pred.predicted, dtype=bool)
    if range_m is not None:
        d = p[j] - p[i]
        hit &= np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) <= range_m + RANGE_TOLERANCE_M
    t = np.asarray(pred.t_min_s, dtype=float)
    return [(int(a), int(b), float(s)) for a, b, s, h in zip(i, j, t, hit, strict=True) if h]


def cluster_of(own: int, edges, n: int, members=()) -> tuple:
    """The own UAV's cluster: its connected component in the trigger graph.

    Args:
        own: The own UAV's index.
        edges: Links ``(i, j, ...)``, as :func:`conflict_edges` gives them.
        n: The number of UAVs (indices ``0 ... n - 1``).
        members: Indices already in the cluster (a decided UAV's): the component of them all,
            so a member whose own link has passed still brings in the UAVs linked to it.

    Returns:
        The members' indices, sorted (``own`` and ``members`` among them).
    """
    links = {k: set() for k in range(n)}
    for a, b, *_ in edges:
        links[a].add(b)
        links[b].add(a)
    seen = {own, *members}
    todo = sorted(seen)
    while todo:
        for k in links[todo.pop()]:
            if k not in seen:
                seen.add(k)
                todo.append(k)
    return tuple(sorted(seen))


def ranks(members, keys) -> dict:
    """The members' levels by the total order.

    Args:
        members: The cluster's indices.
        keys: Every UAV's key (:func:`order_keys`), indexed as ``members``.

    Returns:
        ``{member: rank}``: 0 for the smallest key (the lowest level), ``len(members) - 1`` for
        the largest (the top).
    """
    order = sorted(members, key=lambda k: keys[k])
    return {k: r for r, k in enumerate(order)}


def urgent_ranks(members, keys, edges) -> dict:
    """The members' levels, the soonest conflicts the farthest apart (module docstring).

    The cluster's conflicts (``edges`` among ``members``, any range) are taken soonest first
    (ties by the pair's keys). A pair with neither UAV placed takes the lowest and the highest
    free level, the larger key (:func:`order_keys`) above; a pair with one placed gives the other
    the free level farthest from it; a pair with both placed is passed. So the free levels are
    always one run, every placed level outside it, and the farthest is an end of the run. Levels keep
    their altitude order at every instant (:mod:`drake_ca.core.vertical.level_plan`), so the
    farthest level is the largest separation at the pair's closest approach. A member of no
    conflict among the members (none in a cluster of the trigger graph) takes a free level in
    the order of the keys.

    Args:
        members: The cluster's indices.
        keys: Every UAV's key (:func:`order_keys`), indexed as ``members``.
        edges: Links ``(i, j, t_min)`` (:func:`conflict_edges`, at any range).

    Returns:
        ``{member: rank}``, a permutation of ``0 ... len(members) - 1`` (0 the lowest level).
    """
    inside = set(members)
    pairs = sorted((t, min(keys[a], keys[b]), max(keys[a], keys[b]), a, b)
                   for a, b, t in edges if a in inside and b in inside)
    free, level = list(range(len(members))), {}
    for _, _, _, a, b in pairs:
        if a in level and b in level:
            continue
        if a not in level and b not in level:
            lo, hi = (a, b) if keys[a] < keys[b] else (b, a)
            level[lo], level[hi] = free[0], free[-1]
        else:
            placed, other = (a, b) if a in level else (b, a)
            s = level[placed]
            level[other] = free[0] if abs(free[0] - s) > abs(free[-1] - s) else free[-1]
        free = [f for f in free if f not in (level[a], level[b])]
    for k in sorted((k for k in members if k not in level), key=lambda k: keys[k]):
        level[k] = free.pop(0)
    return level


def cluster_times(members, edges) -> tuple:
    """When the cluster's conflicts are.

    Args:
        members: The cluster's indices.
        edges: Links ``(i, j, t_min)`` (:func:`conflict_edges`, at any range).

    Returns:
        ``(first, last)``: the earliest and the latest closest approach (s from now) of the
        conflicts among ``members``; ``(nan, nan)`` without any.
    """
    inside = set(members)
    times = [t for a, b, t in edges if a in inside and b in inside]
    return (min(times), max(times)) if times else (math.nan, math.nan)


__all__ = [
    "COURSE_QUANTUM_RAD",
    "cluster_of",
    "cluster_times",
    "conflict_edges",
    "course_key",
    "order_keys",
    "ranks",
    "urgent_ranks",
]
