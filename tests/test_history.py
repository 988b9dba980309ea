"""A live run's history: the rolling log's bounds and memory, exact state restore, and branching.

Simulation level (no server, no browser): a branch from a recorded row with unchanged settings must
continue exactly as the original did, for a noise-free scenario.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.sim import closed_loop as cl
from app.sim.history import STATE_COLUMNS, branch, ring_rows, state_at
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recorder import COLUMNS, Recorder
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.run.sim_thread import LIVE_LOG_SECONDS, SimThread

#: Noise-free, with force edges inside the window and both estimators running.
SQUARE = Scenario(controller="adaptive", force="square", force_period=1.0)


def _rows(sim: Simulation, t_from: float) -> np.ndarray:
    data = sim.recorder.array()
    return data[data[:, 0] > t_from + 1e-9]


def test_rolling_log_keeps_at_least_max_rows_and_at_most_twice() -> None:
    rec = Recorder(max_rows=ring_rows(6.0, 0.01))  # 601 rows: 6 s at 10 ms, both ends
    width = len(COLUMNS)
    lengths = []
    for k in range(5000):
        rec.append(k * 0.01, np.full(width - 1, float(k)))
        lengths.append(len(rec))
    assert max(lengths) == 2 * 601 and min(lengths[700:]) == 601 + 1  # dropped to 601, then the new row
    assert rec.nbytes <= 2 * 601 * width * 8 and rec.dropped == 5000 - len(rec)
    window = rec.window(6.0)
    assert window[-1, 0] - window[0, 0] == pytest.approx(6.0) and window.shape[0] == 601
    row = rec.at(49.99 - 3.0)
    assert row is not None and np.array_equal(row, rec.array()[-301])
    # A window ending at an earlier instant ends exactly at that row.
    past = rec.window(2.0, until=47.5)
    assert past[-1, 0] == pytest.approx(47.5) and past[0, 0] == pytest.approx(45.5)
    cut = rec.truncate_after(48.0)
    assert cut[0, 0] == pytest.approx(48.01) and rec.array()[-1, 0] == pytest.approx(48.0)


def test_the_live_log_spans_at_least_60_s() -> None:
    runner = SimThread(Scenario())  # not started
    rows = runner.sim.recorder.max_rows
    assert rows is not None and (rows - 1) * Scenario().log_dt >= LIVE_LOG_SECONDS - 1e-9
    # Its memory: 2 x 6001 rows of 53 float64 at most, ~5.1 MB per simulation.
    assert 2 * rows * len(COLUMNS) * 8 < 5.2e6


def test_rows_hold_the_whole_state_at_full_precision() -> None:
    sim = Simulation(SQUARE)
    sim.run(0.5)
    row = sim.recorder.last()
    assert row is not None
    assert np.array_equal(state_at(sim, row), sim.y)  # bit for bit, not to 10 digits as the CSV
    assert len(STATE_COLUMNS) == cl.N_STATE


def test_branch_with_unchanged_settings_continues_identically() -> None:
    original = Simulation(SQUARE)
    original.run(3.0)
    reference = original.recorder.array()
    continuation = branch(original, 1.5)  # back to t = 1.5 s, then the same settings again
    assert original.t == pytest.approx(1.5) and np.array_equal(continuation, reference[reference[:, 0] > 1.5 + 1e-9])
    original.run(1.5)  # other chunk boundaries than the first time (1000-step chunks from 1.5 s)
    again = _rows(original, 1.5)
    assert again.shape == continuation.shape
    scale = np.maximum(1.0, np.abs(continuation))
    assert np.max(np.abs(again - continuation) / scale) <= 1e-12


def test_branch_restores_a_frozen_psi_hat() -> None:
    """Adapting, then not (Ψ̂ frozen, its columns show the nominal Ψ), then adapting again."""

    def schedule(sim: Simulation, until: float) -> None:
        for t_switch, controller in ((1.0, "estimated"), (2.0, "adaptive"), (3.0, None)):
            if sim.t < t_switch - 1e-9 <= until:
                sim.run(t_switch - sim.t)
                if controller is not None:
                    sim.update(sim.scenario.replace(controller=controller))

    a = Simulation(SQUARE)
    schedule(a, 3.0)
    b = Simulation(SQUARE)
    b.run(1.0)
    b.update(b.scenario.replace(controller="estimated"))
    b.run(0.8)
    branch(b, 1.5)  # inside the frozen stretch: its Ψ̂ columns are the nominal Ψ, not the state
    row = b.recorder.last()
    assert row is not None
    assert not np.allclose(row[[C["m_c_hat"], C["I_2_hat"]]], b.y[[13, 20]])
    b.run(0.5)
    b.update(b.scenario.replace(controller="adaptive"))
    b.run(1.0)
    mine, theirs = _rows(b, 1.5), _rows(a, 1.5)
    assert mine.shape == theirs.shape
    assert np.max(np.abs(mine - theirs) / np.maximum(1.0, np.abs(theirs))) <= 1e-12


def test_branch_from_before_a_stop_runs_again() -> None:
    sim = Simulation(SQUARE.replace(K=(1e4,)))  # far too stiff for RK4 at 1 ms: it diverges
    sim.run(1.0)
    assert sim.stop is not None
    t_stop = sim.stop.t
    branch(sim, t_stop / 2)
    assert sim.running and sim.t == pytest.approx(round(t_stop / 2, 2), abs=0.011)
    sim.update(sim.scenario.replace(K=(100.0,)))
    sim.run(0.5)
    assert sim.running
