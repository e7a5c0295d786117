"""Estimating the peer's *current* state from timestamped reports (pure numpy).

A sensor report holds the peer's position and velocity at its *sample time* ``t_s``, which
is ``latency_s`` before the instant the UAV uses it. Three estimators (``ESTIMATORS``):

* ``"none"``: use the latest report as if it were current (the paper's and the project's
  original behaviour; at 90 deg and 200 ms it shifts the predicted miss by
  V * 0.2 s * sin 45 deg, about 2.4 m, more than d_col).
* ``"predict"``: constant-velocity prediction of the latest report to the current time,
  ``p + v (t - t_s)``. Exact for straight flight; a lost report is bridged by predicting the
  last one received.
* ``"kalman"``: a constant-velocity Kalman filter on the state ``[x, y, vx, vy]`` with the
  report (position and velocity) as measurement (H = I), measurement noise
  ``diag(sigma_p^2, sigma_p^2, sigma_v^2, sigma_v^2)`` from the observation model, and
  process noise a white acceleration of spectral density ``q`` per axis
  (:data:`WHITE_ACCELERATION_PSD_M2_S3`), i.e. per axis ``Q = q [[dt^3/3, dt^2/2],
  [dt^2/2, dt]]``. The posterior is kept at the latest sample time; the estimate used is its
  prediction to the current time, so a lost report is bridged the same way.

Channels: the filter works on any number of independent axes (``dims``, inferred from the
report's length): the horizontal channel ``[x, y, vx, vy]`` (every family, the only one for the
lateral families) and, for the vertical family, a second, independent vertical channel
``[z, vz]`` with the same stds and process noise (the axes of the 4-state filter are independent
too, so a 6-state filter would differ only by rounding; two channels keep the horizontal one
bit for bit what it was).

Why numpy and not filterpy: the filter is ~30 lines here, and filterpy's last release
(1.4.5) is of October 2018; a dependency for so little, unmaintained since, is not worth it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.portable import matmul, matvec, solve_spd

ESTIMATORS = ("none", "predict", "kalman")
"""Values of ``ObservationModel.estimator`` (module docstring)."""
WHITE_ACCELERATION_PSD_M2_S3 = 0.1
"""Process noise of the Kalman filter: white-acceleration spectral density per axis. 0.1 m^2/s^3
lets the velocity wander about 0.3 m/s per sqrt(s): the peer flies straight until it
maneuvers. At 100 Hz and sigma_v = 0.1 m/s the velocity gain settles near 0.27 (a memory of
about 4 reports), so the filter roughly halves the velocity noise and still follows a
maneuvering peer within ~40 ms."""


def check_estimator(value) -> str:
    """``value`` if it is one of :data:`ESTIMATORS`, else a one-line ValueError."""
    if value not in ESTIMATORS:
        raise ValueError(f"estimator={value!r} is not allowed; use one of {', '.join(ESTIMATORS)}")
    return value


@dataclass(frozen=True)
class PeerEstimate:
    """The estimator's memory: the state ``[positions..., velocities...]`` (``[x, y, vx, vy]``
    for the horizontal channel, ``[z, vz]`` for the vertical one) at ``time_s`` (the latest
    report's sample time) and, for the filter, its covariance (None for ``"predict"``)."""

    time_s: float
    state: tuple
    covariance: tuple | None = None

    def __deepcopy__(self, memo) -> PeerEstimate:
        return self  # immutable (Drake deep-copies abstract state at every state copy)

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(position, velocity)`` predicted to ``t_s`` at constant velocity."""
        x = np.asarray(self.state, dtype=float)
        n = len(x) // 2
        p, v = x[0:n].copy(), x[n : 2 * n].copy()
        dt = t_s - self.time_s
        if dt:  # dt == 0: the report itself, bit for bit
            p = p + v * dt
        return p, v


def cv_transition(dt_s: float, dims: int = 2) -> np.ndarray:
    """Constant-velocity transition of ``[positions, velocities]`` (``dims`` axes) over ``dt_s``."""
    f = np.eye(2 * dims)
    for i in range(dims):
        f[i, i + dims] = dt_s
    return f


def cv_process_noise(dt_s: float, psd_m2_s3: float, dims: int = 2) -> np.ndarray:
    """Process noise of a white acceleration of spectral density ``psd_m2_s3`` per axis."""
    q = np.zeros((2 * dims, 2 * dims))
    for i in range(dims):
        q[i, i] = dt_s**3 / 3.0
        q[i, i + dims] = q[i + dims, i] = dt_s**2 / 2.0
        q[i + dims, i + dims] = dt_s
    return psd_m2_s3 * q


def predict_update(previous: PeerEstimate | None, *, sample_time_s: float, position, velocity
                   ) -> PeerEstimate:
    """``"predict"``: the estimate is simply the latest report (predicted when used)."""
    z = np.concatenate([np.atleast_1d(np.asarray(position, float)), np.atleast_1d(np.asarray(velocity, float))])
    return PeerEstimate(float(sample_time_s), tuple(z.tolist()))


def kalman_update(previous: PeerEstimate | None, *, sample_time_s: float, position, velocity,
                  position_std_m: float, velocity_std_m_s: float,
                  psd_m2_s3: float = WHITE_ACCELERATION_PSD_M2_S3) -> PeerEstimate:
    """One filter step: predict ``previous`` to ``sample_time_s`` and fuse the report.

    The first report initialises the filter at the report with covariance R. A report whose
    sample time is not after the estimate's (a repeat) leaves the estimate unchanged. The
    channel has as many axes as ``position`` has entries (2 horizontal, 1 vertical).
    """
    z = np.concatenate([np.atleast_1d(np.asarray(position, float)), np.atleast_1d(np.asarray(velocity, float))])
    n = len(z) // 2
    r = np.diag([position_std_m**2] * n + [velocity_std_m_s**2] * n)
    if previous is None:
        return PeerEstimate(float(sample_time_s), tuple(z.tolist()), tuple(map(tuple, r)))
    dt = sample_time_s - previous.time_s
    if not dt > 0.0:
        return previous
    f = cv_transition(dt, n)
    x = matvec(f, np.asarray(previous.state, float))
    p = matmul(matmul(f, np.asarray(previous.covariance, float)), f.T) + cv_process_noise(dt, psd_m2_s3, n)
    s = p + r  # innovation covariance (H = I)
    k = solve_spd(s.T, p.T).T  # K = P S^-1 (S, P symmetric)
    x = x + matvec(k, z - x)
    ik = np.eye(2 * n) - k
    p = matmul(matmul(ik, p), ik.T) + matmul(matmul(k, r), k.T)  # Joseph form: symmetric, PSD
    return PeerEstimate(float(sample_time_s), tuple(x.tolist()), tuple(map(tuple, p)))


@dataclass(frozen=True)
class LatestReport:
    """``"none"``: the latest report is the peer's current state; none this tick is no track."""

    name = "none"
    bridges = False
    """Whether a tick without a report keeps a track (by prediction)."""

    def update(self, previous, *, sample_time_s, position, velocity):
        return predict_update(previous, sample_time_s=sample_time_s, position=position, velocity=velocity)

    def current(self, estimate: PeerEstimate, t_s: float):
        """The report's own position and velocity, not moved to ``t_s``."""
        x = np.asarray(estimate.state, dtype=float)
        n = len(x) // 2
        return x[0:n].copy(), x[n : 2 * n].copy()


@dataclass(frozen=True)
class ConstantVelocityPredictor:
    """``"predict"``: the latest report predicted to now at constant velocity."""

    name = "predict"
    bridges = True

    def update(self, previous, *, sample_time_s, position, velocity):
        return predict_update(previous, sample_time_s=sample_time_s, position=position, velocity=velocity)

    def current(self, estimate: PeerEstimate, t_s: float):
        return estimate.at(t_s)


@dataclass(frozen=True)
class KalmanFilter:
    """``"kalman"``: the constant-velocity Kalman filter, R from the sensor's noise stds."""

    position_std_m: float
    velocity_std_m_s: float
    psd_m2_s3: float = WHITE_ACCELERATION_PSD_M2_S3
    name = "kalman"
    bridges = True

    def update(self, previous, *, sample_time_s, position, velocity):
        return kalman_update(previous, sample_time_s=sample_time_s, position=position, velocity=velocity,
                             position_std_m=self.position_std_m, velocity_std_m_s=self.velocity_std_m_s,
                             psd_m2_s3=self.psd_m2_s3)

    def current(self, estimate: PeerEstimate, t_s: float):
        return estimate.at(t_s)


def make_estimator(name: str, *, position_std_m: float = 0.0, velocity_std_m_s: float = 0.0):
    """The estimator object ``name`` (:data:`ESTIMATORS`) selects, for a sensor of these stds."""
    check_estimator(name)
    if name == "kalman":
        return KalmanFilter(position_std_m, velocity_std_m_s)
    return ConstantVelocityPredictor() if name == "predict" else LatestReport()


__all__ = ["ESTIMATORS", "WHITE_ACCELERATION_PSD_M2_S3", "ConstantVelocityPredictor", "KalmanFilter",
           "LatestReport", "PeerEstimate", "check_estimator", "cv_process_noise", "cv_transition",
           "kalman_update", "make_estimator", "predict_update"]
