"""Why a run diverged: a gain too stiff for RK4 at dt, a nearly singular arm, or neither (measured, not guessed)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.control.laws import FORCE_ESTIMATE, LawParams
from app.control.references import Reference
from app.errors import ConfigError, SingularJacobianError
from app.model.parameters import PlantModification
from app.model.robot import RobotModel
from app.sim import closed_loop as cl
from app.sim.scenario import Scenario
from app.sim.stiffness import RK4_REAL_LIMIT, closed_loop_stiffness, rk4_gain_limit, smallest_task_inertia

#: |sin(theta_2)| below which the arm counts as near-singular (det J_e ∝ sin theta_2): the status
#: line warns, and a divergence from such a pose is blamed on the arm rather than on the gains.
NEAR_SINGULAR_SIN = 0.2
#: A divergence is blamed on a gain when it sets a rate this close to RK4's step limit (or beyond).
STIFF_RATIO = 0.8


#: A live change of trajectory that moves X_d(t) by more than this [m] is a reference jump ...
REFERENCE_JUMP = 0.05
#: ... and a stop this soon after it [s] names the jump as its cause (the controller pulls the
#: robot toward the new path at full gain: paper -> hold at 15 s asks for 3 m at once).
JUMP_MEMORY = 30.0


@dataclass(frozen=True)
class ReferenceJump:
    """A live trajectory change that moved the reference X_d(t) at once (Simulation.update)."""

    t: float  #: when [s]
    size: float  #: largest jump of the end-effector's or the platform point's X_d [m]
    old: str  #: trajectory before
    new: str  #: trajectory after

    def describe(self) -> str:
        """The cause, in words, for a stop message."""
        return (
            f"The reference jumped: at t = {self.t:.2f} s the trajectory changed from {self.old} to "
            f"{self.new} mid-run and X_d moved {self.size:.2f} m at once, so the controller drove the "
            "robot at full gain toward a path far from it; change the trajectory from t = 0 instead "
            "(the live app restarts the run when you choose one)"
        )


def reference_jump(old: Reference, new: Reference, t: float) -> float:
    """max(|Δx_ee, Δy_ee|, |Δx_p, Δy_p|) between two references at time t [m]."""
    X_old, X_new = old.sample(np.array([t]))[0][0], new.sample(np.array([t]))[0][0]
    d = X_new - X_old
    return float(max(np.hypot(d[0], d[1]), np.hypot(d[2], d[3])))


def gain_text(values: tuple[float, ...]) -> str:
    """A scalar gain as a number, a diagonal as a list."""
    return f"{values[0]:g}" if len(values) == 1 else "[" + ", ".join(f"{v:g}" for v in values) + "]"


def divergence_cause(sc: Scenario, robot: RobotModel, q: np.ndarray, law: LawParams) -> str:
    """The likeliest reason for a blow-up: a gain RK4 cannot follow at dt, the arm, or neither (q: last good)."""
    Kf = min(sc.Kf) if law.force_source == FORCE_ESTIMATE else None
    try:
        m_min = smallest_task_inertia(robot, PlantModification(sc.payload, sc.param_scale), q)
    except (ConfigError, SingularJacobianError, np.linalg.LinAlgError):  # J_e singular there: the arm is the cause
        m_min = math.nan
    stiff = closed_loop_stiffness(m_min, max(sc.K), Kf) if math.isfinite(m_min) else None
    if stiff is not None and stiff.step_ratio(sc.dt) > STIFF_RATIO:
        dt_max = RK4_REAL_LIMIT / stiff.rate
        if stiff.by_kf:
            return (
                f"K_f = {gain_text(sc.Kf)} is too small for dt = {sc.dt} s: the force estimate rings at "
                f"sqrt(1/(m K_f)) = {stiff.rate:.0f} 1/s (m = {m_min:.2f} kg, the lightest task-space "
                f"inertia) and RK4 needs rate·dt < {RK4_REAL_LIMIT}; raise K_f above "
                f"{1.0 / (m_min * (RK4_REAL_LIMIT / sc.dt) ** 2):.1g} or reduce dt below {dt_max:.2g} s"
            )
        return (
            f"K = {gain_text(sc.K)} is too stiff for dt = {sc.dt} s: s decays at K/m = {stiff.rate:.0f} 1/s "
            f"(m = {m_min:.2f} kg, the lightest task-space inertia) and RK4 needs rate·dt < "
            f"{RK4_REAL_LIMIT}; lower K below {rk4_gain_limit(m_min, sc.dt):.0f} or reduce dt below "
            f"{dt_max:.2g} s"
        )
    if max(sc.lam) * sc.dt > STIFF_RATIO * RK4_REAL_LIMIT:
        return f"Lambda = {gain_text(sc.lam)} is too stiff for dt = {sc.dt} s; lower it or reduce dt"
    sin_2 = math.sin(float(q[6]))
    if abs(sin_2) < NEAR_SINGULAR_SIN:
        return (
            f"The arm was nearly singular (|sin theta_2| = {abs(sin_2):.3f} at the last good state): "
            "the force or the trajectory stretched or folded it, and J_e^-1 asked for unbounded "
            "joint rates; a smaller force, compensation (F_hat) or a reference that keeps the arm "
            "bent avoids it"
        )
    adaptation = (
        f"the parameter adaptation (K_u = {gain_text(sc.Ku)}: Psi_hat moves at a rate ∝ 1/K_u), " if law.adapts else ""
    )
    ratio = "" if stiff is None else f" (fastest rate·dt = {stiff.rate * sc.dt:.2f} < {RK4_REAL_LIMIT})"
    return (
        f"No gain is beyond what RK4 can follow at dt = {sc.dt} s{ratio}; what grew is likely "
        f"{adaptation}a force too large for the motors or a plant far from the model"
    )


def stop_message(
    status: int,
    t_fail: float,
    q: np.ndarray,
    sc: Scenario,
    arm_limits: np.ndarray,
    jump: ReferenceJump | None,
    cause: Callable[[], str],
) -> str:
    """Why a run stopped (closed_loop's STATUS_*), at the state `q` its failing step reached: a blow-up
    (a recent reference `jump`, or `cause()`), the singular arm, or a joint limit (`arm_limits` [rad])."""
    if status == cl.STATUS_NONFINITE:
        text = jump.describe() if jump is not None else cause()
        return (
            f"diverged at t = {t_fail:.3f} s: the state blew up (non-finite or joint rates > "
            f"{cl.MAX_RATE:g} rad/s). {text}"
        )
    if status == cl.STATUS_SINGULAR:
        pose = "stretched (theta_2 -> 0)" if math.cos(q[6]) > 0 else "folded (theta_2 -> pi)"
        msg = (
            f"singular J_e at t = {t_fail:.3f} s: the arm is {pose}, theta_2 reached {q[6]:.4f} rad "
            f"(|sin theta_2| < {sc.singular_sin:g} or crossed 0); the end-effector cannot be moved "
            "along the arm"
        )
    else:
        lo, hi = arm_limits[:, 0], arm_limits[:, 1]
        msg = (
            f"joint limit at t = {t_fail:.3f} s: theta_1 = {q[5]:.3f}, theta_2 = {q[6]:.3f} rad; "
            f"limits theta_1 in [{lo[0]:.2f}, {hi[0]:.2f}], theta_2 in [{lo[1]:.2f}, {hi[1]:.2f}] (URDF)"
        )
    return msg if jump is None else f"{msg}. {jump.describe()}"
