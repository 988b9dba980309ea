"""A run's history: the whole closed-loop state of every recorded row, and branching from it.

A recorder row holds the closed-loop state y = [q, η̇, F̂, Ψ̂] (`app.sim.closed_loop`) at full
float64 precision: q and η̇ in their own columns, F̂'s state in f_x_est, f_y_est, and Ψ̂ in the
m_c_hat ... I_2_hat columns, except while the controller does not adapt: those columns then show
the nominal Ψ its law uses, while the state Ψ̂ stays frozen where adaptation left it (Eq. (45) is
off). `FrozenPsi` keeps those frozen values (one entry per switch into or out of adapting), so
`state_at` rebuilds y exactly and `branch` restarts a Simulation from any recorded instant.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from app.errors import ConfigError
from app.sim import closed_loop as cl
from app.sim.forces import DragForce
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recorder import TIME_TOL

if TYPE_CHECKING:
    from app.sim.simulation import Simulation

#: The columns that hold y's parts, in y's order (q, η̇, F̂, Ψ̂).
STATE_COLUMNS: tuple[str, ...] = (
    *("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2"),
    *("theta_r_dot", "theta_l_dot", "theta_1_dot", "theta_2_dot"),
    *("f_x_est", "f_y_est"),
    *("m_c_hat", "m_w_hat", "m_1_hat", "m_2_hat", "I_c_hat", "I_w_hat", "I_1_hat", "I_2_hat"),
)
_STATE_INDEX = np.array([C[name] for name in STATE_COLUMNS])
_PSI_COLUMNS = _STATE_INDEX[cl.PSI_HAT]


def ring_rows(seconds: float, log_dt: float) -> int:
    """Rows a rolling log must keep so that it spans at least `seconds` (both ends included)."""
    return round(seconds / log_dt) + 1


class FrozenPsi:
    """Ψ̂'s state where the rows do not show it: for each stretch of the run, None (adapting: the
    rows hold Ψ̂) or the frozen value, keyed by the time the stretch began (rows later than it)."""

    def __init__(self) -> None:
        self._since: list[tuple[float, np.ndarray | None]] = [(-math.inf, None)]

    def restart(self, adapts: bool, psi_hat: np.ndarray) -> None:
        """A new run (t = 0): its first row already follows the law it starts with."""
        self._since = [(-math.inf, None if adapts else np.array(psi_hat, dtype=float))]

    def switch(self, t: float, adapts: bool, psi_hat: np.ndarray) -> None:
        """The law changed at time t (rows after t follow it); a no-op if it adapts as before."""
        if (self._since[-1][1] is None) == adapts:
            return
        self._since.append((t, None if adapts else np.array(psi_hat, dtype=float)))

    def value(self, row: np.ndarray) -> np.ndarray:
        """Ψ̂'s state at a recorded row."""
        t = float(row[0])
        frozen = next(value for since, value in reversed(self._since) if since < t - TIME_TOL)
        return np.array(row[_PSI_COLUMNS], dtype=float) if frozen is None else frozen.copy()

    def cut(self, t: float) -> None:
        """Forget the switches at or after t (the run is restarted from t)."""
        self._since = [self._since[0], *[(s, v) for s, v in self._since[1:] if s < t - TIME_TOL]]

    def prune(self, t_oldest: float) -> None:
        """Forget stretches that ended before the oldest row still recorded."""
        while len(self._since) > 1 and self._since[1][0] < t_oldest - TIME_TOL:
            self._since = [(-math.inf, self._since[1][1]), *self._since[2:]]

    def __len__(self) -> int:
        return len(self._since)


def state_at(sim: Simulation, row: np.ndarray) -> np.ndarray:
    """The closed-loop state y (N_STATE,) of one of `sim`'s recorded rows, exactly as integrated."""
    y = np.array(row[_STATE_INDEX], dtype=float)
    y[cl.PSI_HAT] = sim.frozen_psi.value(row)
    return y


def branch(sim: Simulation, t: float) -> np.ndarray:
    """Restart `sim` from its recorded state at time t (the row at or before t), keeping its current
    settings; returns the rows it had recorded after that instant (the original continuation).

    With unchanged settings and no sensor noise the run then continues exactly as it did (the
    integrator's inputs are functions of the step number; tests/test_history.py). The sensor
    noise is not rewound: it continues with fresh draws.
    """
    if sim.student is not None:  # its own states are not in the rows
        raise ConfigError("a run of a controller file cannot be resumed from the past: press Reset instead")
    row = sim.recorder.at(t)
    if row is None:
        raise ConfigError("nothing has been recorded yet to branch from")
    t_b = float(row[0])
    y = state_at(sim, row)
    status = int(cl.check_state(y, sim.limits))
    if status != cl.STATUS_OK:
        raise ConfigError(f"cannot resume from t = {t_b:.2f} s: that state is {cl.STATUS_NAMES[status]}")
    continuation = sim.recorder.truncate_after(t_b)
    sim.y = y
    sim.step_count = round(t_b / sim.scenario.dt)
    sim.stop = None
    if sim.jump is not None and sim.jump.t > t_b - TIME_TOL:
        sim.jump = None  # a trajectory jump after t_b is not in this run's past any more
    sim.frozen_psi.cut(t_b)
    sim.frozen_psi.switch(t_b, sim.law.adapts, y[cl.PSI_HAT])
    if isinstance(sim.force, DragForce):
        sim.force.set((0.0, 0.0))  # nobody holds the handle at the instant resumed from
    return continuation
