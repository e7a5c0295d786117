"""The sensor of one UAV: a timestamped report of each peer it senses (:class:`PeerSensor`).

Inputs ``"own_state"`` and ``"peer_state_{i}"`` (12 each, world-frame QuadrotorPlant states);
abstract outputs ``"reports"``: a tuple, one entry per peer, of a :class:`PeerReport` or None
(no report this tick: out of range, not yet old enough for the latency, or lost), and
``"identities"``: per peer, its broadcast identity once a Basic ID message of it has been heard
(None before, and for a peer that broadcasts none). What a report is, and its errors, are
:class:`drake_ca.core.sensing.SensorConfig`'s (the per-encounter abstract parameter,
:meth:`PeerSensor.SetSensor`, with each peer's broadcast: its identity and first message time).

Basic ID messages of a peer go out at ``phase + k id_period_s``; the one sent at a tick's
period is heard at that tick when the peers are within ``id_range_m`` and it is not lost
(``default_rng([seed, 7919, i, k])``). The messages sent before the flight began (k < 0, up to
:data:`ID_HISTORY_S` earlier) are heard at the first tick on the same terms: the UAVs flew their
straight lines then, so their positions at each message time are the first tick's moved back
along the velocities (a flight starts straight and level; loss ``default_rng([seed, 7920, i, -k])``).
A flight that starts a second before the range crossing would otherwise hear a 3 s broadcast in
only a third of its encounters, where a 300 m broadcast range has been heard for seconds.

The report is a function of the current inputs and the buffered samples (the abstract state),
computed when read; the sensor's own update event, at the same check instants as its reader's,
appends the current sample to the buffer (only with latency: a report without latency needs
none). Every system of a UAV's pipeline updates at the same instants and reads the others'
outputs from before the update, so the decision at a tick sees that tick's report.

Noise and dropout of peer ``i`` at tick ``k`` (``k = round(t / period_s)``) come from
``default_rng([seed, k])`` for the first peer and ``default_rng([seed, k, i])`` for the others:
a report is the same whatever else the UAV senses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import AbstractParameterIndex, EventStatus, LeafSystem, ValueProducer

from drake_ca.core.errors import check_range
from drake_ca.core.sensing import SensorConfig
from drake_ca.systems.decision_state import Reports, Shared
from drake_ca.systems.events import declare_check_events
from drake_ca.systems.plant import STATE_SIZE

LATENCY_TOLERANCE_S = 1e-9
"""A sample is old enough when its time is at most ``t - latency_s`` plus this (tick rounding)."""


@dataclass(frozen=True)
class PeerReport:
    """One report of a peer: its position and velocity (2-D, or 3-D for the vertical family)
    sampled at ``sample_time_s``."""

    sample_time_s: float
    position: np.ndarray
    velocity: np.ndarray

    def __deepcopy__(self, memo) -> PeerReport:
        return self  # immutable by convention


ID_HISTORY_S = 600.0
"""How long before the flight began a peer's Basic ID messages count (s): 200 messages at 3 s."""


def _heard_before(sensor: SensorConfig, i: int, phase: float, t: float, own, peer) -> bool:
    """Whether one of peer ``i``'s messages sent before the flight began (times ``phase + k
    id_period_s < 0``, back to ``-ID_HISTORY_S``) was heard: in range at its time on the straight
    lines through the states at ``t`` (the first tick), and not lost (module docstring)."""
    dx, dy = peer[0] - own[0], peer[1] - own[1]
    dvx, dvy = peer[6] - own[6], peer[7] - own[7]
    k = -1
    while phase + k * sensor.id_period_s >= -ID_HISTORY_S:
        back = phase + k * sensor.id_period_s - t
        if math.hypot(dx + dvx * back, dy + dvy * back) <= sensor.id_range_m and not (
                sensor.id_dropout_probability > 0.0
                and np.random.default_rng([sensor.seed, 7920, i, -k]).random() < sensor.id_dropout_probability):
            return True
        k -= 1
    return False


def _exact(sensor: SensorConfig) -> bool:
    """Whether ``sensor`` reports every sample as it is: no bias, no noise, no dropout."""
    return not (any(sensor.position_bias_m) or any(sensor.velocity_bias_m_s) or sensor.position_noise_std_m > 0.0
                or sensor.velocity_noise_std_m_s > 0.0 or sensor.dropout_probability > 0.0)


