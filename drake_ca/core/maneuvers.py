"""Reciprocal maneuvers: the reference-UAV rule, canonical inputs, timing and SC/DC plans.

Both UAVs run the same code on their own observations and reach the same decision without
messages. Tie-break (a project choice, docs/model.md): a UAV "sees the
other on its left" when ``(v_own + v_other) x (p_other - p_own) > 0``. The quantity is the
sum of both UAVs' bearing cross products, so it is exactly antisymmetric under exchanging
the UAVs, in floating point too, and exactly one UAV is the reference. When it is exactly
zero (bearings 0 or 180 deg, e.g. an exactly head-on pair), the UAV whose world-frame velocity
is lexicographically larger ``(vx, then vy)`` is the reference; then position likewise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, decision_time, predict_collision
from drake_ca.core.minsnap import bump_from_ratio
from drake_ca.core.policy import DC, SC, SCDC, decode_maneuver
from drake_ca.core.portable import norm, tan


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _lex_greater(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] > b[..., 0]) | ((a[..., 0] == b[..., 0]) & (a[..., 1] > b[..., 1]))


def sees_other_on_left(p_own, v_own, p_other, v_other) -> np.ndarray:
    """True for the reference UAV (see the module docstring for the exact rule)."""
    side = _cross(v_own + v_other, p_other - p_own)
    tie = side == 0.0
    v_tie = np.all(v_own == v_other, axis=-1)
    lex = np.where(v_tie, _lex_greater(p_own, p_other), _lex_greater(v_own, v_other))
    return np.where(tie, lex, side > 0.0)


def canonical_inputs(p_own, v_own, p_other, v_other, *, config: EncounterConfig) -> np.ndarray:
    """The 4 network inputs, bitwise identical on both UAVs.

    The other UAV's position and velocity relative to the reference UAV, in the reference
    UAV's velocity-aligned frame (x along its velocity, y to its left), divided by
    ``position_bound_m`` / ``velocity_bound_m_s`` and clipped to [-1, 1].
    """
    is_ref = sees_other_on_left(p_own, v_own, p_other, v_other)[..., None]
    p_ref, v_ref = np.where(is_ref, p_own, p_other), np.where(is_ref, v_own, v_other)
    p_oth, v_oth = np.where(is_ref, p_other, p_own), np.where(is_ref, v_other, v_own)
    u = v_ref / np.linalg.norm(v_ref, axis=-1, keepdims=True)
    dp, dv = p_oth - p_ref, v_oth - v_ref
    along = lambda x: np.einsum("...i,...i->...", x, u)  # noqa: E731
    left = lambda x: _cross(u, x)  # noqa: E731
    raw = np.stack(
        [
            along(dp) / config.position_bound_m,
            left(dp) / config.position_bound_m,
            along(dv) / config.velocity_bound_m_s,
            left(dv) / config.velocity_bound_m_s,
        ],
        axis=-1,
    )
    return np.clip(raw, -1.0, 1.0)


@dataclass(frozen=True)
class DecisionContext:
    """Everything about an encounter at detection range r that does not depend on the policy.

    Arrays over the batch. ``active`` is False where no decision happens or tau <= 0 (both
    UAVs then fly straight).
    """

    encounter: Encounter
    breaks_s: np.ndarray  # (..., 5): t1 .. t5
    tau_s: np.ndarray
    active: np.ndarray
    inputs: np.ndarray  # (..., 4)
    a_is_reference: np.ndarray

    def take(self, idx: np.ndarray) -> DecisionContext:
        """The flat rows ``idx`` of a batch, as a 1-D batch."""
        flat = lambda x, k: x.reshape((-1,) + x.shape[x.ndim - k :])[idx]  # noqa: E731
        return DecisionContext(
            self.encounter.take(idx),
            flat(self.breaks_s, 1),
            flat(self.tau_s, 0),
            flat(self.active, 0),
            flat(self.inputs, 1),
            flat(self.a_is_reference, 0),
        )


def decision_context(enc: Encounter, *, detection_range_m, config: EncounterConfig) -> DecisionContext:
    """Decision time, docs/model.md timing t1..t5, and the canonical inputs at t1."""
    t1 = decision_time(enc, detection_range_m=detection_range_m, config=config)
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=config.collision_distance_m)
    t3 = pred.t_min_s if config.timing == "default" else pred.t_col_s
    t2 = t1 + config.reaction_time_s
    tau = t3 - t2
    active = np.isfinite(tau) & (tau > 0.0)
    tau_safe = np.where(active, tau, 1.0)
    t1s, t2s = np.where(active, t1, 0.0), np.where(active, t2, config.reaction_time_s)
    t3s = t2s + tau_safe
    breaks = np.stack([t1s, t2s, t3s, t3s + tau_safe, t3s + 2.0 * tau_safe], axis=-1)
    now = enc.at(np.where(np.isfinite(t1), t1, 0.0))
    inputs = canonical_inputs(now.p_a, now.v_a, now.p_b, now.v_b, config=config)
    a_ref = sees_other_on_left(now.p_a, now.v_a, now.p_b, now.v_b)
    return DecisionContext(enc, breaks, np.where(active, tau, np.nan), active, inputs, a_ref)


def maneuver_offset(v, strategy, magnitude, tau_s, role) -> np.ndarray:
    """Offset at t3 from the original schedule: ``role dV tau u`` (SC), ``tau V tan(phi) n``
    (DC, n = left normal); broadcast over the batch, ``(..., 2)``."""
    speed = np.linalg.norm(v, axis=-1)
    u = v / speed[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    sc = (role * magnitude * tau_s)[..., None] * u
    dc = (tau_s * speed * tan(np.radians(magnitude)))[..., None] * n
    return np.where((strategy == DC)[..., None], dc, sc)


def combined_offset(v, speed_change_m_s, heading_change_deg, tau_s, role) -> np.ndarray:
    """Offset at t3 of the combined maneuver: ``role dV tau u + tau V tan(phi) n``.

    ``heading_change_deg`` is signed (> 0 turns left). With one magnitude zero it is exactly
    the SC or the DC offset of :func:`maneuver_offset`, to the bit.
    """
    speed = np.linalg.norm(v, axis=-1)
    u = v / speed[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    along = (role * speed_change_m_s * tau_s)[..., None] * u
    across = (tau_s * speed * tan(np.radians(heading_change_deg)))[..., None] * n
    return along + across


@dataclass(frozen=True)
class EncounterPlan:
    """Both UAVs' plans: original line + offset x bump(t) between t1 and t5.

    ``role_*`` is +1 for the SC UAV that speeds up first, -1 for the one that slows down first,
    0 for DC. ``bump`` is ``(..., 4, 8)`` (normalised coefficients, zero where inactive).
    """

    context: DecisionContext
    strategy: np.ndarray
    magnitude: np.ndarray
    role_a: np.ndarray
    role_b: np.ndarray
    offset_a: np.ndarray
    offset_b: np.ndarray
    bump: np.ndarray
    bump_sq: np.ndarray  # (..., 4, 15): the bump squared, per segment (from bump_tables)
    heading_change_deg: np.ndarray | None = None
    """Signed heading change of the ``sc+dc`` family (``magnitude`` is then dV); None for
    the paper's family, where ``magnitude`` is the chosen strategy's."""


def bump_tables(rho: np.ndarray):
    """Bump and bump-squared coefficients for ratios ``rho``, computed once per distinct value.

    During a detection-range scan every policy shares the same ranges, so most rows repeat.
    """
    flat = np.ravel(rho)
    uniq, inverse = np.unique(flat, return_inverse=True)
    bump = bump_from_ratio(uniq)
    sq = np.zeros(uniq.shape + (4, 15))
    for i in range(8):
        sq[..., i : i + 8] += bump[..., i : i + 1] * bump
    shape = np.shape(rho)
    return bump[inverse].reshape(shape + (4, 8)), sq[inverse].reshape(shape + (4, 15))


DC_SENSES = ("left", "miss")
"""Turn sense of DC: the paper's both-turn-left, or away from the predicted miss
(:func:`dc_turn_senses`)."""


def dc_turn_senses(enc: Encounter, *, threshold_m: float = 0.3):
    """``(sense_a, sense_b)``, +1 left, -1 right: each UAV turns away from the side its peer
    passes on, where the predicted miss is clearly non-zero (``> threshold_m``), else left.

    The miss vector m = (p_b - p_a) + (v_b - v_a) t_cpa of straight flight is what both see
    (negated on the other UAV): A turns right when B passes on its left (v_a x m > 0), B when A
    passes on its left (v_b x -m > 0). Each choice alone widens the miss (the offset of A along
    m is negative, B's positive), so the two need not agree; below the threshold noise could
    flip the side, and both turn left (the paper's reciprocal rule).
    """
    t = predict_collision(enc, horizon_s=np.inf, collision_distance_m=0.0).t_min_s
    m = (enc.p_b - enc.p_a) + (enc.v_b - enc.v_a) * t[..., None]
    clear = np.linalg.norm(m, axis=-1) > threshold_m
    sense_a = np.where(clear & (_cross(enc.v_a, m) > 0.0), -1.0, 1.0)
    sense_b = np.where(clear & (_cross(enc.v_b, -m) > 0.0), -1.0, 1.0)
    return sense_a, sense_b


def plan_encounter(ctx: DecisionContext, strategy, magnitude, heading_change_deg=None, *,
                   dc_sense: str = "left", dc_sense_threshold_m: float = 0.3) -> EncounterPlan:
    """Turn a decision (strategy, magnitude) into both UAVs' plans (SC role rule applied).

    The UAV that sees the other on its right (the non-reference one) slows down. With
    ``heading_change_deg`` (the ``sc+dc`` family), ``magnitude`` is dV and both act together
    (:func:`combined_offset`); the role rule is the same. ``dc_sense="miss"`` turns a DC UAV
    away from the predicted miss (:func:`dc_turn_senses`; not used by the committed models).
    """
    if dc_sense not in DC_SENSES:
        raise ValueError(f"dc_sense={dc_sense!r} is not allowed; use one of {', '.join(DC_SENSES)}")
    strategy = np.asarray(strategy)
    magnitude = np.where(ctx.active, np.asarray(magnitude, dtype=float), 0.0)
    is_sc = (strategy == SC) | (strategy == SCDC)
    role_a = np.where(is_sc, np.where(ctx.a_is_reference, 1.0, -1.0), 0.0)
    role_b = -role_a
    tau = np.where(ctx.active, ctx.tau_s, 0.0)
    enc = ctx.encounter
    if heading_change_deg is None:
        off_a = maneuver_offset(enc.v_a, strategy, magnitude, tau, role_a)
        off_b = maneuver_offset(enc.v_b, strategy, magnitude, tau, role_b)
        if dc_sense == "miss":
            sense_a, sense_b = dc_turn_senses(ctx.encounter, threshold_m=dc_sense_threshold_m)
            dc = (strategy == DC)[..., None]
            off_a = np.where(dc, sense_a[..., None] * off_a, off_a)
            off_b = np.where(dc, sense_b[..., None] * off_b, off_b)
    else:
        heading_change_deg = np.where(ctx.active, np.asarray(heading_change_deg, dtype=float), 0.0)
        off_a = combined_offset(enc.v_a, magnitude, heading_change_deg, tau, role_a)
        off_b = combined_offset(enc.v_b, magnitude, heading_change_deg, tau, role_b)
    rho = np.where(ctx.active, ctx.breaks_s[..., 1] - ctx.breaks_s[..., 0], 1.0) / np.where(ctx.active, tau, 1.0)
    bump, bump_sq = bump_tables(rho)
    inactive = ~ctx.active[..., None, None]
    bump[np.broadcast_to(inactive, bump.shape)] = 0.0
    bump_sq[np.broadcast_to(inactive, bump_sq.shape)] = 0.0
    return EncounterPlan(ctx, strategy, magnitude, role_a, role_b, off_a, off_b, bump, bump_sq,
                         heading_change_deg)


def _line_and_offset(plan: EncounterPlan, uav: str):
    """(position at t = 0, velocity, offset at t3) of UAV ``"a"`` or ``"b"``."""
    enc = plan.context.encounter
    return (enc.p_a, enc.v_a, plan.offset_a) if uav == "a" else (enc.p_b, enc.v_b, plan.offset_b)


def waypoints(plan: EncounterPlan, uav: str) -> np.ndarray:
    """docs/model.md's 5 waypoints of one UAV (``"a"`` or ``"b"``), ``(..., 5, 2)``."""
    p0, v, off = _line_and_offset(plan, uav)
    t = plan.context.breaks_s
    wp = p0[..., None, :] + v[..., None, :] * t[..., :, None]
    wp[..., 2, :] += off
    return wp


def trajectory_coefficients(plan: EncounterPlan, uav: str) -> np.ndarray:
    """Normalised coefficients ``(..., 4, 8, 2)`` of one UAV's plan (line + offset x bump)."""
    p0, v, off = _line_and_offset(plan, uav)
    t = plan.context.breaks_s
    h = np.diff(t, axis=-1)
    coeffs = plan.bump[..., None] * off[..., None, None, :]
    coeffs[..., 0, :] += p0[..., None, :] + v[..., None, :] * t[..., :-1, None]
    coeffs[..., 1, :] += v[..., None, :] * h[..., :, None]
    return coeffs


def single_uav_maneuver(*, speed_m_s, strategy, magnitude, tau_s, role, reaction_time_s,
                        heading_change_deg=None):
    """One UAV's planned maneuver from rest-frame origin along +x (for flyability samples).

    The shape of one UAV's trajectory is fixed by (V1, strategy, magnitude, tau, SC role):
    the original line from the origin at ``speed_m_s`` along +x, plus the strategy's offset
    times the bump, with breaks ``(0, t_r, t_r + tau, t_r + 2 tau, t_r + 3 tau)``.

    Returns:
        ``(breaks (5,), coefficients (4, 8, 2))`` in normalised time.
    """
    tau = float(tau_s)
    t_r = float(reaction_time_s)
    breaks = np.array([0.0, t_r, t_r + tau, t_r + 2 * tau, t_r + 3 * tau])
    v = np.array([float(speed_m_s), 0.0])
    if heading_change_deg is None:
        off = maneuver_offset(v, np.asarray(strategy), np.asarray(magnitude, dtype=float), np.asarray(tau),
                              np.asarray(role, dtype=float))
    else:
        off = combined_offset(v, np.asarray(magnitude, dtype=float), np.asarray(heading_change_deg, dtype=float),
                              np.asarray(tau), np.asarray(role, dtype=float))
    bump = bump_from_ratio(t_r / tau)
    coeffs = bump[..., None] * off[None, None, :]
    h = np.diff(breaks)
    coeffs[:, 0, :] += v[None, :] * breaks[:-1, None]
    coeffs[:, 1, :] += v[None, :] * h[:, None]
    return breaks, coeffs


def plan_own_maneuver(p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig,
                      combined: bool = False):
    """What one UAV does at its decision instant, from its own observations only.

    Args:
        p_own, v_own, p_other, v_other: horizontal states ``(2,)`` observed at ``t_now_s``.
        t_now_s: the decision instant t1 (absolute simulation time).
        outputs: the policy's raw output ``(3,)`` for the canonical inputs of this instant.
        config: encounter configuration.
        combined: the ``sc+dc`` family (both magnitudes act together).

    Returns:
        dict with ``active``, ``strategy``, ``magnitude``, ``role``, ``breaks`` (absolute
        times, (5,)) and ``coefficients`` ((4, 8, 2), normalised) of the own plan, or the
        inactive record when tau <= 0.
    """
    enc = Encounter(*(np.asarray(x, dtype=float) for x in (p_own, v_own, p_other, v_other)))
    sep = float(norm(enc.p_b - enc.p_a))
    ctx = decision_context(enc, detection_range_m=max(sep, 1e-9), config=config)
    strategy, dv, phi = decode_maneuver(np.asarray(outputs, dtype=float), config, combined=combined)
    magnitude = dv if combined or int(strategy) == SC else phi
    plan = plan_encounter(ctx, strategy, magnitude, heading_change_deg=phi if combined else None)
    record = {
        "active": bool(ctx.active),
        "strategy": ("sc", "dc", "sc+dc")[int(strategy)],
        "magnitude": float(magnitude),
        "heading_change_deg": float(phi),
        "role": int(plan.role_a),
        "is_reference": bool(ctx.a_is_reference),
        "inputs": ctx.inputs.tolist(),
    }
    if ctx.active:
        record["breaks"] = ctx.breaks_s + t_now_s
        coeffs = trajectory_coefficients(plan, "a")
        # Re-express the line part in absolute time: p(t) is unchanged, only breaks shift.
        record["coefficients"] = coeffs
    return record
