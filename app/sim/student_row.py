"""A controller file's recorder row, compiled: the compiled loop's `outputs_into` on one flat workspace.

A row of a file's run is the built-in loop's row (`app.sim.closed_loop.outputs_into`) of the state
with the file's F_hat and psi_hat in it, computed with the law that reads them (`row_law`'s:
F_hat estimated when returned, Psi adapted when psi_hat is, torques unsaturated), then the file's
tau saturated at +-tau_max in the tau columns. `row_into` does all of it in one call: its law,
plant and scratch are views of a flat float64 workspace (`workspace`), so the call passes no
named tuple (numba types those in Python, several microseconds each) and allocates nothing.
"""

from __future__ import annotations

import numpy as np
from numba import types

from app.control.gains import Gains
from app.control.laws import LawParams, LawWork
from app.control.obs_buffer import N_PLANT
from app.model import planar
from app.model.linalg import ANY_VECTOR, VECTOR, compile_only, stage_kernel
from app.sim import closed_loop as cl

N_PSI, N_BETA = 8, planar.N_BETA
#: The workspace: the law (geo, Pi, psi_nominal, lam, K, Kf, Ku, no torque limit), the plant (geo,
#: beta, psi), the tau limits of the tau columns, then the loop's scratch (kinematics, the law's,
#: the dynamics', k, the stage state, M) and the row's state y.
LAW_GEO0, PI0, PSI_NOMINAL0, LAM0, K0, KF0, KU0, NO_LIMIT0 = 0, 6, 86, 94, 98, 102, 104, 112
PLANT_GEO0, BETA0, PSI0, TAU_MAX0 = 116, 122, 132, 140
KIN0, LAW_WORK0, DYN0 = 144, 250, 366
K_STAGES0, Y_STAGE0, M0, Y0 = 450, 534, 555, 571
SIZE = Y0 + cl.N_STATE
_TAU0 = cl.OUTPUT_COLUMNS.index("tau_r")  #: tau_r, tau_l, tau_1, tau_2


def workspace(law: LawParams, plant: cl.PlantParams) -> np.ndarray:
    """A fresh workspace with this law's and this plant's values in it."""
    ws = np.zeros(SIZE)
    for at, value in (
        (LAW_GEO0, law.geo), (PI0, law.Pi), (PSI_NOMINAL0, law.psi_nominal), (LAM0, law.gains.lam), (K0, law.gains.K),
        (KF0, law.gains.Kf), (KU0, law.gains.Ku), (NO_LIMIT0, np.full(4, np.inf)), (PLANT_GEO0, plant.geo),
        (BETA0, plant.beta), (PSI0, plant.psi), (TAU_MAX0, law.tau_max),
    ):  # fmt: skip
        flat = np.asarray(value, dtype=float).ravel()
        ws[at : at + flat.size] = flat
    return ws


@stage_kernel(inline="always")
def _law(ws, force_source, adapts):  # type: ignore[no-untyped-def]
    """The row's LawParams as views of the workspace."""
    return LawParams(
        force_source,
        adapts,
        ws[LAW_GEO0:PI0],
        ws[PI0:PSI_NOMINAL0].reshape((N_BETA, N_PSI)),
        ws[PSI_NOMINAL0:LAM0],
        Gains(ws[LAM0:K0], ws[K0:KF0], ws[KF0:KU0], ws[KU0:NO_LIMIT0]),
        ws[NO_LIMIT0:PLANT_GEO0],
    )


@stage_kernel(inline="always")
def _law_work(ws):  # type: ignore[no-untyped-def]
    """The law's scratch (`LawWork`) as views of the workspace."""
    a, b = LAW_WORK0, LAW_WORK0 + 40  # ten 4-vectors (X_dot, e, e_dot, X_dot_r, ..., w), then the rest
    return LawWork(
        ws[a : a + 4], ws[a + 4 : a + 8], ws[a + 8 : a + 12], ws[a + 12 : a + 16], ws[a + 16 : a + 20],
        ws[a + 20 : a + 24], ws[a + 24 : a + 28], ws[a + 28 : a + 32], ws[a + 32 : a + 36], ws[a + 36 : a + 40],
        ws[b : b + 40].reshape((4, N_BETA)), ws[b + 40 : b + 50], ws[b + 50 : b + 60],
        ws[b + 60 : b + 64], ws[b + 64 : b + 66], ws[b + 66 : b + 68], ws[b + 68 : b + 76],
    )  # fmt: skip


@stage_kernel(inline="always")
def _scratch(ws):  # type: ignore[no-untyped-def]
    """The compiled loop's `Workspace` as views of the workspace."""
    k = KIN0
    kin = planar.Kinematics(
        ws[k : k + 4],
        ws[k + 4 : k + 52].reshape((6, 2, 4)),
        ws[k + 52 : k + 100].reshape((6, 2, 4)),
        ws[k + 100 : k + 104].reshape((2, 2)),
        ws[k + 104 : k + 106],
    )
    d = DYN0
    dyn = planar.DynamicsWork(
        ws[d : d + 16].reshape((4, 4)),
        ws[d + 16 : d + 32].reshape((4, 4)),
        ws[d + 32 : d + 72].reshape((4, N_BETA)),
        ws[d + 72 : d + 76],
        ws[d + 76 : d + 80],
        ws[d + 80 : d + 84],
    )
    k_stages = ws[K_STAGES0:Y_STAGE0].reshape((4, cl.N_STATE))
    return cl.Workspace(kin, _law_work(ws), dyn, k_stages, ws[Y_STAGE0:M0], ws[M0:Y0].reshape((4, 4)))


@stage_kernel()
def row_into(ws, w, ref, F, F_sensor, tau, F_hat, psi_hat, force_source, adapts, out):  # type: ignore[no-untyped-def]
    """The recorder row (cl.OUTPUT_COLUMNS) of state w under the file's returns, into out."""
    y = ws[Y0:SIZE]
    for j in range(cl.N_STATE):
        y[j] = w[j] if j < N_PLANT else 0.0
    for j in range(2):
        y[N_PLANT + j] = F_hat[j]
    for j in range(N_PSI):
        y[N_PLANT + 2 + j] = psi_hat[j]
    plant = cl.PlantParams(ws[PLANT_GEO0:BETA0], ws[BETA0:PSI0], ws[PSI0:TAU_MAX0])
    cl.outputs_into(y, ref, F, F_sensor, _law(ws, force_source, adapts), plant, _scratch(ws), out)
    tau_max = ws[TAU_MAX0:KIN0]
    for j in range(4):
        out[_TAU0 + j] = min(max(tau[j], -tau_max[j]), tau_max[j])


def compiled() -> None:
    """Compile `row_into` for any float64 vectors from the file and the simulator."""
    ref = types.Array(types.float64, 2, "A", readonly=True)
    vectors = (ANY_VECTOR,) * 6  # w, F, F_sensor, tau, F_hat, psi_hat
    compile_only(row_into, types.none(VECTOR, vectors[0], ref, *vectors[1:], types.int64, types.boolean, VECTOR))
