"""The compiled half of a controller file's RK4 stage: everything between two `control(obs)` calls.

`app.sim.student_loop` calls the file once per stage and this module once per stage:
`stage_into` checks the returned arrays' lengths and values, saturates tau, evaluates the plant's
rates (7) and (14) at the stage's state, and then either forms the next stage's state and fills the
next `obs` buffer (`app.control.obs_buffer`), or, after the fourth stage, combines the RK4 step,
checks the new state with the compiled loop's `check_state` and observes it for the next step.
The arithmetic is the compiled loop's (`app.sim.closed_loop.rk4_step_into`), so a file that
implements a built-in law reproduces it to round-off.

Its state is one flat float64 workspace per loop (`workspace`), private to the simulator: the
file never sees it, so nothing it does to an `obs` array reaches the integration. The kernels run
without numba's runtime (`app.model.linalg.stage_kernel`) and allocate nothing.
"""

from __future__ import annotations

import numpy as np
from numba import types

from app.control import obs_buffer
from app.control.laws import LawParams
from app.control.obs_buffer import N_PLANT, observe_state_into
from app.model import planar
from app.model.linalg import ANY_VECTOR, VECTOR, compile_only, stage_kernel
from app.sim import closed_loop as cl

#: A stage whose returned vectors have a wrong length or hold a non-finite value (`LoadedController.checked`
#: says which).
BAD_RETURN = -1
#: The workspace: body kinematics, the plant's dynamics scratch, the saturated tau, the settings,
#: the padded state `check_state` reads; then w, the stage's state, the step's result, k1..k4.
KIN0, DYN0, TAU0 = 0, 106, 190
GEO_PLANT0, GEO_MODEL0, BETA0, TAU_MAX0, ARM0, SINGULAR0, Y_CHECK0 = 194, 200, 206, 216, 220, 224, 225
STATES0 = Y_CHECK0 + cl.N_STATE
#: A file's F_hat or psi_hat that it does not return (the stage checks these, finite by design).
NO_F_HAT, NO_PSI_HAT = np.zeros(2), np.zeros(8)


def workspace(n_w: int, law: LawParams, plant: cl.PlantParams, limits: cl.Limits, model_geo: np.ndarray) -> np.ndarray:
    """A fresh workspace for states of n_w entries (plant 11 + the controller's), the settings filled in."""
    ws = np.zeros(STATES0 + 7 * n_w)
    ws[GEO_PLANT0 : GEO_PLANT0 + 6] = plant.geo
    ws[GEO_MODEL0 : GEO_MODEL0 + 6] = model_geo
    ws[BETA0 : BETA0 + planar.N_BETA] = plant.beta
    ws[TAU_MAX0 : TAU_MAX0 + 4] = law.tau_max
    ws[ARM0 : ARM0 + 4] = np.asarray(limits.arm, dtype=float).ravel()
    ws[SINGULAR0] = limits.singular_sin
    return ws


