"""The control and adaptation laws of section 4, compiled (numba).

One law serves all four controllers; `LawParams.force_source` and `LawParams.adapts` are the only
switches, which is exactly the difference between them (see `app.control.controllers`).
The law reads the robot's kinematics (lengths from the URDF) and its own Psi; it never sees the
plant's parameters or the true force (the `measured` controller sees its sensor's reading only).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from app.control.controllers import ForceSource
from app.control.gains import Gains
from app.model import planar
from app.model.linalg import matvec_into, rmatvec_into, stage_kernel
from app.model.planar import ARM_BASE, EE, N_BETA, row_dot

#: ForceSource as the plain integers the compiled law compares (numba reads them as constants).
FORCE_NONE, FORCE_SENSOR, FORCE_ESTIMATE = int(ForceSource.NONE), int(ForceSource.SENSOR), int(ForceSource.ESTIMATE)


class LawParams(NamedTuple):
    """What a controller knows: its gains, kinematics and its model of the dynamics."""

    force_source: int  #: FORCE_NONE, FORCE_SENSOR or FORCE_ESTIMATE
    adapts: bool  #: estimate Psi with Eq. (45)
    geo: np.ndarray  #: [r, b, d, L_a, L_1, L_2] from the URDF
    Pi: np.ndarray  #: (10, 8) beta = Pi Psi for the URDF's link centres of mass
    psi_nominal: np.ndarray  #: (8,) the model used when not adapting
    gains: Gains  #: the Scenario's Lambda, K, K_f, K_u diagonals
    tau_max: np.ndarray  #: (4,) motor torque limits [N m]; inf = none

    # Read-only views of `gains` for Python callers (the compiled law reads law.gains itself).
    @property
    def lam(self) -> np.ndarray:
        """(4,) Lambda diagonal."""
        return self.gains.lam

    @property
    def K(self) -> np.ndarray:
        """(4,) K diagonal."""
        return self.gains.K

    @property
    def Kf(self) -> np.ndarray:
        """(2,) K_f diagonal."""
        return self.gains.Kf

    @property
    def Ku(self) -> np.ndarray:
        """(8,) K_u diagonal."""
        return self.gains.Ku


class LawWork(NamedTuple):
    """The law's intermediate and output arrays, allocated once per integration (not per stage)."""

    X_dot: np.ndarray  #: (4,) J_e eta_dot
    e: np.ndarray  #: (4,) e (23)
    e_dot: np.ndarray  #: (4,)
    X_dot_r: np.ndarray  #: (4,) (24)
    X_ddot_r: np.ndarray  #: (4,)
    s: np.ndarray  #: (4,) (25)
    eta_dot_r: np.ndarray  #: (4,) J_e^-1 X_dot_r
    eta_ddot_r: np.ndarray  #: (4,)
    rhs: np.ndarray  #: (4,) X_ddot_r - J_e_dot eta_dot_r
    w: np.ndarray  #: (4,) J_e^-1 s
    Y: np.ndarray  #: (4, 10) Y_c in beta coordinates at (eta_ddot_r, eta_dot_r)
    beta: np.ndarray  #: (10,) Pi Psi of the model used
    Yw: np.ndarray  #: (10,) Y_beta^T J_e^-1 s
    tau: np.ndarray  #: (4,) output: motor torques
    F_used: np.ndarray  #: (2,) output: the force the law compensates
    F_hat_dot: np.ndarray  #: (2,) output
    psi_hat_dot: np.ndarray  #: (8,) output


@njit(cache=True)
def law_work():  # type: ignore[no-untyped-def]
    """Scratch and outputs for `control_law_into`."""
    v = [np.empty(4) for _ in range(10)]
    return LawWork(
        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9],
        np.empty((4, N_BETA)), np.empty(N_BETA), np.empty(N_BETA),
        np.empty(4), np.empty(2), np.empty(2), np.empty(8),
    )  # fmt: skip


@stage_kernel(inline="always")
def filtered_error_into(X, X_dot, Xd, Xd_dot, Xd_ddot, lam, e, e_dot, X_dot_r, X_ddot_r, s):  # type: ignore[no-untyped-def]
    """e, e_dot (23), X_dot_r, X_ddot_r (24) and s = e_dot + Lambda e (25)."""
    for i in range(4):
        e[i] = Xd[i] - X[i]
        e_dot[i] = Xd_dot[i] - X_dot[i]
        X_dot_r[i] = Xd_dot[i] + lam[i] * e[i]
        X_ddot_r[i] = Xd_ddot[i] + lam[i] * e_dot[i]
        s[i] = X_dot_r[i] - X_dot[i]


