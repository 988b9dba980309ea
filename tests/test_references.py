"""Desired trajectories: the paper's X_d and analytic derivatives of every reference."""

from __future__ import annotations

import numpy as np
import pytest

from app.control.references import TRAJECTORIES, PaperTrajectory, make_reference
from app.errors import ConfigError


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_derivatives_match_finite_differences(name: str) -> None:
    ref = make_reference(name)
    t = np.linspace(0.0, 40.0, 81)
    h = 1e-5
    X, dX, ddX = ref.sample(t)
    Xp, dXp, _ = ref.sample(t + h)
    Xm, dXm, _ = ref.sample(t - h)
    assert X.shape == (81, 4)
    assert np.allclose((Xp - Xm) / (2 * h), dX, atol=1e-8)
    assert np.allclose((dXp - dXm) / (2 * h), ddX, atol=1e-7)


def test_paper_trajectory_is_section_5() -> None:
    t = np.array([0.0, 2.5, 7.0])
    X, _, _ = PaperTrajectory().sample(t)
    expected = np.stack([0.2 * t + 0.3, 0.5 + 0.25 * np.sin(0.2 * np.pi * t), 0.2 * t, 0 * t], axis=1)
    assert np.allclose(X, expected, atol=1e-15)


def test_unknown_trajectory_lists_choices() -> None:
    with pytest.raises(ConfigError, match="paper"):
        make_reference("spiral")
