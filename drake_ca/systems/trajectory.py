"""Reference source: the current plan (a PiecewisePolynomial) as [p, v, a], swappable online.

The plan lives in the source's *abstract state* as a :class:`Plan` ``(version, trajectory)``.
It starts as the ``initial_plan`` (normally the nominal straight flight). With
``plan_input=True`` the source has an abstract input port ``"plan"`` carrying a
:class:`Plan`; a per-step unrestricted update copies it into the state whenever its
``version`` differs from the stored one. A decision system (written elsewhere) declares an
abstract output port whose model value is ``AbstractValue.Make(Plan(...))`` and the UAV diagram
connects it to the exported ``plan`` port. An unconnected ``plan`` port keeps the stored plan.
Tests (or scripts) can swap the plan directly with :meth:`PlanTrajectorySource.SetPlan`.

Evaluation (:func:`reference_from_trajectory`): a trajectory with 2 rows is (x, y), and z is
held at ``altitude_m`` with zero velocity and acceleration; 3 rows are (x, y, z). Outside the
trajectory's time span the reference is straight flight with the end (or start) velocity and
zero acceleration: after t5 the UAV flies its original line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.errors import check_finite
from drake_ca.systems.controller import REFERENCE_SIZE


@dataclass(frozen=True)
class Plan:
    """A reference trajectory tagged with a version; a new version replaces the stored plan."""

    version: int
    trajectory: PiecewisePolynomial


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


def reference_from_trajectory(
    trajectory: PiecewisePolynomial, time_s: float, altitude_m: float
) -> np.ndarray:
    """Return the 9-vector [p, v, a] of ``trajectory`` at ``time_s``, extrapolated straight."""
    t0, t1 = trajectory.start_time(), trajectory.end_time()
    t = min(max(time_s, t0), t1)
    p = trajectory.value(t)[:, 0]
    v = trajectory.EvalDerivative(t, 1)[:, 0]
    a = trajectory.EvalDerivative(t, 2)[:, 0] if t == time_s else np.zeros_like(p)
    p = p + v * (time_s - t)
    out = np.zeros(REFERENCE_SIZE)
    n = p.shape[0]
    out[0:n], out[3:3 + n], out[6:6 + n] = p, v, a
    if n == 2:
        out[2] = altitude_m
    return out


class PlanTrajectorySource(LeafSystem):
    """Outputs ``"reference"`` (9: p, v, a) of the plan in its abstract state.

    Args:
        initial_plan: The plan at the start (normally the nominal straight flight).
        altitude_m: z of the reference when the trajectory has 2 rows.
        plan_input: Declare the abstract ``"plan"`` input port and its per-step update.
    """

    def __init__(
        self, *, initial_plan: Plan, altitude_m: float, plan_input: bool = True
    ) -> None:
        super().__init__()
        validate_trajectory(initial_plan.trajectory)
        check_finite("altitude_m", altitude_m)
        self._altitude_m = float(altitude_m)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(initial_plan))
        self._plan_port = None
        if plan_input:
            self._plan_port = self.DeclareAbstractInputPort(
                "plan", AbstractValue.Make(initial_plan)
            )
            self.DeclarePerStepUnrestrictedUpdateEvent(self._update_plan)
        self._reference_port = self.DeclareVectorOutputPort(
            "reference", REFERENCE_SIZE, self._calc_reference,
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()},
        )

    def get_plan(self, context) -> Plan:
        """The plan stored in ``context``."""
        return context.get_abstract_state(self._plan_index).get_value()

    def SetPlan(self, context, plan: Plan) -> None:
        """Store ``plan`` in ``context`` (for tests and scripts)."""
        validate_trajectory(plan.trajectory)
        context.get_mutable_abstract_state(self._plan_index).set_value(plan)

    def _update_plan(self, context, state) -> None:
        if not self._plan_port.HasValue(context):
            return
        new = self._plan_port.Eval(context)
        if new.version != self.get_plan(context).version:
            validate_trajectory(new.trajectory)
            state.get_mutable_abstract_state(self._plan_index).set_value(new)

    def _calc_reference(self, context, output) -> None:
        trajectory = self.get_plan(context).trajectory
        output.SetFromVector(
            reference_from_trajectory(trajectory, context.get_time(), self._altitude_m)
        )