@stage_kernel(inline="always")
def reference_velocity_into(P, P_dot, X_dot_r, X_ddot_r, eta_dot_r, eta_ddot_r, rhs):  # type: ignore[no-untyped-def]
    """eta_dot_r = J_e^-1 X_dot_r and eta_ddot_r = J_e^-1 (X_ddot_r - J_e_dot eta_dot_r), from (21)."""
    planar.solve_extended_jacobian_into(P, X_dot_r, eta_dot_r)
    for i in range(2):
        rhs[i] = X_ddot_r[i] - row_dot(P_dot, EE, i, eta_dot_r)
        rhs[2 + i] = X_ddot_r[2 + i] - row_dot(P_dot, ARM_BASE, i, eta_dot_r)
    planar.solve_extended_jacobian_into(P, rhs, eta_ddot_r)


@stage_kernel(inline="always")
def _torque_into(P, K, tau_max, s, F, tau):  # type: ignore[no-untyped-def]
    """tau (holding Y_c Psi) += J_e^T K s - J^T F, then saturated at +-tau_max."""
    for j in range(4):
        ee = P[EE, 0, j] * (K[0] * s[0] - F[0]) + P[EE, 1, j] * (K[1] * s[1] - F[1])
        base = P[ARM_BASE, 0, j] * (K[2] * s[2]) + P[ARM_BASE, 1, j] * (K[3] * s[3])
        t = tau[j] + (ee + base)
        if t < -tau_max[j]:  # comparisons, not min/max: a NaN must pass through to the check
            t = -tau_max[j]
        if t > tau_max[j]:
            t = tau_max[j]
        tau[j] = t


@stage_kernel()
def control_law_into(kin, eta_dot, F_hat, psi_hat, F_sensor, Xd, Xd_dot, Xd_ddot, law, work):  # type: ignore[no-untyped-def]
    """tau, F_hat_dot, Psi_hat_dot, F_used and the errors (e, e_dot, s) for one state, into work.

    tau_x = Y Psi + K s - E_x F_hat (26)/(33)/(43) with tau = J_e^T tau_x; since
    J_e^T Y = Y_c (the reduced regressor at eta_dot_r, eta_ddot_r) and J_e^T E_x = J^T,
    tau = Y_c Psi + J_e^T K s - J^T F_hat needs no inverse transpose.
    """
    X, P, P_dot, u, rates = kin
    gains = law.gains
    for i in range(2):
        work.X_dot[i] = row_dot(P, EE, i, eta_dot)
        work.X_dot[2 + i] = row_dot(P, ARM_BASE, i, eta_dot)
    # The helpers get single arrays: passing a tuple costs a reference count per member.
    filtered_error_into(
        X, work.X_dot, Xd, Xd_dot, Xd_ddot, gains.lam, work.e, work.e_dot, work.X_dot_r, work.X_ddot_r, work.s
    )
    reference_velocity_into(P, P_dot, work.X_dot_r, work.X_ddot_r, work.eta_dot_r, work.eta_ddot_r, work.rhs)
    planar.reduced_regressor_into(P, P_dot, u, rates, law.geo, work.eta_ddot_r, work.eta_dot_r, work.Y)
    if law.adapts:  # two calls, not a conditional array: that would cost a reference count
        matvec_into(law.Pi, psi_hat, work.beta)
    else:
        matvec_into(law.Pi, law.psi_nominal, work.beta)
    for i in range(2):
        if law.force_source == FORCE_SENSOR:
            work.F_used[i] = F_sensor[i]
        elif law.force_source == FORCE_ESTIMATE:
            work.F_used[i] = F_hat[i]
        else:
            work.F_used[i] = 0.0
        # force_adaptation, (34)/(44): E_x^T s = s_ee
        work.F_hat_dot[i] = -work.s[i] / gains.Kf[i] if law.force_source == FORCE_ESTIMATE else 0.0
    matvec_into(work.Y, work.beta, work.tau)  # Y_c Psi = Y_beta (Pi Psi): two small products
    _torque_into(P, gains.K, law.tau_max, work.s, work.F_used, work.tau)
    if law.adapts:
        # parameter_adaptation, (45): Y^T s = Pi^T Y_beta^T J_e^-1 s
        planar.solve_extended_jacobian_into(P, work.s, work.w)
        rmatvec_into(work.Y, work.w, work.Yw)
        rmatvec_into(law.Pi, work.Yw, work.psi_hat_dot)
        for i in range(8):
            work.psi_hat_dot[i] /= gains.Ku[i]
    else:
        for i in range(8):
            work.psi_hat_dot[i] = 0.0


@njit(cache=True)
def control_law(kin, eta_dot, F_hat, psi_hat, F_sensor, Xd, Xd_dot, Xd_ddot, law):  # type: ignore[no-untyped-def]
    """The law at one state as a LawWork: tau, F_hat_dot, psi_hat_dot, F_used, e, e_dot, s by name."""
    w = law_work()
    control_law_into(kin, eta_dot, F_hat, psi_hat, F_sensor, Xd, Xd_dot, Xd_ddot, law, w)
    return w
