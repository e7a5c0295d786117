"""How a UAV observes its peer: the sensor model of the decision system (:class:`ObservationModel`).

A frozen keyword-only dataclass of the sensor's errors, latency, dropout, range, estimator and
the monitor's settings; :mod:`drake_ca.systems.decision` draws and uses the reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.errors import InputError, check_range
from drake_ca.core.estimation import check_estimator


@dataclass(frozen=True, kw_only=True)
class ObservationModel:
    """How a UAV observes its peer (default perfect).

    Each report (one per check) is the peer's horizontal position and velocity ``latency_s``
    old, plus a per-encounter constant bias (``position_bias_m``, ``velocity_bias_m_s``: the
    realised 2-vectors, drawn by the caller) plus white Gaussian noise of std
    ``position_noise_std_m`` / ``velocity_noise_std_m_s`` per axis, drawn from
    ``default_rng([seed, tick])``; a report is lost with probability ``dropout_probability``
    (drawn from the same generator, after the noise). The own state is measured exactly.
    ``max_range_m``: the sensor's range; a sample taken while the true horizontal separation
    exceeds it is no report (default unlimited, as before).
    ``estimator``: how the reports become the peer's *current* state
    (:mod:`drake_ca.core.estimation`): ``"none"`` uses the latest report as if current (as
    before, bit for bit), ``"predict"`` predicts it to now at constant velocity from its sample
    time, ``"kalman"`` runs a constant-velocity Kalman filter with R from the noise stds. With
    ``"predict"``/``"kalman"`` a lost or out-of-range report is bridged by the prediction.

    Vertical family (``vc``): a report also holds the peer's altitude and climb rate, with
    the same noise stds on z and vz (drawn after the horizontal noise and the dropout draw, so
    the horizontal report is the same, bit for bit); the bias is horizontal only (z bias 0);
    the estimators run an independent vertical channel (:mod:`drake_ca.core.estimation`).
    ``monitor`` (``vc`` only; no effect for the lateral families): keep sensing after the
    decision and escape when the predicted separation falls below d_col +
    ``monitor_margin_m`` (module docstring, docs/safety.md "Monitor"). False is the paper's
    decide-once, bit for bit. ``monitor_period_s``: after the decision the monitor takes a
    report every this long (a multiple of the sensor period, rounded; each report is a forced
    integrator step, so the 100 Hz of the decision would cost 3x in flight time).
    """

    position_noise_std_m: float = 0.0
    velocity_noise_std_m_s: float = 0.0
    latency_s: float = 0.0
    seed: int = 0
    position_bias_m: tuple = (0.0, 0.0)
    velocity_bias_m_s: tuple = (0.0, 0.0)
    dropout_probability: float = 0.0
    max_range_m: float = math.inf
    estimator: str = "none"
    monitor: bool = False
    monitor_margin_m: float = 0.3
    monitor_period_s: float = 0.03
    monitor_until_clear_m: float = 0.0
    """0: the monitor stops once its predicted closest approach has passed. > 0: it goes on
    while the peer's horizontal distance is below d_col + monitor_margin_m + this (near
    parallel the predicted closest approach is noise), and an escape then holds at least
    1 s (docs/safety.md, "Campaign at R_req"). Not used by the committed campaign."""
    monitor_hold_clear_m: float = 0.0
    """0: an escape's (or the decision's) hold ends when planned. > 0: while the peer's
    horizontal distance is below d_col + monitor_margin_m + this, the monitor goes on (also
    after its escapes) and keeps a held offset until the estimated relative motion has taken
    the peer out of that distance (at most ``MAX_HOLD_S``); an extension is not an escape."""
    monitor_early_vz_m_s: float = 0.0
    """0: nothing happens before the grace. > 0: a peer whose estimated climb rate is above
    this in the own plan's sense (incoherent roles) is acted on at once, without the grace:
    the tie-break's loser reverses, the winner keeps its plan."""
    monitor_confirm_role: bool = False
    """Take the decision again at the last report before its push starts (the plan is still
    level), with the peer's mean reported velocity since the decision, and adopt it if its
    role differs (docs/safety.md, "Monitor"). Off: the decision's role stands."""

    @property
    def perfect(self) -> bool:
        """No noise, no bias, no latency and no dropout."""
        return not (self.position_noise_std_m or self.velocity_noise_std_m_s or self.latency_s
                    or self.dropout_probability or any(self.position_bias_m)
                    or any(self.velocity_bias_m_s))

    def __post_init__(self) -> None:
        for name in ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s"):
            check_range(name, getattr(self, name), 0.0, math.inf)
        check_range("dropout_probability", self.dropout_probability, 0.0, 1.0, high_open=True)
        if not self.max_range_m > 0.0:
            raise ValueError(f"max_range_m={self.max_range_m!r} must be > 0")
        check_estimator(self.estimator)
        if not isinstance(self.monitor, (bool, np.bool_)):
            raise ValueError(f"monitor={self.monitor!r} must be true or false")
        check_range("monitor_margin_m", self.monitor_margin_m, 0.0, 10.0)
        check_range("monitor_period_s", self.monitor_period_s, 0.0, 0.5, low_open=True)
        check_range("monitor_until_clear_m", self.monitor_until_clear_m, 0.0, 100.0)
        check_range("monitor_hold_clear_m", self.monitor_hold_clear_m, 0.0, 100.0)
        check_range("monitor_early_vz_m_s", self.monitor_early_vz_m_s, 0.0, 10.0)
        if not isinstance(self.monitor_confirm_role, bool):
            raise InputError(f"monitor_confirm_role={self.monitor_confirm_role!r} is not allowed; use true or false")
        for name in ("position_bias_m", "velocity_bias_m_s"):
            value = tuple(float(x) for x in getattr(self, name))
            if len(value) != 2:
                raise ValueError(f"{name}={getattr(self, name)!r} must be a 2-vector")
            check_range(name, value, -math.inf, math.inf)
            object.__setattr__(self, name, value)


__all__ = ["ObservationModel"]
