"""The compiled closed form (`app.model.planar`) against the pinocchio reference, and energy balance.

The simulator runs the planar kernel, so it must agree with `DynamicsModel` to round-off at random
states, for the URDF's parameters and for a modified plant (payload + scaled inertias) whose
planar parameters beta are read from the modified pinocchio model. The energy tests integrate the
reduced dynamics (14) with the kernel, as the simulator does: with tau = 0 and F = 0 the kinetic
energy is a constant of motion (ideal nonholonomic constraints do no work); with inputs its rate is
the input power eta_dot^T tau + (J eta_dot)^T F.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.model import planar
from app.model.dynamics import controller_model
from app.model.kinematics import nullspace_basis
from app.model.parameters import beta_from_model, model_with_psi, psi_from_model, psi_to_beta

PLANTS = ("plant", "modified_plant")


@pytest.fixture(params=PLANTS)
def model_and_beta(request):
    """(DynamicsModel, beta read from its pinocchio model) for the exact and the modified plant."""
    dyn = request.getfixturevalue(request.param)
    return dyn, beta_from_model(dyn.model)


def kernel(q: np.ndarray, eta_dot: np.ndarray, geo: np.ndarray):
    return planar.body_kinematics(q, eta_dot, geo)


# -- kinematics ---------------------------------------------------------------------------------
def test_kinematics_match_pinocchio(plant, robot, geo, states):
    """X = h(q), J_e, J_e_dot and q_dot = S eta_dot."""
    for q, eta_dot in states:
        X, P, P_dot, _, _ = kernel(q, eta_dot, geo)
        np.testing.assert_allclose(X, plant.extended_task(q), atol=1e-14)
        np.testing.assert_allclose(planar.extended_jacobian(P), plant.extended_jacobian(q), atol=1e-14)
        np.testing.assert_allclose(
            planar.extended_jacobian_dot(P_dot), plant.extended_jacobian_dot(q, eta_dot), atol=1e-13
        )
        expected = nullspace_basis(q, robot.geometry) @ eta_dot
        np.testing.assert_allclose(planar.nullspace_velocity(q, eta_dot, geo), expected, atol=1e-15)


def test_wheel_points_roll_forward(robot, geo, states):
    """Each wheel centre moves at r theta_dot along the heading (P rows of the wheels)."""
    r = robot.geometry.r
    for q, eta_dot in states:
        _, P, _, _, _ = kernel(q, eta_dot, geo)
        heading = np.array([np.cos(q[2]), np.sin(q[2])])
        np.testing.assert_allclose(P[planar.WHEEL_R] @ eta_dot, r * eta_dot[0] * heading, atol=1e-15)
        np.testing.assert_allclose(P[planar.WHEEL_L] @ eta_dot, r * eta_dot[1] * heading, atol=1e-15)


def test_extended_jacobian_solves(geo, states):
    rng = np.random.default_rng(11)
    for q, eta_dot in states:
        _, P, _, _, _ = kernel(q, eta_dot, geo)
        J_e, y = planar.extended_jacobian(P), rng.normal(size=4)
        np.testing.assert_allclose(planar.solve_extended_jacobian(P, y), np.linalg.solve(J_e, y), rtol=1e-10)
        np.testing.assert_allclose(
            planar.solve_extended_jacobian_transpose(P, y), np.linalg.solve(J_e.T, y), rtol=1e-10
        )


# -- dynamics -----------------------------------------------------------------------------------
def test_reduced_dynamics_match_pinocchio(model_and_beta, geo, states):
    """M_c, C_c(q, eta_dot) eta_r (same factorization as pinocchio's), E_c = J^T and forward dynamics."""
    dyn, beta = model_and_beta
    rng = np.random.default_rng(12)
    for q, eta_dot in states:
        _, P, P_dot, u, rates = kernel(q, eta_dot, geo)
        red = dyn.reduced_dynamics(q, eta_dot)
        M_c = planar.reduced_inertia(P, P_dot, u, rates, geo, beta)
        np.testing.assert_allclose(M_c, red.M_c, atol=1e-13)
        a, v = rng.normal(size=4), rng.normal(size=4)
        Y_c = planar.reduced_regressor(P, P_dot, u, rates, geo, a, v)
        np.testing.assert_allclose(Y_c @ beta, red.M_c @ a + red.C_c @ v, atol=1e-12)
        np.testing.assert_allclose(P[planar.EE].T, red.E_c, atol=1e-14)
        tau, F = rng.normal(0.0, 5.0, 4), rng.normal(0.0, 30.0, 2)
        eta_ddot = planar.forward_dynamics(P, P_dot, u, rates, geo, beta, eta_dot, tau, F)
        np.testing.assert_allclose(eta_ddot, dyn.forward_dynamics(q, eta_dot, tau, F), rtol=1e-10, atol=1e-10)


def test_task_space_regressor_matches_pinocchio(model_and_beta, robot, geo, states):
    """J_e^-T Y_c(eta_ddot_r, eta_dot_r) Pi = DynamicsModel.regressor (Property 6).

    eta_dot_r = J_e^-1 X_dot_r, eta_ddot_r = J_e^-1 (X_ddot_r - J_e_dot eta_dot_r), Eq. (21).
    The regressor depends on the kinematics only, so it is the same for both plants.
    """
    dyn, _ = model_and_beta
    g = robot.geometry
    Pi = psi_to_beta(g.L_c1, g.L_c2)
    rng = np.random.default_rng(13)
    for q, eta_dot in states:
        _, P, P_dot, u, rates = kernel(q, eta_dot, geo)
        Xdr, Xddr = rng.normal(size=4), rng.normal(size=4)
        eta_dot_r = planar.solve_extended_jacobian(P, Xdr)
        eta_ddot_r = planar.solve_extended_jacobian(P, Xddr - planar.extended_jacobian_dot(P_dot) @ eta_dot_r)
        Y_c = planar.reduced_regressor(P, P_dot, u, rates, geo, eta_ddot_r, eta_dot_r) @ Pi
        Y = np.column_stack([planar.solve_extended_jacobian_transpose(P, col) for col in Y_c.T])
        np.testing.assert_allclose(Y, dyn.regressor(q, eta_dot, Xdr, Xddr), atol=1e-10)


# -- parameters -----------------------------------------------------------------------------------
def test_beta_is_pi_psi_for_psi_models(robot, plant):
    """beta = Pi Psi for the URDF and for any model built from a Psi."""
    g = robot.geometry
    Pi = psi_to_beta(g.L_c1, g.L_c2)
    np.testing.assert_allclose(beta_from_model(plant.model), Pi @ psi_from_model(plant.model), rtol=1e-15)
    psi = np.random.default_rng(14).uniform(0.05, 5.0, 8)
    np.testing.assert_allclose(beta_from_model(model_with_psi(robot, psi)), Pi @ psi, rtol=1e-15)
    np.testing.assert_allclose(psi_from_model(controller_model(robot, psi).model), psi, rtol=1e-15)


def test_payload_leaves_the_psi_family(robot, modified_plant):
    """A payload moves link 2's centre of mass: no Psi has the modified plant's beta."""
    g = robot.geometry
    Pi = psi_to_beta(g.L_c1, g.L_c2)
    beta = beta_from_model(modified_plant.model)
    psi_fit, *_ = np.linalg.lstsq(Pi, beta, rcond=None)
    assert np.linalg.norm(Pi @ psi_fit - beta) > 0.1


# -- energy -------------------------------------------------------------------------------------
def _derivative(q, eta_dot, geo, beta, tau, F):
    _, P, P_dot, u, rates = planar.body_kinematics(q, eta_dot, geo)
    eta_ddot = planar.forward_dynamics(P, P_dot, u, rates, geo, beta, eta_dot, tau, F)
    return planar.nullspace_velocity(q, eta_dot, geo), eta_ddot


def _energy_and_power(q, eta_dot, geo, beta, tau, F) -> tuple[float, float]:
    """E = 1/2 eta_dot^T M_c eta_dot and the input power eta_dot^T tau + (J eta_dot)^T F."""
    _, P, P_dot, u, rates = planar.body_kinematics(q, eta_dot, geo)
    M_c = planar.reduced_inertia(P, P_dot, u, rates, geo, beta)
    return 0.5 * eta_dot @ M_c @ eta_dot, eta_dot @ tau + (P[planar.EE] @ eta_dot) @ F


def integrate_rk4(q, eta_dot, geo, beta, tau, F, dt: float, n_steps: int):
    """Fixed-step RK4 of (q, eta_dot); returns E and the input power at every step (n_steps + 1,)."""
    energy, power = np.empty(n_steps + 1), np.empty(n_steps + 1)
    energy[0], power[0] = _energy_and_power(q, eta_dot, geo, beta, tau, F)
    for i in range(n_steps):
        k1q, k1e = _derivative(q, eta_dot, geo, beta, tau, F)
        k2q, k2e = _derivative(q + 0.5 * dt * k1q, eta_dot + 0.5 * dt * k1e, geo, beta, tau, F)
        k3q, k3e = _derivative(q + 0.5 * dt * k2q, eta_dot + 0.5 * dt * k2e, geo, beta, tau, F)
        k4q, k4e = _derivative(q + dt * k3q, eta_dot + dt * k3e, geo, beta, tau, F)
        q = q + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        eta_dot = eta_dot + dt / 6.0 * (k1e + 2 * k2e + 2 * k3e + k4e)
        energy[i + 1], power[i + 1] = _energy_and_power(q, eta_dot, geo, beta, tau, F)
    return energy, power


@pytest.mark.parametrize("which", [0, 1])
def test_kinetic_energy_is_conserved_without_inputs(geo, beta, states, which):
    """tau = 0, F = 0: 10 s of RK4 at 1 ms keeps E = 1/2 eta_dot^T M_c eta_dot to 1e-9 relative."""
    q, eta_dot = states[which]
    energy, _ = integrate_rk4(q, eta_dot, geo, beta, np.zeros(4), np.zeros(2), dt=1e-3, n_steps=10_000)
    assert energy[0] > 0.1  # a real motion: wheels up to 5 rad/s, arm up to 1.5 rad/s
    assert np.abs(energy - energy[0]).max() <= 1e-9 * energy[0]


def test_energy_rate_is_the_input_power_along_a_trajectory(geo, beta, states):
    """E(T) - E(0) = integral of eta_dot^T tau + (J eta_dot)^T F over 1 s of constant tau, F."""
    q, eta_dot = states[2]
    tau, F = np.array([0.8, -0.5, 1.5, -0.7]), np.array([50.0, 20.0])
    dt, n = 1e-3, 1000
    energy, power = integrate_rk4(q, eta_dot, geo, beta, tau, F, dt=dt, n_steps=n)
    work = dt / 3.0 * (power[0] + 4.0 * power[1:-1:2].sum() + 2.0 * power[2:-1:2].sum() + power[-1])  # Simpson
    assert abs(energy[-1] - energy[0]) > 1.0  # the inputs do change the energy
    assert energy[-1] - energy[0] == pytest.approx(work, rel=1e-8)


def test_energy_rate_is_the_input_power_pointwise(geo, beta, states):
    """dE/dt = eta_dot^T M_c eta_ddot + 1/2 eta_dot^T M_c_dot eta_dot, M_c_dot by central differences."""
    rng = np.random.default_rng(15)
    h = 1e-6
    for q, eta_dot in states:
        tau, F = rng.normal(0.0, 5.0, 4), rng.normal(0.0, 30.0, 2)
        q_dot, eta_ddot = _derivative(q, eta_dot, geo, beta, tau, F)

        def M_c(x):
            _, P, P_dot, u, rates = planar.body_kinematics(x, np.zeros(4), geo)  # M_c depends on q only
            return planar.reduced_inertia(P, P_dot, u, rates, geo, beta)

        M_c_dot = (M_c(q + h * q_dot) - M_c(q - h * q_dot)) / (2 * h)
        rate = eta_dot @ M_c(q) @ eta_ddot + 0.5 * eta_dot @ M_c_dot @ eta_dot
        _, power = _energy_and_power(q, eta_dot, geo, beta, tau, F)
        assert rate == pytest.approx(power, abs=1e-7)


def test_small_linear_algebra_helpers(plant, geo, beta, states):
    """The BLAS-free helpers the kernels use agree with numpy (M_c is the SPD matrix they solve)."""
    rng = np.random.default_rng(16)
    for q, eta_dot in states[:4]:
        _, P, P_dot, u, rates = kernel(q, eta_dot, geo)
        M_c = planar.reduced_inertia(P, P_dot, u, rates, geo, beta)
        A, x = rng.normal(size=(4, 3)), rng.normal(size=4)
        np.testing.assert_allclose(planar.matvec(A.T, x), A.T @ x, atol=1e-13)
        np.testing.assert_allclose(planar.rmatvec(A, x), A.T @ x, atol=1e-13)
        np.testing.assert_allclose(planar.solve_spd(M_c, x), np.linalg.solve(M_c, x), rtol=1e-10)
