"""The closed loop as one ODE and its fixed-step RK4 integrator, compiled (numba).

State y (21,) = [q (7), eta_dot (4), F_hat (2), Psi_hat (8)]. The controller and both adaptation
laws are evaluated in every RK4 stage, so the adaptation states are integrated with the same
accuracy as the robot. Inputs per step are sampled in Python beforehand: the stage times of step i
are (t_i, t_i + h_i/2, t_i + h_i), and refs[i, k] = (X_d, X_d_dot, X_d_ddot) at stage k.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from app.control.laws import FORCE_ESTIMATE, LawWork, control_law_into, law_work
from app.model import planar
from app.model.linalg import put_into, quadratic_form, stage_kernel

N_STATE = 21
Q, ETA, F_HAT, PSI_HAT = slice(0, 7), slice(7, 11), slice(11, 13), slice(13, 21)

STATUS_OK, STATUS_NONFINITE, STATUS_SINGULAR, STATUS_JOINT_LIMIT = 0, 1, 2, 3
#: A joint rate above this [rad/s] (wheels: 50 m/s) can only be numerical divergence.
MAX_RATE = 1e3
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "diverged",
    STATUS_SINGULAR: "singular",
    STATUS_JOINT_LIMIT: "joint_limit",
}

#: Columns the output kernel fills, in order (see app.sim.recorder for the CSV schema).
OUTPUT_COLUMNS: tuple[str, ...] = (
    *("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2"),
    *("x_ee", "y_ee", "x_p", "y_p", "x_ee_d", "y_ee_d", "x_p_d", "y_p_d"),
    *("f_x", "f_y", "f_x_hat", "f_y_hat"),
    *("m_c_hat", "m_w_hat", "m_1_hat", "m_2_hat", "I_c_hat", "I_w_hat", "I_1_hat", "I_2_hat"),
    *("tau_r", "tau_l", "tau_1", "tau_2", "V"),
    *("theta_r_dot", "theta_l_dot", "theta_1_dot", "theta_2_dot"),
    *("e_x_ee", "e_y_ee", "e_x_p", "e_y_p", "edot_x_ee", "edot_y_ee", "edot_x_p", "edot_y_p"),
    *("s_x_ee", "s_y_ee", "s_x_p", "s_y_p"),
    *("f_x_est", "f_y_est", "det_J_e", "kinetic_energy"),
)


class PlantParams(NamedTuple):
    """The real robot: what only the simulator knows."""

    geo: np.ndarray  #: [r, b, d, L_a, L_1, L_2]
    beta: np.ndarray  #: (10,) planar inertial parameters, payload and scale included
    psi: np.ndarray  #: (8,) Psi of the plant (for Psi_tilde in V; scale included, payload not)


class Limits(NamedTuple):
    """When a run must stop."""

    arm: np.ndarray  #: (2, 2) rows theta_1, theta_2; columns lower, upper [rad]
    singular_sin: float  #: stop when |sin(theta_2)| falls below this


class Workspace(NamedTuple):
    """Every array a stage evaluation writes, allocated once per `rk4_steps` call (not per stage)."""

    kin: planar.Kinematics
    law: LawWork
    dyn: planar.DynamicsWork
    k: np.ndarray  #: (4, N_STATE) the RK4 stage derivatives k1..k4
    y_stage: np.ndarray  #: (N_STATE,) the state a stage is evaluated at
    M: np.ndarray  #: (4, 4) the plant's M_c (recorder rows)


@njit(cache=True)
def workspace():  # type: ignore[no-untyped-def]
    """A fresh Workspace."""
    return Workspace(
        planar.kinematics_work(),
        law_work(),
        planar.dynamics_work(),
        np.empty((4, N_STATE)),
        np.empty(N_STATE),
        np.empty((4, 4)),
    )


@stage_kernel()
def lyapunov(w, M_c, e, F, F_hat, psi, psi_hat, law):  # type: ignore[no-untyped-def]
    """V of (28), (36) or (47): 1/2 s^T M_x s + e^T Lambda K e [+ 1/2 F~^T K_f F~] [+ 1/2 Psi~^T K_u Psi~].

    A diagnostic of the simulator, not part of any controller: it uses the true M_x
    (s^T M_x s = w^T M_c w with w = J_e^-1 s and the true M_c), the true force and the true Psi.
    """
    gains = law.gains
    eKe = 0.0
    for i in range(4):
        eKe += gains.lam[i] * gains.K[i] * e[i] * e[i]
    V = 0.5 * quadratic_form(M_c, w) + eKe
    if law.force_source == FORCE_ESTIMATE:
        for i in range(2):
            V += 0.5 * gains.Kf[i] * (F[i] - F_hat[i]) ** 2
    if law.adapts:
        for i in range(8):
            V += 0.5 * gains.Ku[i] * (psi[i] - psi_hat[i]) ** 2
    return V


@stage_kernel()
def derivative_into(y, ref, F, F_sensor, law, plant, ws, y_dot):  # type: ignore[no-untyped-def]
    """y_dot of the closed loop into y_dot (the torques applied are left in ws.law.tau)."""
    q, eta_dot = y[0:7], y[7:11]
    kin = ws.kin
    planar.body_kinematics_into(q, eta_dot, plant.geo, kin)
    control_law_into(kin, eta_dot, y[11:13], y[13:21], F_sensor, ref[0], ref[1], ref[2], law, ws.law)
    planar.forward_dynamics_into(
        kin.P, kin.P_dot, kin.u, kin.rates, plant.geo, plant.beta, eta_dot, ws.law.tau, F, ws.dyn, y_dot[7:11]
    )
    planar.nullspace_velocity_into(q, eta_dot, plant.geo, y_dot[0:7])
    for i in range(2):
        y_dot[11 + i] = ws.law.F_hat_dot[i]
    for i in range(8):
        y_dot[13 + i] = ws.law.psi_hat_dot[i]


@njit(cache=True)
def closed_loop_derivative(y, ref, F, F_sensor, law, plant):  # type: ignore[no-untyped-def]
    """y_dot of the closed loop and the torques applied, for references ref (3, 4) and forces F."""
    ws = workspace()
    y_dot = np.empty(N_STATE)
    derivative_into(y, ref, F, F_sensor, law, plant, ws, y_dot)
    return y_dot, ws.law.tau


@stage_kernel()
def check_state(y, limits):  # type: ignore[no-untyped-def]
    """STATUS_* for a state: finite and not blowing up, away from the singularity, inside the limits."""
    for i in range(N_STATE):
        if not np.isfinite(y[i]):
            return STATUS_NONFINITE
    for i in range(7, 11):
        if abs(y[i]) > MAX_RATE:
            return STATUS_NONFINITE
    if abs(np.sin(y[6])) < limits.singular_sin:
        return STATUS_SINGULAR
    for j in range(2):
        if y[5 + j] < limits.arm[j, 0] or y[5 + j] > limits.arm[j, 1]:
            return STATUS_JOINT_LIMIT
    return STATUS_OK


@stage_kernel()
def rk4_step_into(y, h, refs, forces, sensors, law, plant, ws, y_next):  # type: ignore[no-untyped-def]
    """One classical RK4 step of size h from y into y_next; refs, forces, sensors at the 3 stage times."""
    k, ys = ws.k, ws.y_stage
    derivative_into(y, refs[0], forces[0], sensors[0], law, plant, ws, k[0])
    for stage, (c, node) in enumerate(((0.5 * h, 1), (0.5 * h, 1), (h, 2))):
        for j in range(N_STATE):
            ys[j] = y[j] + c * k[stage, j]
        derivative_into(ys, refs[node], forces[node], sensors[node], law, plant, ws, k[stage + 1])
    c = h / 6.0
    for j in range(N_STATE):
        y_next[j] = y[j] + c * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])


@stage_kernel()
def _integrate(y, y_next, hs, refs, forces, sensors, log_after, law, plant, limits, ws, rows):  # type: ignore[no-untyped-def]
    """The loop of `rk4_steps` on arrays it owns; returns (steps_done, status, rows_done)."""
    r = 0
    for i in range(hs.shape[0]):
        rk4_step_into(y, hs[i], refs[i], forces[i], sensors[i], law, plant, ws, y_next)
        status = check_state(y_next, limits)
        if status == STATUS_OK and np.sin(y[6]) * np.sin(y_next[6]) < 0.0:
            status = STATUS_SINGULAR  # theta_2 jumped across 0 or pi within one step
        if status != STATUS_OK:
            return i, status, r
        put_into(y, 0, y_next)
        if log_after[i]:
            outputs_into(y, refs[i, 2], forces[i, 2], sensors[i, 2], law, plant, ws, rows[r])
            r += 1
    return hs.shape[0], STATUS_OK, r


# nogil: the live app runs one simulation thread per student (lab mode); released, the compiled
# loop runs on a second core while Python (the web server, the render loop) holds the GIL.
@njit(cache=True, nogil=True)
def rk4_steps(y0, hs, refs, forces, sensors, log_after, law, plant, limits):  # type: ignore[no-untyped-def]
    """Integrate len(hs) RK4 steps; stop before a step that leaves a bad state.

    After each step i with log_after[i], a recorder row is computed from the step's end-stage inputs.
    Returns (y, steps_done, status, rows, rows_done, y_rejected); y is the last good state, never a
    bad one; y_rejected is the state the failing step produced (for the stop message).
    """
    n_rows = 0
    for i in range(log_after.shape[0]):
        if log_after[i]:
            n_rows += 1
    y, y_next = y0.copy(), np.empty(N_STATE)
    rows = np.empty((n_rows, len(OUTPUT_COLUMNS)))
    done, status, r = _integrate(y, y_next, hs, refs, forces, sensors, log_after, law, plant, limits, workspace(), rows)
    return y, done, status, rows, r, (y if status == STATUS_OK else y_next)


@stage_kernel()
def outputs_into(y, ref, F, F_sensor, law, plant, ws, out):  # type: ignore[no-untyped-def]
    """One recorder row (OUTPUT_COLUMNS) for state y, into out."""
    q, eta_dot = y[0:7], y[7:11]
    kin, lw = ws.kin, ws.law
    planar.body_kinematics_into(q, eta_dot, plant.geo, kin)
    control_law_into(kin, eta_dot, y[11:13], y[13:21], F_sensor, ref[0], ref[1], ref[2], law, lw)
    planar.reduced_inertia_into(kin.P, kin.u, plant.geo, plant.beta, ws.M)
    planar.solve_extended_jacobian_into(kin.P, lw.s, lw.w)
    V = lyapunov(lw.w, ws.M, lw.e, F, y[11:13], plant.psi, y[13:21], law)
    put_into(out, 0, q)
    put_into(out, 7, kin.X)
    put_into(out, 11, ref[0])
    put_into(out, 15, F)
    put_into(out, 17, lw.F_used)
    put_into(out, 19, y[13:21] if law.adapts else law.psi_nominal)
    put_into(out, 27, lw.tau)
    out[31] = V
    put_into(out, 32, eta_dot)
    put_into(out, 36, lw.e)
    put_into(out, 40, lw.e_dot)
    put_into(out, 44, lw.s)
    put_into(out, 48, y[11:13])
    out[50] = planar.extended_jacobian_det(kin.P)
    out[51] = 0.5 * quadratic_form(ws.M, eta_dot)


@njit(cache=True)
def closed_loop_outputs(y, ref, F, F_sensor, law, plant):  # type: ignore[no-untyped-def]
    """One recorder row (OUTPUT_COLUMNS) for state y."""
    out = np.empty(len(OUTPUT_COLUMNS))
    outputs_into(y, ref, F, F_sensor, law, plant, workspace(), out)
    return out


def kernels_cached(controller_file: bool = False) -> bool:
    """Whether numba has a cached build of the loop (False: the first run compiles, ~30 s).

    `controller_file`: also of the kernels a controller file's loop calls (its stage and row,
    app.sim.student_stage and student_row, and what its observation reads: app.control.obs_buffer and
    the task-space model, app.model.task_space).
    """
    kernels: list[Any] = [rk4_steps]
    if controller_file:
        from app.control import obs_buffer
        from app.model import task_space
        from app.sim import student_row, student_stage

        kernels += [obs_buffer.observe_state_into, obs_buffer.task_model_of, obs_buffer.regressor_of]
        kernels += [task_space.task_model_into, task_space.task_regressor_into]
        kernels += [student_stage.stage_into, student_stage.begin_into, student_stage.returns_finite]
        kernels += [student_row.row_into]
    for kernel in kernels:
        try:
            index = kernel._cache._cache_file._index_path  # numba internals
        except AttributeError:
            continue
        if not os.path.exists(index):
            return False
    return True
