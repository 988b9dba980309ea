"""What *compare with* costs: simulated seconds per wall second of one live session, with and without a twin.

Steps the live app's SimThread (no server, no browser) through 10 s of the paper's scenario, alone
and with a twin under `none`; prints the medians of 7 and their ratio.

Run: PYTHONPATH=. python benchmarks/bench_twin.py
"""

from __future__ import annotations

import statistics
import time

from machine import print_machine  # benchmarks/ is the script's own folder

from app.sim.scenario import Scenario
from app.ui.run.sim_thread import SimThread

SIMULATED = 10.0  #: [s]
REPEATS = 7


def wall_seconds(compare: str | None) -> float:
    """Median wall time [s] of one tick that integrates SIMULATED seconds."""
    times = []
    for _ in range(REPEATS):
        runner = SimThread(Scenario())
        runner.paused = True
        if compare is not None:
            runner.compare(compare)
        runner.tick_once()  # applies the commands (the twin is made here, not timed)
        runner.step(SIMULATED)
        t0 = time.perf_counter()
        runner.tick_once()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    print_machine()
    wall_seconds("none")  # compile / warm the kernels once
    alone, twin = wall_seconds(None), wall_seconds("none")
    print(
        f"{SIMULATED:g} s simulated: alone {1e3 * alone:.0f} ms, with a twin {1e3 * twin:.0f} ms (medians of {REPEATS})"
    )
    print(
        f"ratio {twin / alone:.2f}; at 1x real time: {100 * alone / SIMULATED:.1f} % vs "
        f"{100 * twin / SIMULATED:.1f} % of a core"
    )


if __name__ == "__main__":
    main()
