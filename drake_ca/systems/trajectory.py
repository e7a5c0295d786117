"""Reference source: the current plan (a PiecewisePolynomial) as [p, v, a] (or [p, v, a, j, s]).

The plan lives in the source's *abstract state* as a :class:`Plan` ``(version, trajectory)``.
It starts as the ``initial_plan`` (normally the nominal straight flight). With
``plan_input=True`` the source has an abstract input port ``"plan"`` carrying a
:class:`Plan`; whenever its ``version`` differs from the stored one it is the current plan
(evaluated in the output's Calc: no per-step event, see the class). A decision system declares an
abstract output port whose model value is ``AbstractValue.Make(Plan(...))`` and the UAV diagram
connects it to the exported ``plan`` port. An unconnected ``plan`` port keeps the stored plan.
Tests (or scripts) can swap the plan directly with :meth:`PlanTrajectorySource.SetPlan`.

Evaluation (:func:`reference_from_trajectory`): a trajectory with 2 rows is (x, y), and z is
held at ``altitude_m`` with zero velocity and acceleration; 3 rows are (x, y, z). Outside the
trajectory's time span the reference is straight flight with the end (or start) velocity and
zero acceleration: after t5 the UAV flies its original line.

``derivative_order=4`` (the flatness controller's reference) appends the jerk and snap, taken
exactly from the polynomial coefficients (zero outside the span, like the acceleration); the
first 9 entries are the same, bit for bit, as with the default ``derivative_order=2``.

``preview_s`` > 0 (a UAV whose rotors lag by tau: :mod:`drake_ca.systems.uav`) outputs the
acceleration, jerk and snap of time ``t + preview_s`` beside the position and velocity of ``t``:
the controllers' feedforward is then commanded tau early, so a lagging rotor delivers a thrust
step about when the plan needs it (docs/simulation.md, "Rotor lag"). 0, the default, is the
plain reference (no second evaluation). ``feedforward_preview_s`` > 0 instead keeps the
reference plain and adds an output ``"feedforward"``: the acceleration, jerk and snap of
``t + feedforward_preview_s`` (9; the flatness controller's lead, :mod:`drake_ca.core.flatness_lead`).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.errors import check_finite, check_range
from drake_ca.core.rotations import world_to_frame_xy


@dataclass(frozen=True)
class Plan:
    """A reference trajectory tagged with a version; a new version replaces the stored plan."""

    version: int
    trajectory: PiecewisePolynomial

    def __copy__(self) -> Plan:
        return self

    def __deepcopy__(self, memo) -> Plan:
        # Plans are immutable by convention: Drake clones abstract state values with
        # deepcopy at every state copy, and sharing keeps the evaluator cache valid.
        return self


def straight_plan(p0, v, *, heading_rad: float = 0.0, version: int = 0) -> Plan:
    """Straight flight ``p0 + v t`` from t = 0 (the source extrapolates it beyond 1 s).

    ``p0`` and ``v`` are world x-y; with ``heading_rad`` != 0 the plan is expressed in the frame
    rotated by that heading (the UAV's own frame, :mod:`drake_ca.systems.world`).
    This is the nominal plan of every UAV and the plan of a UAV that flies straight.
    """
    p0, v = np.asarray(p0, dtype=float), np.asarray(v, dtype=float)
    ends = np.stack([p0, p0 + v])
    if heading_rad:
        ends = world_to_frame_xy(ends, heading_rad)
    return Plan(version, PiecewisePolynomial.FirstOrderHold([0.0, 1.0], ends.T))


def validate_trajectory(trajectory: PiecewisePolynomial) -> None:
    """Raise ValueError unless the trajectory has 2 or 3 rows, 1 column, finite values."""
    if not isinstance(trajectory, PiecewisePolynomial):
        raise ValueError(f"trajectory={trajectory!r} is not a PiecewisePolynomial")
    if trajectory.rows() not in (2, 3) or trajectory.cols() != 1:
        raise ValueError(
            f"trajectory has shape ({trajectory.rows()}, {trajectory.cols()}); "
            "allowed shapes are (2, 1) for x, y or (3, 1) for x, y, z"
        )
    check_finite("trajectory breaks_s", trajectory.get_segment_times())
    for t in trajectory.get_segment_times():
        for order in range(3):
            check_finite(f"trajectory derivative {order} at t={t:g} s",
                         trajectory.EvalDerivative(t, order))


DERIVATIVE_ORDERS = (2, 4)
"""Allowed highest derivative of a reference: 2 (p, v, a: pd) or 4 (+ j, s: flatness)."""


def reference_size(derivative_order: int) -> int:
    """Length of a reference vector with derivatives 0 ... ``derivative_order`` (3 each)."""
    if derivative_order not in DERIVATIVE_ORDERS:
        raise ValueError(f"derivative_order={derivative_order!r} is not allowed; allowed values "
                         f"are {', '.join(map(str, DERIVATIVE_ORDERS))}")
    return 3 * (derivative_order + 1)


class TrajectoryEvaluator:
    """Cheap evaluation of a ``PiecewisePolynomial``'s p, v, a[, j, s] (Python floats, no Drake).

    The coefficients are read once. Each value is summed exactly as Drake's
    ``Polynomial::EvaluateUnivariate`` does (ascending powers from 0.0, ``c_i x**i``;
    ``(c_i i) x**(i - 1)`` for the first derivative and ``(c_i i (i - 1)) x**(i - 2)`` for the
    second), so the results equal ``value`` / ``EvalDerivative`` to the last bit (tested) at a
    fraction of the cost. Each segment's sums are a small generated Python function with the
    same operations in the same order as the loop :meth:`reference_loop` (tested bitwise equal):
    about 1.4 us per evaluation of a 7th-degree 2-D segment instead of 5.5 us. With
    ``derivative_order=4`` the jerk ``(c_i i (i-1) (i-2)) x**(i-3)`` and snap are appended.
    A segment's function is made when the segment is first evaluated (:func:`_compile_segment`).
    """

    def __init__(self, trajectory: PiecewisePolynomial, derivative_order: int = 2) -> None:
        self.size = reference_size(derivative_order)
        self.derivative_order = derivative_order
        self.rows = trajectory.rows()
        self.breaks = list(trajectory.get_segment_times())
        self.t0, self.t1 = trajectory.start_time(), trajectory.end_time()
        self.segments = []
        for seg in range(trajectory.get_number_of_segments()):
            matrix = trajectory.getPolynomialMatrix(seg)
            axes = []
            for ax in range(self.rows):
                c = matrix[ax, 0].GetCoefficients().tolist()
                d1 = [(i, ci * i) for i, ci in enumerate(c) if i >= 1]
                d2 = [(i, ci * i * (i - 1)) for i, ci in enumerate(c) if i >= 2]
                d3 = [(i, ci * i * (i - 1) * (i - 2)) for i, ci in enumerate(c) if i >= 3]
                d4 = [(i, ci * i * (i - 1) * (i - 2) * (i - 3)) for i, ci in enumerate(c) if i >= 4]
                axes.append((list(enumerate(c)), d1, d2, d3, d4))
            self.segments.append(axes)
        self.n_powers = max(len(axis[0]) for axes in self.segments for axis in axes)
        self._last = len(self.segments) - 1
        self._compiled = [None] * len(self.segments)

    def reference(self, time_s: float, altitude_m: float) -> list:
        """The floats [p, v, a(, j, s)] at ``time_s`` (see :func:`reference_from_trajectory`)."""
        t = self.t0 if time_s < self.t0 else (self.t1 if time_s > self.t1 else time_s)
        seg = bisect_right(self.breaks, t) - 1
        seg = 0 if seg < 0 else (self._last if seg > self._last else seg)
        fn = self._compiled[seg]
        if fn is None:
            fn = self._compiled[seg] = _compile_segment(self.segments[seg], self.rows, self.derivative_order)
        return fn(t - self.breaks[seg], time_s - t, t == time_s, altitude_m)

    def reference_loop(self, time_s: float, altitude_m: float) -> list:
        """:meth:`reference` written as loops over the coefficients (the specification)."""
        t = min(max(time_s, self.t0), self.t1)
        seg = min(max(bisect_right(self.breaks, t) - 1, 0), len(self.segments) - 1)
        x = t - self.breaks[seg]
        out = [0.0] * self.size
        inside = t == time_s
        pw = [x**i for i in range(self.n_powers)]
        for ax, (c0, c1, c2, c3, c4) in enumerate(self.segments[seg]):
            p = 0.0
            for i, ci in c0:
                p += ci * pw[i]
            v = 0.0
            for i, ci in c1:
                v += ci * pw[i - 1]
            a = 0.0
            if inside:
                for i, ci in c2:
                    a += ci * pw[i - 2]
            out[ax], out[3 + ax], out[6 + ax] = p + v * (time_s - t), v, a
            if self.derivative_order == 4 and inside:
                j = 0.0
                for i, ci in c3:
                    j += ci * pw[i - 3]
                s = 0.0
                for i, ci in c4:
                    s += ci * pw[i - 4]
                out[9 + ax], out[12 + ax] = j, s
        if self.rows == 2:
            out[2] = altitude_m
        return out


_SEGMENT_MAKERS: dict = {}
"""Per segment shape (coefficient counts, rows, derivative order): its compiled ``make(k0, ...)``."""


def _compile_segment(axes, rows: int, derivative_order: int = 2):
    """``f(x, dt, inside, altitude) -> [p, v, a(, j, s)]`` for one segment (TrajectoryEvaluator).

    ``x`` is the time since the segment's break, ``dt`` the time past the clamped end (the
    straight extrapolation), ``inside`` whether the time is inside the span (else a = 0). Each sum
    is the loop's, ``0.0 + c_0 * 1.0 + c_1 * x + c_2 * x2 + ...``, its constant first term added
    here (as a compiler folds literals). The code is compiled once per shape (about 0.4 ms; a
    traffic flight has a hundred segments of three shapes), the coefficients are its closure's.
    """
    shape = (tuple(len(axis[0]) for axis in axes), rows, derivative_order)
    if shape not in _SEGMENT_MAKERS:
        _SEGMENT_MAKERS[shape] = _segment_maker(*shape)
    constants = []
    for ax, d in _sum_order(len(axes), derivative_order):
        terms = axes[ax][d]
        if terms:
            constants += [0.0 + float(terms[0][1]) * 1.0, *(float(ci) for _, ci in terms[1:])]
    return _SEGMENT_MAKERS[shape](*constants)


def _sum_order(axes: int, derivative_order: int) -> list:
    """``(axis, derivative)`` of each sum in the order of the generated code."""
    inner = (2, 3, 4) if derivative_order == 4 else (2,)
    return [(ax, d) for ax in range(axes) for d in (0, 1)] + [(ax, d) for ax in range(axes) for d in inner]


def _segment_maker(lengths: tuple, rows: int, derivative_order: int):
    """The compiled ``make`` of one shape (:data:`_SEGMENT_MAKERS`)."""
    n, params, sums = len(lengths), [], {}
    for ax, d in _sum_order(n, derivative_order):
        k = [f"k{len(params) + j}" for j in range(max(lengths[ax] - d, 0))]
        params += k
        terms = k[:1] + [f"{c} * " + ("x" if j == 1 else f"x{j}") for j, c in enumerate(k) if j]
        sums["pvajs"[d] + str(ax)] = " + ".join(terms) or "0.0"
    inner = [v for v in sums if v[0] in "ajs"]
    lines = [f"def make({', '.join(params)}):", "  def segment(x, dt, inside, altitude):",
             *(f"    x{i} = x**{i}" for i in range(2, max(lengths))),
             *(f"    {v} = {sums[v]}" for v in sums if v[0] in "pv"),
             "    if inside:", *(f"        {v} = {sums[v]}" for v in inner),
             "    else:", "        " + " = ".join(inner) + " = 0.0"]
    pad = ["0.0"] if rows == 2 else []
    out = [f"p{ax} + v{ax} * dt" for ax in range(n)] + (["altitude"] if rows == 2 else [])
    for c in "vajs"[:derivative_order]:
        out += [f"{c}{ax}" for ax in range(n)] + pad
    namespace: dict = {}
    exec("\n".join([*lines, f"    return [{', '.join(out)}]", "  return segment"]), namespace)  # noqa: S102 (no data)
    return namespace["make"]


def reference_from_trajectory(trajectory: PiecewisePolynomial, time_s: float, altitude_m: float) -> np.ndarray:
    """Return the 9-vector [p, v, a] of ``trajectory`` at ``time_s``, extrapolated straight."""
    return np.array(TrajectoryEvaluator(trajectory).reference(time_s, altitude_m))


class EvaluatorCache:
    """:class:`TrajectoryEvaluator` per plan, reused while the plan object lives.

    Systems whose plan is a context parameter (reset per encounter) evaluate the same few
    nominal plans at every update; compiling the evaluator once per plan object keeps that off
    the update path. Keyed by ``id`` and checked by identity; at most ``size`` entries.
    """

    def __init__(self, size: int = 8) -> None:
        self._size = size
        self._hits: dict = {}

    def __call__(self, plan: Plan) -> TrajectoryEvaluator:
        hit = self._hits.get(id(plan))
        if hit is None or hit[0] is not plan:
            if len(self._hits) > self._size:
                self._hits.clear()
            hit = (plan, TrajectoryEvaluator(plan.trajectory))
            self._hits[id(plan)] = hit
        return hit[1]


class PlanTrajectorySource(LeafSystem):
    """Outputs ``"reference"`` (9: p, v, a; 15 with ``derivative_order=4``: + j, s) of the plan.

    The current plan is the ``"plan"`` input when it is connected and its version differs
    from the stored plan's, else the plan in the abstract state. This is exactly what a
    per-step update copying a new version into the state would give (the two agree from the
    step after the swap on, and this version swaps at the very instant the input changes),
    without a Python callback per step. :meth:`get_plan` returns the current plan.

    The current plan, its :class:`TrajectoryEvaluator` and the floats they give at a time are a
    cache entry (a :class:`CurrentPlan`; prerequisites: the plan state and input), also the
    abstract output ``"current_plan"``, which a UAV's controller reads its reference from (no
    vector round trip at every stage). ``"reference"`` declares its exact prerequisites (time and
    that entry): Drake recomputes it only when the time or the plan changes, not on every state
    change.

    Args:
        initial_plan: The plan at the start (normally the nominal straight flight).
        altitude_m: z of the reference when the trajectory has 2 rows.
        plan_input: Declare the abstract ``"plan"`` input port.
        derivative_order: 2 (p, v, a) or 4 (p, v, a, jerk, snap).
        preview_s: The acceleration, jerk and snap are the plan's at ``t + preview_s``
            (module docstring), in [0, 1] s.
        feedforward_preview_s: With ``derivative_order=4``, a second output ``"feedforward"``:
            the acceleration, jerk and snap at ``t + feedforward_preview_s``, in (0, 1] s (0: no
            such output). Not with ``preview_s``.
    """

    def __init__(
        self, *, initial_plan: Plan, altitude_m: float, plan_input: bool = True,
        derivative_order: int = 2, preview_s: float = 0.0, feedforward_preview_s: float = 0.0,
    ) -> None:
        super().__init__()
        check_range("preview_s", preview_s, 0.0, 1.0)
        check_range("feedforward_preview_s", feedforward_preview_s, 0.0, 1.0)
        if feedforward_preview_s and (preview_s or derivative_order != 4):
            raise ValueError("feedforward_preview_s needs derivative_order=4 and no preview_s")
        self._preview_s, self._feedforward_s = float(preview_s), float(feedforward_preview_s)
        self._derivative_order = derivative_order
        size = reference_size(derivative_order)
        validate_trajectory(initial_plan.trajectory)
        check_finite("altitude_m", altitude_m)
        self._altitude_m = float(altitude_m)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(initial_plan))
        self._plan_port = None
        plan_tickets = {self.abstract_state_ticket(self._plan_index)}
        if plan_input:
            self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(initial_plan))
            plan_tickets.add(self.input_port_ticket(self._plan_port.get_index()))
        self._evaluators: dict[int, tuple[Plan, TrajectoryEvaluator]] = {}
        initial = self._current(initial_plan)
        self._current_entry = self.DeclareCacheEntry(
            "current_plan", ValueProducer(allocate=lambda: AbstractValue.Make(initial),
                                          calc=self._calc_current),
            prerequisites_of_calc=plan_tickets)
        timed = {self.time_ticket(), self._current_entry.ticket()}
        self.DeclareVectorOutputPort("reference", size, self._calc_reference, prerequisites_of_calc=timed)
        if self._feedforward_s:
            self.DeclareVectorOutputPort("feedforward", size - 6, self._calc_feedforward, prerequisites_of_calc=timed)
        self.DeclareAbstractOutputPort(
            "current_plan", lambda: AbstractValue.Make(initial),
            lambda context, value: value.set_value(self._current_entry.EvalAbstract(context).get_value()),
            prerequisites_of_calc={self._current_entry.ticket()})

    def get_plan(self, context) -> Plan:
        """The current plan in ``context`` (the input's when it carries a new version)."""
        stored = context.get_abstract_state(self._plan_index).get_value()
        if self._plan_port is not None and self._plan_port.HasValue(context):
            new = self._plan_port.Eval(context)
            if new.version != stored.version:
                return new
        return stored

    def SetPlan(self, context, plan: Plan) -> None:
        """Store ``plan`` in ``context`` (for tests and scripts)."""
        validate_trajectory(plan.trajectory)
        context.get_mutable_abstract_state(self._plan_index).set_value(plan)

    def _evaluator(self, plan: Plan) -> TrajectoryEvaluator:
        hit = self._evaluators.get(id(plan))
        if hit is None or hit[0] is not plan:
            validate_trajectory(plan.trajectory)
            if len(self._evaluators) > 16:
                self._evaluators.clear()
            hit = (plan, TrajectoryEvaluator(plan.trajectory, self._derivative_order))
            self._evaluators[id(plan)] = hit
        return hit[1]

    def _current(self, plan: Plan) -> CurrentPlan:
        return CurrentPlan(plan, self._evaluator(plan), altitude_m=self._altitude_m, preview_s=self._preview_s,
                           feedforward_s=self._feedforward_s)

    def _calc_current(self, context, value) -> None:
        value.set_value(self._current(self.get_plan(context)))

    def _calc_reference(self, context, output) -> None:
        output.SetFromVector(self._current_entry.EvalAbstract(context).get_value().reference_array(context.get_time()))

    def _calc_feedforward(self, context, output) -> None:
        output.SetFromVector(np.array(self._current_entry.EvalAbstract(context).get_value().feedforward(
            context.get_time())))


class CurrentPlan:
    """A source's current plan, its evaluator, and the floats of its outputs at a time (the
    ``"current_plan"`` output; shared on copies: what it gives at ``t`` is a function of ``t``
    alone, so its memo of the last time holds in every context)."""

    __slots__ = ("plan", "evaluator", "_altitude_m", "_preview_s", "_feedforward_s", "_memo", "_ff_memo")

    def __init__(self, plan: Plan, evaluator: TrajectoryEvaluator, *, altitude_m: float, preview_s: float = 0.0,
                 feedforward_s: float = 0.0) -> None:
        self.plan, self.evaluator = plan, evaluator
        self._altitude_m, self._preview_s, self._feedforward_s = altitude_m, preview_s, feedforward_s
        self._memo, self._ff_memo = (None, None, None), (None, None)

    def reference(self, t: float) -> list:
        """The ``"reference"`` output's floats at ``t`` (the caller does not change the list)."""
        last_t, out, _ = self._memo
        if t != last_t:
            out = self.evaluator.reference(t, self._altitude_m)
            if self._preview_s:
                out[6:] = self.evaluator.reference(t + self._preview_s, self._altitude_m)[6:]
            self._memo = (t, out, None)
        return out

    def reference_array(self, t: float) -> np.ndarray:
        """:meth:`reference` as an array (made once per time)."""
        out = self.reference(t)
        if self._memo[2] is None:
            self._memo = (t, out, np.array(out))
        return self._memo[2]

    def feedforward(self, t: float) -> list:
        """The ``"feedforward"`` output's floats at ``t``: a, j, s at ``t + feedforward_s``."""
        last_t, out = self._ff_memo
        if t != last_t:
            out = self.evaluator.reference(t + self._feedforward_s, self._altitude_m)[6:]
            self._ff_memo = (t, out)
        return out

    def __copy__(self) -> CurrentPlan:
        return self

    def __deepcopy__(self, memo) -> CurrentPlan:
        return self
