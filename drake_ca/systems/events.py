"""When the systems of a UAV's pipeline check: one rule, declared the same way by each.

``trigger`` (:data:`TRIGGERS`): ``"external"`` declares a *forced* unrestricted update, run by
whoever advances the simulator at each sensor tick (``diagram.ExecuteForcedEvents``;
:func:`drake_ca.sim.flight.fly`); ``"periodic"`` an initialization update and a periodic one
every ``period_s`` (a sampled sensor); ``"witness"`` only the initialization update (the
decision adds a witness function that isolates its trigger instant, for perfect sensing).
``"auto"`` is resolved by the pipeline's builder before any system is made
(:func:`resolve_trigger`).

:func:`run_checks` runs the external checks of given systems at one tick as
``diagram.ExecuteForcedEvents(context, publish=False)`` does when theirs are the diagram's only
forced events, without Drake's state copies (the flight's sensing loop, where a tick is
otherwise mostly that overhead).
"""

from __future__ import annotations

from pydrake.systems.framework import EventStatus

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
        system._external_check = update  # for run_checks
        return
    system.DeclareInitializationUnrestrictedUpdateEvent(update)
    if trigger == "periodic":
        system.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, update)


class _Write:
    __slots__ = ("_index", "_writes")

    def __init__(self, writes: list, index) -> None:
        self._writes, self._index = writes, index

    def set_value(self, value) -> None:
        self._writes.append((self._index, value))


class _StateWrites:
    """The ``state`` an update handler is given: records each abstract state it sets (the
    handlers of :func:`declare_check_events` only set abstract states)."""

    __slots__ = ("writes",)

    def __init__(self) -> None:
        self.writes: list = []

    def get_mutable_abstract_state(self, index) -> _Write:
        return _Write(self.writes, index)


def bind_checks(systems, root_context) -> tuple:
    """``(system, its context)`` for each of ``systems`` in ``root_context``, for :func:`run_checks`
    (a flight's ticks share one root context: the subcontexts are looked up once)."""
    return tuple((system, system.GetMyMutableContextFromRoot(root_context)) for system in systems)


def run_checks(checks) -> None:
    """One tick of the external checks of ``checks`` (:func:`bind_checks` pairs of systems, each
    declared by :func:`declare_check_events` with ``trigger="external"``, and their contexts).

    As Drake's simultaneous unrestricted update: every handler reads the context as it was
    before the tick, then the abstract states they set are written (a state no handler sets
    keeps its value). This is ``diagram.ExecuteForcedEvents(root_context, publish=False)`` when
    these are the diagram's only forced events, bit for bit, without its copies of the whole
    state (each abstract value deep-copied three times) and its invalidation of everything
    that depends on the continuous state.

    Raises:
        RuntimeError: a handler's status is a failure (as Drake's dispatch raises).
    """
    pending = []
    for system, context in checks:
        writes = _StateWrites()
        status = system._external_check(context, writes)
        if status.severity() == EventStatus.Severity.kFailed:
            raise RuntimeError(f"{system.get_name()}: {status.message()}")
        if writes.writes:
            pending.append((context, writes.writes))
    for context, writes in pending:
        for index, value in writes:
            context.get_mutable_abstract_state(index).set_value(value)


__all__ = ["TRIGGERS", "bind_checks", "check_trigger", "declare_check_events", "resolve_trigger", "run_checks"]
