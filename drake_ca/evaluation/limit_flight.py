"""Flying a physical-limit plan open loop on both Drake plants, and what is read off the flight.

Used by :mod:`drake_ca.evaluation.limit` (the collocation solutions) and
:mod:`drake_ca.evaluation.limit_vertical` (the closed-form vertical split): both plants are
simulated in one Drake diagram on given rotor input trajectories from given initial states.
With a rotor lag each plant is :func:`~drake_ca.systems.plant.MakeRotorPlant` (the commands
through the lag): its state is 16 long, the rotor thrusts last (a 12-state start holds them at
hover thrust).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from drake_ca.core.config import EncounterConfig
from drake_ca.systems.plant import STATE_SIZE, MakeRotorPlant, hover_thrust_n


def min_separation(pa: np.ndarray, pb: np.ndarray) -> tuple[float, int]:
    """Smallest distance between position columns ``pa`` and ``pb`` (3, n), and its index."""
    d = np.linalg.norm(pa - pb, axis=0)
    i = int(np.argmin(d))
    return float(d[i]), i


def tilt_deg(x: np.ndarray) -> np.ndarray:
    """Tilt (angle between body z and world z, deg) of plant states ``x`` (12, n):
    ``arccos(cos(roll) cos(pitch))``."""
    return np.degrees(np.arccos(np.clip(np.cos(x[3]) * np.cos(x[4]), -1.0, 1.0)))


def simulate_open_loop(config: EncounterConfig, u_trajs, x0s, horizon_s: float, samples: int = 4000):
    """Fly both plants in Drake on the given rotor input trajectories; return (t, xa, xb).

    RK3 at target accuracy 1e-10 with steps of at most 1 ms; states sampled at ``samples``
    equally spaced instants over ``[0, horizon_s]`` (12 rows, or 16 with a rotor lag: the
    rotor thrusts last; a 12-state start of a lagged plant starts its rotors at hover thrust).
    """
    builder = DiagramBuilder()
    plants = []
    lagged = config.vehicle.motor_time_constant_s > 0.0
    size = STATE_SIZE + (4 if lagged else 0)
    x0s = [np.concatenate([x0, np.full(size - len(x0), hover_thrust_n(config.vehicle))]) for x0 in x0s]
    for name, u in zip(("a", "b"), u_trajs, strict=False):
        plant = builder.AddNamedSystem(f"{name}_plant", MakeRotorPlant(config.vehicle))
        src = builder.AddNamedSystem(f"{name}_rotors", TrajectorySource(u))
        builder.Connect(src.get_output_port(0), plant.get_input_port(0))
        plants.append(plant)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = [p.GetMyMutableContextFromRoot(ctx) for p in plants]
    for c, x0 in zip(pctx, x0s, strict=False):
        c.SetContinuousState(x0)
    integ = sim.get_mutable_integrator()
    integ.set_target_accuracy(1e-10)
    integ.set_maximum_step_size(1e-3)
    sim.Initialize()
    t = np.linspace(0.0, horizon_s, samples)
    xa, xb = np.zeros((size, samples)), np.zeros((size, samples))
    for j, tj in enumerate(t):
        if tj > 0.0:
            sim.AdvanceTo(tj)
        xa[:, j] = pctx[0].get_continuous_state_vector().CopyToVector()
        xb[:, j] = pctx[1].get_continuous_state_vector().CopyToVector()
    return t, xa, xb
