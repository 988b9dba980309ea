"""Controller gains Lambda, K, K_f, K_u (diagonal) with the paper's section 5 defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.errors import ConfigError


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


@dataclass(frozen=True)
class Gains:
    """Diagonals of the gain matrices. Scalars mean the same value on every axis.

    Attributes:
        lam: Lambda of Eq. (24), [1/s], 4 axes (x_ee, y_ee, x_p, y_p).
        K: K of Eq. (26), [N s/m], 4 axes.
        Kf: K_f of Eq. (34), 2 axes; the force estimate moves at rate s_ee / K_f.
        Ku: K_u of Eq. (45), 8 parameters (Psi order).
    """

    lam: np.ndarray = field(default_factory=lambda: np.full(4, 2.0))
    K: np.ndarray = field(default_factory=lambda: np.full(4, 100.0))
    Kf: np.ndarray = field(default_factory=lambda: np.full(2, 5e-3))
    Ku: np.ndarray = field(default_factory=lambda: np.full(8, 2.0))

    @classmethod
    def make(cls, lam: object = 2.0, K: object = 100.0, Kf: object = 5e-3, Ku: object = 2.0) -> Gains:
        """Validated gains from scalars or per-axis sequences."""
        return cls(
            lam=_diag(lam, 4, "Lambda"),  # type: ignore[arg-type]
            K=_diag(K, 4, "K"),  # type: ignore[arg-type]
            Kf=_diag(Kf, 2, "K_f"),  # type: ignore[arg-type]
            Ku=_diag(Ku, 8, "K_u"),  # type: ignore[arg-type]
        )