class PeerSensor(LeafSystem):
    """See the module docstring.

    Args:
        num_peers: How many peers the UAV senses (one input port each).
        dimensions: 2 (x, y) or 3 (x, y, z: the vertical family) per report.
        period_s: The sensor period (the tick of the noise draws).
        trigger: When it samples, as its pipeline's decision (:func:`declare_check_events`).
    """

    def __init__(self, *, num_peers: int = 1, dimensions: int = 2, period_s: float = 0.01,
                 trigger: str = "external") -> None:
        super().__init__()
        check_range("num_peers", num_peers, 1, 1000)
        if dimensions not in (2, 3):
            raise ValueError(f"dimensions={dimensions!r}; use 2 or 3")
        check_range("period_s", period_s, 0.0, 0.01, low_open=True)
        self._n, self._dims, self._period = int(num_peers), int(dimensions), float(period_s)
        self._setup_index = self.DeclareAbstractParameter(AbstractValue.Make(SensorConfig()))
        self._own = self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._peers = [self.DeclareVectorInputPort(f"peer_state_{i}", STATE_SIZE) for i in range(self._n)]
        self._history_index = self.DeclareAbstractState(AbstractValue.Make(Shared(Reports() for _ in range(self._n))))
        self._broadcast_index = self.DeclareAbstractParameter(AbstractValue.Make((None,) * self._n))
        # per peer: (heard identity or None, index of the last message considered; None: not
        # even those sent before the flight)
        self._heard_index = self.DeclareAbstractState(AbstractValue.Make(Shared(((None, None),) * self._n)))
        # The buffers after this tick's sample are read twice per tick (the reports and the
        # update): one cache entry computes them once.
        self._buffers_entry = self.DeclareCacheEntry(
            "buffers", ValueProducer(allocate=lambda: AbstractValue.Make(Shared()), calc=self._calc_buffers),
            prerequisites_of_calc={self.time_ticket(), self.abstract_state_ticket(self._history_index),
                                   self.abstract_parameter_ticket(AbstractParameterIndex(self._setup_index)),
                                   *(self.input_port_ticket(p.get_index()) for p in [self._own, *self._peers])})
        self.DeclareAbstractOutputPort("reports", lambda: AbstractValue.Make((None,) * self._n), self._calc)
        self.DeclareAbstractOutputPort("identities", lambda: AbstractValue.Make((None,) * self._n),
                                       lambda context, out: out.set_value(tuple(h[0] for h in self._heard(context))))
        declare_check_events(self, trigger, self._update, period_s)

    @property
    def num_peers(self) -> int:
        return self._n

    def get_sensor(self, context) -> SensorConfig:
        """The sensor settings in ``context``."""
        return context.get_abstract_parameter(self._setup_index).get_value()

    def SetSensor(self, context, sensor: SensorConfig, broadcasts=None) -> None:
        """Write one encounter's sensor settings into ``context`` and empty the sample buffer;
        ``broadcasts``: per peer ``(identity, first message time s)`` or None (it broadcasts none)."""
        if not isinstance(sensor, SensorConfig):
            raise ValueError(f"sensor={sensor!r} must be a SensorConfig")
        broadcasts = tuple(broadcasts) if broadcasts is not None else (None,) * self._n
        if len(broadcasts) != self._n:
            raise ValueError(f"broadcasts: {len(broadcasts)} given for {self._n} peers")
        context.get_mutable_abstract_parameter(self._setup_index).set_value(sensor)
        context.get_mutable_abstract_parameter(self._broadcast_index).set_value(broadcasts)
        context.get_mutable_abstract_state(self._history_index).set_value(Shared(Reports() for _ in range(self._n)))
        context.get_mutable_abstract_state(self._heard_index).set_value(Shared(((None, None),) * self._n))

    def _heard(self, context) -> tuple:
        """Each peer's ``(identity or None, last message index)`` after this tick's messages."""
        sensor = self.get_sensor(context)
        broadcasts = context.get_abstract_parameter(self._broadcast_index).get_value()
        old = context.get_abstract_state(self._heard_index).get_value()
        t = context.get_time()
        own = self._own.Eval(context)
        out = []
        for i, (cast, (heard, last)) in enumerate(zip(broadcasts, old, strict=True)):
            if cast is None or heard is not None:
                out.append((heard, last))
                continue
            identity, phase = cast
            if last is None:  # the first tick: the messages sent before the flight began
                peer = self._peers[i].Eval(context)
                if _heard_before(sensor, i, phase, t, own, peer):
                    out.append((identity, -1))
                    continue
                last = -1
            k = math.floor((t - phase) / sensor.id_period_s + 1e-9)
            if k <= last or k < 0:
                out.append((heard, last))
                continue
            peer = self._peers[i].Eval(context)
            in_range = math.hypot(peer[0] - own[0], peer[1] - own[1]) <= sensor.id_range_m
            lost = (sensor.id_dropout_probability > 0.0
                    and np.random.default_rng([sensor.seed, 7919, i, k]).random() < sensor.id_dropout_probability)
            out.append((identity if in_range and not lost else None, k))
        return tuple(out)

    def _buffers(self, context, sensor: SensorConfig, t: float) -> list:
        """Each peer's buffer after this instant's sample (``(time, state, in_range)`` entries)."""
        own = self._own.Eval(context)
        old = context.get_abstract_state(self._history_index).get_value()
        out = []
        for i, port in enumerate(self._peers):
            peer = port.Eval(context)
            in_range = True
            if sensor.max_range_m < math.inf:
                in_range = math.hypot(peer[0] - own[0], peer[1] - own[1]) <= sensor.max_range_m
            out.append(Reports(tuple(h for h in old[i] if h[0] >= t - sensor.latency_s - 2 * self._period)
                               + ((t, tuple(peer.tolist()), in_range),)))
        return out

    def _calc_buffers(self, context, value) -> None:
        value.set_value(Shared(self._buffers(context, self.get_sensor(context), context.get_time())))

    def _calc(self, context, output) -> None:
        output.set_value(self.reports(context))

    def reports(self, context) -> tuple:
        """This instant's report of each peer (module docstring)."""
        t = context.get_time()
        sensor = self.get_sensor(context)
        if sensor.latency_s > 0.0:
            samples = [self._aged(buf, t, sensor) for buf in self._buffers_entry.EvalAbstract(context).get_value()]
        elif sensor.max_range_m == math.inf and _exact(sensor):
            # Every peer in range and reported as it is: _report's values without its per-peer
            # checks (a witness reads the reports at every step, of n - 1 peers each).
            n, t = self._dims, float(t)
            return tuple(PeerReport(t, peer[0:n].copy(), peer[6 : 6 + n].copy())
                         for peer in [port.Eval(context) for port in self._peers])
        else:
            own = self._own.Eval(context) if sensor.max_range_m < math.inf else None
            samples = []
            for port in self._peers:
                peer = port.Eval(context)
                in_range = (own is None or math.hypot(peer[0] - own[0], peer[1] - own[1]) <= sensor.max_range_m)
                samples.append((t, peer, in_range))
        return tuple(self._report(i, t, s, sensor) for i, s in enumerate(samples))

    @staticmethod
    def _aged(buffer, t: float, sensor: SensorConfig):
        old = [h for h in buffer if h[0] <= t - sensor.latency_s + LATENCY_TOLERANCE_S]
        if not old:
            return None
        return old[-1][0], np.array(old[-1][1]), old[-1][2]

    def _report(self, i: int, t: float, sample, sensor: SensorConfig) -> PeerReport | None:
        if sample is None or not sample[2]:
            return None
        sample_time, peer = sample[0], sample[1]
        n = self._dims
        p, v = peer[0:n].copy(), peer[6 : 6 + n].copy()
        if any(sensor.position_bias_m) or any(sensor.velocity_bias_m_s):
            p[0:2] += np.asarray(sensor.position_bias_m)
            v[0:2] += np.asarray(sensor.velocity_bias_m_s)
        noisy = sensor.position_noise_std_m > 0.0 or sensor.velocity_noise_std_m_s > 0.0
        if noisy or sensor.dropout_probability > 0.0:
            key = [sensor.seed, round(t / self._period)] + ([i] if i else [])
            rng = np.random.default_rng(key)
            if noisy:
                p[0:2] += sensor.position_noise_std_m * rng.standard_normal(2)
                v[0:2] += sensor.velocity_noise_std_m_s * rng.standard_normal(2)
            if sensor.dropout_probability > 0.0 and rng.random() < sensor.dropout_probability:
                return None
            if noisy and n == 3:  # after the horizontal draws: those stay the same bits
                p[2] += sensor.position_noise_std_m * rng.standard_normal()
                v[2] += sensor.velocity_noise_std_m_s * rng.standard_normal()
        return PeerReport(float(sample_time), p, v)

    def _update(self, context, state):
        sensor = self.get_sensor(context)
        if any(b is not None for b in context.get_abstract_parameter(self._broadcast_index).get_value()):
            state.get_mutable_abstract_state(self._heard_index).set_value(Shared(self._heard(context)))
        if sensor.latency_s > 0.0:
            state.get_mutable_abstract_state(self._history_index).set_value(
                self._buffers_entry.EvalAbstract(context).get_value())
        return EventStatus.Succeeded()


__all__ = ["ID_HISTORY_S", "PeerReport", "PeerSensor"]
