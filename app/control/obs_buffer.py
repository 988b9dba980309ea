"""The flat array behind one `obs`: its layout, and the compiled kernels that fill it and read it.

One `np.empty` per observation holds everything it shows and computes: q, eta_dot, X, X_dot,
J_e, J_e_dot and the controller's states (what `obs` shows, as views), the body kinematics the
model terms need, M_x and C_x once read, and the scratch of the kernels below. Each observation
has a buffer of its own, made fresh, so a controller that writes into an `obs` array changes
only that observation, never the simulator's state or another stage's `obs`. The kernels are
compiled without numba's runtime (`app.model.linalg.stage_kernel`): called with one flat array,
they cost a fraction of a microsecond to enter and never allocate.
"""

from __future__ import annotations

from numba import types

from app.model import planar, task_space
from app.model.linalg import ANY_VECTOR, MATRIX, VECTOR, compile_only, matvec_into, stage_kernel
from app.model.planar import ARM_BASE, EE

#: Where each part starts: q, eta_dot, X, X_dot, J_e, J_e_dot (what `obs` shows), then P, P_dot,
#: u, rates (the body kinematics), M_x, C_x (once read) and the kernels' scratch.
Q0, ETA0, X0, X_DOT0, J_E0, J_E_DOT0 = 0, 7, 11, 15, 19, 35
P0, P_DOT0, U0, RATES0, M_X0, C_X0, SCRATCH0 = 51, 99, 147, 151, 153, 169, 185
STATE = SCRATCH0 + task_space.SCRATCH  #: the controller's states run from here to the end
N_PLANT = 11  #: q (7) and eta_dot (4)
Q, ETA, X, X_DOT = slice(Q0, ETA0), slice(ETA0, X0), slice(X0, X_DOT0), slice(X_DOT0, J_E0)
J_E, J_E_DOT, M_X, C_X = slice(J_E0, J_E_DOT0), slice(J_E_DOT0, P0), slice(M_X0, C_X0), slice(C_X0, SCRATCH0)


def size(n_states: int) -> int:
    """Length of the buffer of an observation with n_states controller states."""
    return STATE + n_states


@stage_kernel(inline="always")
def kinematics_of(buf):  # type: ignore[no-untyped-def]
    """The buffer's body kinematics as a `planar.Kinematics` of views."""
    P = buf[P0:P_DOT0].reshape((6, 2, 4))
    P_dot = buf[P_DOT0:U0].reshape((6, 2, 4))
    return planar.Kinematics(buf[X0:X_DOT0], P, P_dot, buf[U0:RATES0].reshape((2, 2)), buf[RATES0:M_X0])


@stage_kernel()
def observe_into(geo, buf):  # type: ignore[no-untyped-def]
    """From q and eta_dot in buf: X = h(q) (19), X_dot = J_e eta_dot, J_e (20), J_e_dot, the body kinematics."""
    kin = kinematics_of(buf)
    eta_dot = buf[ETA0:X0]
    planar.body_kinematics_into(buf[Q0:ETA0], eta_dot, geo, kin)
    J_e, J_e_dot = buf[J_E0:J_E_DOT0].reshape((4, 4)), buf[J_E_DOT0:P0].reshape((4, 4))
    for r in range(2):
        for j in range(4):
            J_e[r, j], J_e[2 + r, j] = kin.P[EE, r, j], kin.P[ARM_BASE, r, j]
            J_e_dot[r, j], J_e_dot[2 + r, j] = kin.P_dot[EE, r, j], kin.P_dot[ARM_BASE, r, j]
    matvec_into(J_e, eta_dot, buf[X_DOT0:J_E0])


@stage_kernel()
def observe_state_into(w, geo, buf):  # type: ignore[no-untyped-def]
    """buf for the state w = [q (7), eta_dot (4), the controller's states]: copies them, then `observe_into`."""
    for i in range(N_PLANT):
        buf[i] = w[i]
    for i in range(w.shape[0] - N_PLANT):
        buf[STATE + i] = w[N_PLANT + i]
    observe_into(geo, buf)


@stage_kernel()
def task_model_of(buf, geo, beta):  # type: ignore[no-untyped-def]
    """M_x and C_x of Eq. (22) for planar parameters beta, into the buffer's M_X and C_X."""
    kin = kinematics_of(buf)
    M_x, C_x = buf[M_X0:C_X0].reshape((4, 4)), buf[C_X0:SCRATCH0].reshape((4, 4))
    task_space.task_model_into(kin.P, kin.P_dot, kin.u, kin.rates, geo, beta, buf[SCRATCH0:STATE], M_x, C_x)


@stage_kernel()
def regressor_of(buf, geo, Pi, X_dot_r, X_ddot_r, Y):  # type: ignore[no-untyped-def]
    """Y (4 x 8) of Property 6 at the buffer's state, into Y; False (nothing done) unless X_dot_r and
    X_ddot_r have 4 entries each (a caller's vectors of any length reach it)."""
    if X_dot_r.shape[0] != 4 or X_ddot_r.shape[0] != 4:
        return False
    kin = kinematics_of(buf)
    task_space.task_regressor_into(
        kin.P, kin.P_dot, kin.u, kin.rates, geo, Pi, X_dot_r, X_ddot_r, buf[SCRATCH0:STATE], Y
    )
    return True


def compiled() -> None:
    """Compile `regressor_of` for any float64 vectors X_dot_r, X_ddot_r (a controller's own arrays)."""
    compile_only(regressor_of, types.boolean(VECTOR, VECTOR, MATRIX, ANY_VECTOR, ANY_VECTOR, MATRIX))
