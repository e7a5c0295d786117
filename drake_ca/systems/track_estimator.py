"""The estimator of one UAV: each peer's current state from its reports (:class:`TrackEstimator`).

Abstract input ``"reports"`` (a :class:`drake_ca.systems.peer_sensor.PeerSensor`'s); abstract
output ``"tracks"``: one entry per peer, ``(position, velocity)`` now (2-D, or 3-D for the
vertical family) or None (no track yet, or this tick's report lost with the ``"none"``
estimator). The estimator is an object (:func:`drake_ca.core.estimation.make_estimator`:
the latest report as is, a constant-velocity prediction or a Kalman filter), one per encounter
(:meth:`TrackEstimator.SetEstimator`). The horizontal and vertical channels are independent
(:mod:`drake_ca.core.estimation`).

Like the sensor, the track is computed when read, from the stored estimates and this tick's
report; the estimator's update event, at the same check instants, stores the new estimates.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import AbstractParameterIndex, EventStatus, LeafSystem, ValueProducer

from drake_ca.core.estimation import LatestReport
from drake_ca.systems.decision_state import Shared
from drake_ca.systems.events import declare_check_events


class TrackEstimator(LeafSystem):
    """See the module docstring (``num_peers``, ``dimensions`` and ``trigger`` as the sensor's)."""

    def __init__(self, *, num_peers: int = 1, dimensions: int = 2, period_s: float = 0.01,
                 trigger: str = "external") -> None:
        super().__init__()
        self._n, self._vertical = int(num_peers), dimensions == 3
        self._estimator_index = self.DeclareAbstractParameter(AbstractValue.Make(LatestReport()))
        self._reports = self.DeclareAbstractInputPort("reports", AbstractValue.Make((None,) * self._n))
        # per peer: (horizontal, vertical) PeerEstimates (None before the first report; the
        # vertical channel only for the vertical family)
        self._estimate_index = self.DeclareAbstractState(AbstractValue.Make(Shared(((None, None),) * self._n)))
        # The estimates after this tick's report are read twice per tick (the tracks and the
        # update): one cache entry computes them once.
        self._estimates_entry = self.DeclareCacheEntry(
            "estimates", ValueProducer(allocate=lambda: AbstractValue.Make(Shared(((None, None),) * self._n)),
                                       calc=lambda context, value: value.set_value(Shared(self._estimates(context)))),
            prerequisites_of_calc={self.input_port_ticket(self._reports.get_index()),
                                   self.abstract_state_ticket(self._estimate_index),
                                   self.abstract_parameter_ticket(AbstractParameterIndex(self._estimator_index))})
        self.DeclareAbstractOutputPort("tracks", lambda: AbstractValue.Make((None,) * self._n), self._calc)
        declare_check_events(self, trigger, self._update, period_s)

    def get_estimator(self, context):
        """The estimator object in ``context``."""
        return context.get_abstract_parameter(self._estimator_index).get_value()

    def SetEstimator(self, context, estimator) -> None:
        """Write one encounter's estimator into ``context`` and forget every estimate."""
        context.get_mutable_abstract_parameter(self._estimator_index).set_value(estimator)
        context.get_mutable_abstract_state(self._estimate_index).set_value(Shared(((None, None),) * self._n))

    def _estimates(self, context) -> tuple:
        """Each peer's (horizontal, vertical) estimates after this tick's report."""
        estimator = self.get_estimator(context)
        reports = self._reports.Eval(context)
        old = context.get_abstract_state(self._estimate_index).get_value()
        out = []
        for report, (horizontal, vertical) in zip(reports, old, strict=True):
            if report is not None:
                t_s, p, v = report.sample_time_s, report.position, report.velocity
                horizontal = estimator.update(horizontal, sample_time_s=t_s, position=p[0:2], velocity=v[0:2])
                if self._vertical:
                    vertical = estimator.update(vertical, sample_time_s=t_s, position=p[2:3], velocity=v[2:3])
            out.append((horizontal, vertical))
        return tuple(out)

    def tracks(self, context) -> tuple:
        """Each peer's ``(position, velocity)`` now, or None (module docstring)."""
        estimator = self.get_estimator(context)
        if not estimator.bridges:  # the latest report itself, only on a tick that has one
            return tuple(None if r is None else (r.position, r.velocity) for r in self._reports.Eval(context))
        t, out = context.get_time(), []
        for horizontal, vertical in self._estimates_entry.EvalAbstract(context).get_value():
            if horizontal is None:
                out.append(None)
                continue
            p, v = estimator.current(horizontal, t)
            if self._vertical:
                pz, vz = estimator.current(vertical, t)
                p, v = np.concatenate([p, pz]), np.concatenate([v, vz])
            out.append((p, v))
        return tuple(out)

    def _calc(self, context, output) -> None:
        output.set_value(self.tracks(context))

    def _update(self, context, state):
        if self.get_estimator(context).bridges:
            state.get_mutable_abstract_state(self._estimate_index).set_value(
                self._estimates_entry.EvalAbstract(context).get_value())
        return EventStatus.Succeeded()


__all__ = ["TrackEstimator"]
