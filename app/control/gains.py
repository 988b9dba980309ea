"""Controller gains Lambda, K, K_f, K_u (diagonal): the one container they travel in, Scenario to law.

Their defaults (the paper's section 5) are the Scenario's (app.sim.scenario), written there once.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from app.errors import ConfigError

#: How many axes each gain's diagonal has (a scalar stands for all of them).
AXES: dict[str, int] = {"lam": 4, "K": 4, "Kf": 2, "Ku": 8}


def _diag(value: float | tuple[float, ...] | list[float] | np.ndarray, n: int, name: str) -> np.ndarray:
    """A scalar gain means gain x identity; a sequence gives the diagonal per axis."""
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise ConfigError(f"{name} needs 1 or {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"{name} must be positive (a positive definite diagonal), got {arr.tolist()}")
    return arr


class Gains(NamedTuple):
    """Diagonals of the gain matrices, per axis (a NamedTuple: the compiled law reads it as it is).

    Attributes:
        lam: Lambda of Eq. (24), [1/s], 4 axes (x_ee, y_ee, x_p, y_p).
        K: K of Eq. (26), [N s/m], 4 axes.
        Kf: K_f of Eq. (34), 2 axes; the force estimate moves at rate s_ee / K_f.
        Ku: K_u of Eq. (45), 8 parameters (Psi order).
    """

    lam: np.ndarray
    K: np.ndarray
    Kf: np.ndarray
    Ku: np.ndarray

    @classmethod
    def make(cls, lam: object, K: object, Kf: object, Ku: object) -> Gains:
        """Validated gains from scalars or per-axis sequences (a scalar means the same on every axis)."""
        return cls(
            lam=_diag(lam, AXES["lam"], "Lambda"),  # type: ignore[arg-type]
            K=_diag(K, AXES["K"], "K"),  # type: ignore[arg-type]
            Kf=_diag(Kf, AXES["Kf"], "K_f"),  # type: ignore[arg-type]
            Ku=_diag(Ku, AXES["Ku"], "K_u"),  # type: ignore[arg-type]
        )
