"""Desired extended trajectories X_d(t) = [x_ee, y_ee, x_p, y_p] with analytic derivatives.

Every reference returns (X_d, X_d_dot, X_d_ddot) for an array of times, each of shape (n, 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from app.errors import ConfigError


class Reference(Protocol):
    """A desired extended trajectory (Assumption 1: bounded with bounded derivatives)."""

    @property
    def name(self) -> str:
        """Short name (CLI and GUI)."""
        ...

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_d, X_d_dot, X_d_ddot at times t (n,), each (n, 4)."""
        ...


@dataclass(frozen=True)
class PaperTrajectory:
    """Section 5: a sinusoidal end-effector path over a straight platform line.

    X_d(t) = [0.2 t + 0.3, 0.5 + 0.25 sin(0.2 pi t), 0.2 t, 0].
    """

    name: ClassVar[str] = "paper"

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_d, X_d_dot, X_d_ddot at times t."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 0.2 * np.pi
        z, one = np.zeros_like(t), np.ones_like(t)
        X = np.stack([0.2 * t + 0.3, 0.5 + 0.25 * np.sin(w * t), 0.2 * t, z], axis=1)
        dX = np.stack([0.2 * one, 0.25 * w * np.cos(w * t), 0.2 * one, z], axis=1)
        ddX = np.stack([z, -0.25 * w**2 * np.sin(w * t), z, z], axis=1)
        return X, dX, ddX


@dataclass(frozen=True)
class HoldTrajectory:
    """Hold still: X_d = the paper's X_d(0) = [0.3, 0.5, 0, 0] for all t (regulation under a push)."""

    name: ClassVar[str] = "hold"
    X0: tuple[float, float, float, float] = (0.3, 0.5, 0.0, 0.0)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constant X_d, zero derivatives."""
        n = np.size(t)
        z = np.zeros((n, 4))
        return np.tile(np.asarray(self.X0, dtype=float), (n, 1)), z, z.copy()


@dataclass(frozen=True)
class CircleTrajectory:
    """An end-effector circle of radius R about a centre that rides with the platform's line.

    Platform point: [v t, 0]; end-effector: [v t + c_x + R cos(w t), c_y + R sin(w t)], w = 2 pi / T.
    """

    name: ClassVar[str] = "circle"
    speed: float = 0.1  #: platform speed along x [m/s]
    radius: float = 0.15  #: circle radius [m]
    period: float = 10.0  #: one lap [s]
    centre: tuple[float, float] = (0.3, 0.55)  #: circle centre relative to the platform point [m]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_d, X_d_dot, X_d_ddot at times t."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w, R, v = 2 * np.pi / self.period, self.radius, self.speed
        z, one = np.zeros_like(t), np.ones_like(t)
        c, s = np.cos(w * t), np.sin(w * t)
        X = np.stack([v * t + self.centre[0] + R * c, self.centre[1] + R * s, v * t, z], axis=1)
        dX = np.stack([v * one - R * w * s, R * w * c, v * one, z], axis=1)
        ddX = np.stack([-R * w**2 * c, -R * w**2 * s, z, z], axis=1)
        return X, dX, ddX


@dataclass(frozen=True)
class ExcitingTrajectory:
    """A persistently exciting reference for parameter estimation (Theorem 3, part 3).

    The platform weaves (so it turns and accelerates) and the end-effector moves on incommensurate
    frequencies relative to it, so the arm joints, the platform's rotation and both wheels are
    accelerated in many combinations. Sums of sines keep every derivative analytic.
    """

    name: ClassVar[str] = "exciting"
    speed: float = 0.12  #: mean platform speed along x [m/s]

    # (amplitude [m], angular frequency [rad/s], phase [rad]) of each sine term. The end-effector
    # frequencies are twice those first chosen (1.1, 2.3; 0.8, 1.9): the arm's accelerations then
    # excite m_1, m_2, I_1, I_2 enough for Eq. (45) to learn them (lessons/07: 4 -> 6 of the 7
    # identifiable combinations learned in 60 s), with |sin theta_2| >= 0.5 and theta_1 inside its limits.
    _PLATFORM_Y: ClassVar[tuple[tuple[float, float, float], ...]] = ((0.25, 0.45, 0.0), (0.08, 1.3, 0.7))
    _EE_X: ClassVar[tuple[tuple[float, float, float], ...]] = ((0.12, 2.2, 0.3), (0.05, 4.6, 1.1))
    _EE_Y: ClassVar[tuple[tuple[float, float, float], ...]] = ((0.15, 1.6, 0.0), (0.06, 3.8, 2.0))

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_d, X_d_dot, X_d_ddot at times t."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        v = self.speed
        yp, dyp, ddyp = _sines(t, self._PLATFORM_Y)
        ex, dex, ddex = _sines(t, self._EE_X)
        ey, dey, ddey = _sines(t, self._EE_Y)
        X = np.stack([v * t + 0.3 + ex, yp + 0.5 + ey, v * t, yp], axis=1)
        dX = np.stack([v + dex, dyp + dey, v + 0 * t, dyp], axis=1)
        ddX = np.stack([ddex, ddyp + ddey, 0 * t, ddyp], axis=1)
        return X, dX, ddX


def _sines(t: np.ndarray, terms: tuple[tuple[float, float, float], ...]) -> tuple[np.ndarray, ...]:
    """sum a sin(w t + p) and its first two derivatives."""
    f, df, ddf = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for a, w, p in terms:
        f += a * np.sin(w * t + p)
        df += a * w * np.cos(w * t + p)
        ddf -= a * w**2 * np.sin(w * t + p)
    return f, df, ddf


TRAJECTORIES: dict[str, type] = {
    "paper": PaperTrajectory,
    "circle": CircleTrajectory,
    "exciting": ExcitingTrajectory,
    "hold": HoldTrajectory,
}


def make_reference(name: str) -> Reference:
    """The named reference with its default settings."""
    try:
        return TRAJECTORIES[name]()  # type: ignore[no-any-return]
    except KeyError:
        raise ConfigError(f"unknown trajectory {name!r}; choose one of {sorted(TRAJECTORIES)}") from None
