"""`obs`: what a student's `control(obs)` reads in one RK4 stage (the contract of `app.student`).

Building one is cheap: a fresh flat buffer (`app.control.obs_buffer`) that one compiled call fills
with the kinematics (X, X_dot, J_e, J_e_dot), and views of it. The model terms M_x, C_x (Eq. (22),
nominal Psi) and the regressor Y are compiled calls made only when the controller reads them, M_x
and C_x together and at most once per stage. Every array is either made fresh for this
observation (q, eta_dot, state, X, J_e, ..., M_x, each call's Y) or shared and read-only (the
reference, the sensor reading, the gains, psi_nominal, E_x), so a controller cannot change the
simulator's state, or another stage's `obs`, through `obs`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from app.control import obs_buffer

N_PSI = 8  #: the paper's Psi: m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2
_SHAPE_Y = (4, N_PSI)
_Q, _ETA, _X, _X_DOT, _STATE = (
    obs_buffer.Q,
    obs_buffer.ETA,
    obs_buffer.X,
    obs_buffer.X_DOT,
    slice(obs_buffer.STATE, None),
)
_J_E, _J_E_DOT, _J_SHAPE = obs_buffer.J_E, obs_buffer.J_E_DOT, (4, 4)
_GAINS = slice(4, 8)  #: lam, K, Kf, Ku in a ControllerModel
_GEO, _PI, _PSI_NOMINAL = 0, 1, 2  #: geo, Pi, psi_nominal in a ControllerModel (an index: cheaper than a name)
_new = object.__new__
_F64 = np.dtype(np.float64)
_ARRAY, regressor_of = np.ndarray, obs_buffer.regressor_of
#: Whether `regressor` hands a controller's ndarrays to the kernel unconverted (False, in this process,
#: after one that the kernel's signature refused).
_VECTORS_AS_GIVEN = [True]
#: E_x = J_e^-T J^T = [I_2; 0]: the force enters the end-effector rows of (22) only.
E_X = np.vstack([np.eye(2), np.zeros((2, 2))])
E_X.flags.writeable = False


def read_only(a: np.ndarray) -> np.ndarray:
    """The same array, marked read-only (no copy)."""
    a.flags.writeable = False
    return a


def own_float64(a: object) -> np.ndarray:
    """A float64 copy of a whose dtype is numpy's own float64.

    An array unpickled in the worker has an equal copy of that dtype, which every numpy result
    computed from it inherits, and a result whose dtype is not numpy's own misses every
    `dtype is float64` fast path (the returns' check, the regressor's: measured ~4 us a step).
    """
    return np.asarray(a).astype(_F64)


class ControllerModel(NamedTuple):
    """What a student's controller is told: the URDF's kinematics and Psi, and the gains as set."""

    geo: np.ndarray  #: [r, b, d, L_a, L_1, L_2] from the URDF (the kernels' own copy)
    Pi: np.ndarray  #: (10, 8) beta = Pi Psi (the kernels' own copy)
    psi_nominal: np.ndarray  #: (8,) the URDF's Psi (read-only)
    beta_nominal: np.ndarray  #: (10,) Pi psi_nominal
    lam: np.ndarray  #: (4,) read-only
    K: np.ndarray  #: (4,) read-only
    Kf: np.ndarray  #: (2,) read-only
    Ku: np.ndarray  #: (8,) read-only

    @classmethod
    def make(
        cls, geo: np.ndarray, Pi: np.ndarray, psi_nominal: np.ndarray, gains: tuple[np.ndarray, ...]
    ) -> ControllerModel:
        """Read-only copies of everything a controller may read; writable copies of what the kernels take."""
        lam, K, Kf, Ku = (read_only(own_float64(g)) for g in gains)
        psi = read_only(own_float64(psi_nominal))
        geo, Pi = np.array(geo, dtype=float), np.array(Pi, dtype=float)
        return cls(geo, Pi, psi, Pi @ psi, lam, K, Kf, Ku)


class Observation:
    """One stage's observation; attributes as in `app.student.Observation`."""

    __slots__ = (
        "C_x_",
        "F_sensor",
        "J_e",
        "K",
        "Kf",
        "Ku",
        "M_x_",
        "X",
        "X_dot",
        "Xd",
        "Xd_ddot",
        "Xd_dot",
        "_J_e_dot",
        "_buf",
        "_eta_dot",
        "_model",
        "_q",
        "lam",
        "psi_nominal",
        "state",
        "t",
    )

    E_x = E_X
    t: float
    X: np.ndarray
    X_dot: np.ndarray
    J_e: np.ndarray
    state: np.ndarray
    Xd: np.ndarray
    Xd_dot: np.ndarray
    Xd_ddot: np.ndarray
    F_sensor: np.ndarray
    lam: np.ndarray
    K: np.ndarray
    Kf: np.ndarray
    Ku: np.ndarray
    psi_nominal: np.ndarray
    _buf: np.ndarray
    _model: ControllerModel
    M_x_: np.ndarray | None
    C_x_: np.ndarray | None

    def __new__(
        cls, t: float, y: np.ndarray, ref: np.ndarray, F_sensor: np.ndarray, state: np.ndarray, model: ControllerModel
    ) -> Observation:
        """Observe plant state y = [q (7), eta_dot (4)] at time t; ref (3, 4) = X_d and derivatives."""
        buf = np.empty(obs_buffer.size(len(state)))
        buf[obs_buffer.Q] = y[0:7]
        buf[obs_buffer.ETA] = y[7:11]
        buf[_STATE] = state
        obs_buffer.observe_into(model.geo, buf)
        return cls.of(t, buf, ref[0], ref[1], ref[2], F_sensor, model)

    @classmethod
    def of(
        cls,
        t: float,
        buf: np.ndarray,
        Xd: np.ndarray,
        Xd_dot: np.ndarray,
        Xd_ddot: np.ndarray,
        F_sensor: np.ndarray,
        model: ControllerModel,
    ) -> Observation:
        """The observation of a buffer `obs_buffer.observe_state_into` filled (fresh: this observation's own)."""
        obs = _new(cls)  # not __new__'s observe: the loop's kernel has filled buf (one call, every stage)
        obs.t = t
        obs.X, obs.X_dot, obs.J_e = buf[_X], buf[_X_DOT], buf[_J_E].reshape(_J_SHAPE)
        obs.state = buf[_STATE]  # q, eta_dot and J_e_dot are made when first read (their properties)
        obs.Xd, obs.Xd_dot, obs.Xd_ddot, obs.F_sensor = Xd, Xd_dot, Xd_ddot, F_sensor
        obs.lam, obs.K, obs.Kf, obs.Ku = model[_GAINS]
        obs.psi_nominal = model[_PSI_NOMINAL]
        obs._buf, obs._model = buf, model
        obs.M_x_ = obs.C_x_ = None
        return obs

    # Lazy views are properties, not a __getattr__: a class with __getattr__ gets none of the
    # interpreter's fast attribute reads, and a file reads ~20 attributes of `obs` a call (~2 us a step).
    def _view(self, slot: str, at: slice, shape: tuple[int, ...]) -> np.ndarray:
        """A view of this observation's buffer, kept in `slot`, made when first read (few laws read it)."""
        try:
            view: np.ndarray = getattr(self, slot)
        except AttributeError:
            view = self._buf[at].reshape(shape)
            setattr(self, slot, view)
        return view

    @property
    def q(self) -> np.ndarray:
        """(7,) generalized coordinates."""
        return self._view("_q", _Q, (7,))

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._q = value

    @property
    def eta_dot(self) -> np.ndarray:
        """(4,) wheel and joint rates."""
        return self._view("_eta_dot", _ETA, (4,))

    @eta_dot.setter
    def eta_dot(self, value: np.ndarray) -> None:
        self._eta_dot = value

    @property
    def J_e_dot(self) -> np.ndarray:
        """(4, 4) time derivative of J_e."""
        return self._view("_J_e_dot", _J_E_DOT, _J_SHAPE)

    @J_e_dot.setter
    def J_e_dot(self, value: np.ndarray) -> None:
        self._J_e_dot = value

    def _task_model(self) -> None:
        buf = self._buf
        obs_buffer.task_model_of(buf, self._model.geo, self._model.beta_nominal)
        self.M_x_, self.C_x_ = buf[obs_buffer.M_X].reshape(4, 4), buf[obs_buffer.C_X].reshape(4, 4)

    @property
    def M_x(self) -> np.ndarray:
        """(4, 4) task-space inertia of Eq. (22), nominal Psi."""
        if self.M_x_ is None:
            self._task_model()
        assert self.M_x_ is not None
        return self.M_x_

    @property
    def C_x(self) -> np.ndarray:
        """(4, 4) task-space Coriolis matrix of Eq. (22), nominal Psi."""
        if self.C_x_ is None:
            self._task_model()
        assert self.C_x_ is not None
        return self.C_x_

    @property
    def G_x(self) -> np.ndarray:
        """(4,) task-space gravity of Eq. (22): zero in the horizontal plane."""
        return np.zeros(4)

    def regressor(self, X_dot_r: np.ndarray, X_ddot_r: np.ndarray) -> np.ndarray:
        """Y (4, 8) with Y psi = M_x(psi) X_ddot_r + C_x(psi) X_dot_r + G_x(psi), Property 6."""
        Y, m = np.empty(_SHAPE_Y), self._model
        if type(X_dot_r) is _ARRAY and type(X_ddot_r) is _ARRAY and _VECTORS_AS_GIVEN[0]:
            try:  # the kernel's signature checks float64 and 1-D, the kernel the lengths
                if regressor_of(self._buf, m[_GEO], m[_PI], X_dot_r, X_ddot_r, Y):
                    return Y
            except TypeError:  # another dtype or a column: convert from now on (a refused call costs ~0.1 ms)
                _VECTORS_AS_GIVEN[0] = False
        a = np.ascontiguousarray(X_dot_r, dtype=float).reshape(4)  # a list, a (4, 1) column; else numpy's error
        b = np.ascontiguousarray(X_ddot_r, dtype=float).reshape(4)
        regressor_of(self._buf, m[_GEO], m[_PI], a, b, Y)
        return Y
