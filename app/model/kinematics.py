"""Nonholonomic kinematics of the differential-drive platform (Appendix: A(q), S(q))."""

from __future__ import annotations

import numpy as np

from app.model.robot import Geometry


def constraint_matrix(q: np.ndarray, g: Geometry) -> np.ndarray:
    """A(q) (3 x 7) with A(q) q_dot = 0: no side slip, rolling without slipping, Eq. (2)."""
    phi = q[2]
    s, c = np.sin(phi), np.cos(phi)
    return np.array(
        [
            [-s, c, -g.d, 0.0, 0.0, 0.0, 0.0],
            [-c, -s, -g.b, g.r, 0.0, 0.0, 0.0],
            [-c, -s, g.b, 0.0, g.r, 0.0, 0.0],
        ]
    )


def nullspace_basis(q: np.ndarray, g: Geometry) -> np.ndarray:
    """S(q) (7 x 4) with q_dot = S(q) eta_dot and A(q) S(q) = 0, Eq. (7)."""
    phi = q[2]
    s, c = np.sin(phi), np.cos(phi)
    k = g.r / (2.0 * g.b)
    S = np.zeros((7, 4))
    S[0, 0], S[0, 1] = k * (g.b * c - g.d * s), k * (g.b * c + g.d * s)
    S[1, 0], S[1, 1] = k * (g.b * s + g.d * c), k * (g.b * s - g.d * c)
    S[2, 0], S[2, 1] = k, -k
    S[3:, :] = np.eye(4)
    return S


def nullspace_basis_dot(q: np.ndarray, eta_dot: np.ndarray, g: Geometry) -> np.ndarray:
    """S_dot(q, q_dot) = dS/dphi * phi_dot (only the platform rows depend on q)."""
    phi = q[2]
    s, c = np.sin(phi), np.cos(phi)
    k = g.r / (2.0 * g.b)
    phi_dot = k * (eta_dot[0] - eta_dot[1])
    S_dot = np.zeros((7, 4))
    S_dot[0, 0], S_dot[0, 1] = k * (-g.b * s - g.d * c), k * (-g.b * s + g.d * c)
    S_dot[1, 0], S_dot[1, 1] = k * (g.b * c - g.d * s), k * (g.b * c + g.d * s)
    return S_dot * phi_dot
