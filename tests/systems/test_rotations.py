"""The 3-D rotations and Euler kinematics of drake_ca.core.rotations, checked against Drake."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from drake_ca.core.config import VehicleConfig
from drake_ca.core.rotations import (
    body_acceleration_from_rpy_ddot,
    body_rate_from_rpy_rate,
    desired_roll_pitch_yaw,
    euler_rate_to_body_moment,
    rotation_from_rpy,
    rpy_ddot_from_body_acceleration,
    rpy_rate_from_body_rate,
)
from drake_ca.systems.plant import MakeQuadrotorPlant

VEHICLE = VehicleConfig()


def test_rpy_conversions_match_drake_roll_pitch_yaw():
    rng = np.random.default_rng(3)
    for _ in range(20):
        rpy = rng.uniform(-1.3, 1.3, 3)
        rpy_dot, rpy_ddot = rng.normal(size=3) * 3, rng.normal(size=3) * 10
        drake = RollPitchYaw(rpy)
        np.testing.assert_allclose(rotation_from_rpy(rpy), drake.ToRotationMatrix().matrix(),
                                   atol=1e-15)
        w = body_rate_from_rpy_rate(rpy, rpy_dot)
        np.testing.assert_allclose(w, drake.CalcAngularVelocityInChildFromRpyDt(rpy_dot),
                                   atol=1e-14)
        np.testing.assert_allclose(rpy_rate_from_body_rate(rpy, w), rpy_dot, atol=1e-12)
        w_dot = body_acceleration_from_rpy_ddot(rpy, rpy_dot, rpy_ddot)
        # Drake's Python binding has the parent-frame version: alpha_W = R alpha_B.
        alpha_world = drake.ToRotationMatrix().matrix() @ w_dot
        np.testing.assert_allclose(
            drake.CalcRpyDDtFromRpyDtAndAngularAccelInParent(rpy_dot, alpha_world), rpy_ddot,
            atol=1e-10)
        np.testing.assert_allclose(rpy_ddot_from_body_acceleration(rpy, rpy_dot, w_dot),
                                   rpy_ddot, atol=1e-10)


def test_rotation_is_vectorised_over_leading_axes():
    rpy = np.random.default_rng(4).uniform(-1.0, 1.0, (2, 5, 3))
    stacked = rotation_from_rpy(rpy)
    assert stacked.shape == (2, 5, 3, 3)
    np.testing.assert_array_equal(stacked[1, 3], rotation_from_rpy(rpy[1, 3]))


def test_desired_attitude_points_thrust_along_force():
    force = np.array([3.0, -2.0, 9.0])
    rpy = desired_roll_pitch_yaw(force, 0.4)
    rotation = RollPitchYaw(rpy).ToRotationMatrix().matrix()
    np.testing.assert_allclose(rotation[:, 2], force / np.linalg.norm(force), atol=1e-12)
    assert rpy[2] == pytest.approx(0.4)


def test_moment_inverts_plant_rotational_dynamics():
    plant = MakeQuadrotorPlant(VEHICLE)
    context = plant.CreateDefaultContext()
    x = np.zeros(12)
    x[3:6], x[9:12] = [0.3, -0.2, 1.0], [0.5, -0.4, 0.7]
    rpy_ddot = np.array([2.0, -1.0, 0.5])
    m = euler_rate_to_body_moment(x[3:6], x[9:12], rpy_ddot, VEHICLE.inertia_kg_m2)
    # Rotor thrusts for T = 20 N and M, solved from Drake's "+" layout written out by hand:
    # T = sum u, Mx = L (u1 - u3), My = L (u2 - u0), Mz = kM (u0 - u1 + u2 - u3).
    arm, k_m = VEHICLE.arm_length_m, VEHICLE.yaw_moment_coefficient_m
    layout = np.array([[1.0, 1.0, 1.0, 1.0], [0.0, arm, 0.0, -arm], [-arm, 0.0, arm, 0.0],
                       [k_m, -k_m, k_m, -k_m]])
    u = np.linalg.solve(layout, np.r_[20.0, m])
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, u)
    np.testing.assert_allclose(plant.EvalTimeDerivatives(context).CopyToVector()[9:12],
                               rpy_ddot, atol=1e-9)
