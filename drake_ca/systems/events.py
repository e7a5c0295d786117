"""When the systems of a UAV's pipeline check: one rule, declared the same way by each.

``trigger`` (:data:`TRIGGERS`): ``"external"`` declares a *forced* unrestricted update, run by
whoever advances the simulator at each sensor tick (``diagram.ExecuteForcedEvents``;
:func:`drake_ca.sim.flight.fly`); ``"periodic"`` an initialization update and a periodic one
every ``period_s`` (a sampled sensor); ``"witness"`` only the initialization update (the
decision adds a witness function that isolates its trigger instant, for perfect sensing).
``"auto"`` is resolved by the pipeline's builder before any system is made
(:func:`resolve_trigger`).
"""

from __future__ import annotations

TRIGGERS = ("auto", "witness", "periodic", "external")
"""Values of ``trigger`` (module docstring)."""


def check_trigger(trigger: str, *, name: str = "trigger") -> str:
    """``trigger`` if it is one of :data:`TRIGGERS`, else a one-line ValueError naming ``name``."""
    if trigger not in TRIGGERS:
        raise ValueError(f"{name}={trigger!r} is not allowed; use one of {TRIGGERS}")
    return trigger


def resolve_trigger(trigger: str, *, monitor: bool, perfect: bool = True) -> str:
    """``"auto"``: the witness for perfect sensing, unless a monitor needs reports after the
    decision; else periodic. A witness with a monitor is a one-line ValueError."""
    check_trigger(trigger)
    if trigger == "auto":
        return "witness" if perfect and not monitor else "periodic"
    if trigger == "witness" and monitor:
        raise ValueError("a monitor needs the decision trigger 'periodic' or 'external' "
                         "(a witness trigger takes no reports after the decision)")
    return trigger


def declare_check_events(system, trigger: str, update, period_s: float) -> None:
    """Declare ``update(context, state)`` as ``system``'s unrestricted update for ``trigger``."""
    check_trigger(trigger)
    if trigger == "auto":
        raise ValueError("resolve trigger 'auto' first (resolve_trigger)")
    if trigger == "external":
        system.DeclareForcedUnrestrictedUpdateEvent(update)
        return
    system.DeclareInitializationUnrestrictedUpdateEvent(update)
    if trigger == "periodic":
        system.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, update)


__all__ = ["TRIGGERS", "check_trigger", "declare_check_events", "resolve_trigger"]