def states(ws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Views of w (the state of the step in progress, the last good one) and of the last step's result."""
    n_w = (ws.shape[0] - STATES0) // 7
    return ws[STATES0 : STATES0 + n_w], ws[STATES0 + 2 * n_w : STATES0 + 3 * n_w]


@stage_kernel(inline="always")
def _parts(ws):  # type: ignore[no-untyped-def]
    """(w, the stage's state, the step's result, k (4, n_w)) as views of the workspace."""
    n_w = (ws.shape[0] - STATES0) // 7
    at = STATES0
    return (
        ws[at : at + n_w],
        ws[at + n_w : at + 2 * n_w],
        ws[at + 2 * n_w : at + 3 * n_w],
        ws[at + 3 * n_w :].reshape((4, n_w)),
    )


@stage_kernel(inline="always")
def _kinematics(ws):  # type: ignore[no-untyped-def]
    """The plant's body kinematics (`planar.Kinematics`) as views of the workspace."""
    return planar.Kinematics(
        ws[KIN0 : KIN0 + 4],
        ws[KIN0 + 4 : KIN0 + 52].reshape((6, 2, 4)),
        ws[KIN0 + 52 : KIN0 + 100].reshape((6, 2, 4)),
        ws[KIN0 + 100 : KIN0 + 104].reshape((2, 2)),
        ws[KIN0 + 104 : KIN0 + 106],
    )


@stage_kernel(inline="always")
def _dynamics(ws):  # type: ignore[no-untyped-def]
    """`planar.forward_dynamics_into`'s scratch as views of the workspace (its `zero` stays zero)."""
    d = DYN0
    return planar.DynamicsWork(
        ws[d : d + 16].reshape((4, 4)),
        ws[d + 16 : d + 32].reshape((4, 4)),
        ws[d + 32 : d + 72].reshape((4, planar.N_BETA)),
        ws[d + 72 : d + 76],
        ws[d + 76 : d + 80],
        ws[d + 80 : d + 84],
    )


@stage_kernel(inline="always")
def _finite(a):  # type: ignore[no-untyped-def]
    """Whether every entry of the vector a is finite."""
    for i in range(a.shape[0]):  # noqa: SIM110  (a loop, which numba compiles to a few instructions)
        if not np.isfinite(a[i]):
            return False
    return True


@stage_kernel(inline="always")
def _lengths_ok(tau, state_dot, F_hat, psi_hat, n_states):  # type: ignore[no-untyped-def]
    """Whether the returned vectors have the contract's lengths (the loop passes any float64 vectors)."""
    return tau.shape[0] == 4 and state_dot.shape[0] == n_states and F_hat.shape[0] == 2 and psi_hat.shape[0] == 8


@stage_kernel()
def returns_finite(tau, state_dot, F_hat, psi_hat):  # type: ignore[no-untyped-def]
    """Whether every value the file returned is finite."""
    return _finite(tau) and _finite(state_dot) and _finite(F_hat) and _finite(psi_hat)


@stage_kernel()
def rates_into(ws, w, tau, state_dot, F, w_dot):  # type: ignore[no-untyped-def]
    """w_dot at state w: the plant (7), (14) under tau saturated at +-tau_max and force F, then state_dot."""
    q, eta_dot = w[0:7], w[7:N_PLANT]
    geo, beta = ws[GEO_PLANT0 : GEO_PLANT0 + 6], ws[BETA0 : BETA0 + planar.N_BETA]
    kin, tau_max, tau_sat = _kinematics(ws), ws[TAU_MAX0 : TAU_MAX0 + 4], ws[TAU0 : TAU0 + 4]
    planar.body_kinematics_into(q, eta_dot, geo, kin)
    for j in range(4):
        tau_sat[j] = min(max(tau[j], -tau_max[j]), tau_max[j])
    eta_ddot = w_dot[7:N_PLANT]
    planar.forward_dynamics_into(
        kin.P, kin.P_dot, kin.u, kin.rates, geo, beta, eta_dot, tau_sat, F, _dynamics(ws), eta_ddot
    )
    planar.nullspace_velocity_into(q, eta_dot, geo, w_dot[0:7])
    for j in range(state_dot.shape[0]):
        w_dot[N_PLANT + j] = state_dot[j]


@stage_kernel()
def begin_into(ws, w0, buf):  # type: ignore[no-untyped-def]
    """Start a chunk at state w0: w = w0, and buf filled as the first stage's `obs`."""
    w, w_stage, _, _ = _parts(ws)
    for j in range(w.shape[0]):
        w[j] = w0[j]
        w_stage[j] = w0[j]
    observe_state_into(w, ws[GEO_MODEL0 : GEO_MODEL0 + 6], buf)


@stage_kernel()
def _check(ws, w, w_next):  # type: ignore[no-untyped-def]
    """The compiled loop's check_state on the plant, finite controller states, no jump across sin(theta_2) = 0."""
    y = ws[Y_CHECK0 : Y_CHECK0 + cl.N_STATE]
    for j in range(cl.N_STATE):
        y[j] = w_next[j] if j < N_PLANT else 0.0
    status = cl.check_state(y, cl.Limits(ws[ARM0 : ARM0 + 4].reshape((2, 2)), ws[SINGULAR0]))
    if status == cl.STATUS_OK and not _finite(w_next[N_PLANT:]):
        status = cl.STATUS_NONFINITE
    if status == cl.STATUS_OK and np.sin(w[6]) * np.sin(w_next[6]) < 0.0:
        status = cl.STATUS_SINGULAR  # theta_2 jumped across 0 or pi within one step
    return status


@stage_kernel()
def stage_into(ws, tau, state_dot, F_hat, psi_hat, forces, i, s, h, buf):  # type: ignore[no-untyped-def]
    """Stage s (0-3) of step i of size h, given the file's returns: k_s, then the next `obs` into buf.

    Returns BAD_RETURN (nothing done) when a returned vector has the wrong length or holds a
    non-finite value; after stage 3 the status of the step's result (cl.STATUS_*): w becomes it
    only when it is STATUS_OK.
    """
    w, w_stage, w_next, k = _parts(ws)
    if not _lengths_ok(tau, state_dot, F_hat, psi_hat, w.shape[0] - N_PLANT):
        return BAD_RETURN
    if not returns_finite(tau, state_dot, F_hat, psi_hat):
        return BAD_RETURN
    node = 0 if s == 0 else (1 if s < 3 else 2)
    rates_into(ws, w_stage, tau, state_dot, forces[i, node], k[s])
    geo = ws[GEO_MODEL0 : GEO_MODEL0 + 6]
    if s < 3:
        c = 0.5 * h if s < 2 else h
        for j in range(w.shape[0]):
            w_stage[j] = w[j] + c * k[s, j]
        observe_state_into(w_stage, geo, buf)
        return cl.STATUS_OK
    c = h / 6.0
    for j in range(w.shape[0]):
        w_next[j] = w[j] + c * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    status = _check(ws, w, w_next)
    if status == cl.STATUS_OK:
        for j in range(w.shape[0]):
            w[j] = w_next[j]
            w_stage[j] = w_next[j]
        observe_state_into(w, geo, buf)
    return status


def compiled() -> None:
    """Compile the kernels the loop calls with a file's arrays, each for the one signature it takes."""
    forces = types.Array(types.float64, 3, "C")
    returns = (ANY_VECTOR, ANY_VECTOR, ANY_VECTOR, ANY_VECTOR)
    compile_only(stage_into, types.int64(VECTOR, *returns, forces, types.int64, types.int64, types.float64, VECTOR))
    compile_only(returns_finite, types.boolean(*returns))
    obs_buffer.compiled()
