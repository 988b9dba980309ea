"""What the live app's history costs: rows held, memory of the rolling log and of a branch's original.

Steps a live SimThread (no server, no browser) through 150 s of the paper's scenario and prints,
every 10 s, how many rows the rolling log holds, the span they cover and the bytes of its buffer
(and what tracemalloc sees allocated, to check that the buffer is all of it); then the time of a
scrub lookup, of a branch at t = 100 s and the size of the original continuation it keeps.

Run: PYTHONPATH=. python benchmarks/bench_history.py
"""

from __future__ import annotations

import statistics
import time
import tracemalloc

from machine import print_machine  # benchmarks/ is the script's own folder

from app.sim import history
from app.sim.recorder import COLUMNS
from app.sim.scenario import Scenario
from app.ui.run.sim_thread import LIVE_LOG_SECONDS, SimThread

SIMULATED = 150.0  #: [s]
REPORT_EVERY = 10.0  #: [s]


def main() -> None:
    print_machine()
    runner = SimThread(Scenario())  # never started: stepped here
    runner.paused = True
    runner.tick_once()
    rec = runner.sim.recorder
    row_bytes = len(COLUMNS) * 8
    print(f"rolling log: max_rows = {rec.max_rows} ({LIVE_LOG_SECONDS:g} s at 10 ms, both ends), {row_bytes} B a row")
    print(" t [s]  rows   span [s]  buffer [MB]  traced [MB]")
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    t = 0.0
    while t < SIMULATED - 1e-9:
        runner.step(REPORT_EVERY)
        runner.tick_once()
        t += REPORT_EVERY
        span = rec.span()
        assert span is not None
        traced = (tracemalloc.get_traced_memory()[0] - base) / 1e6
        print(f"{t:6.0f} {len(rec):6d} {span[1] - span[0]:9.2f} {rec.nbytes / 1e6:12.2f} {traced:12.2f}")
    tracemalloc.stop()
    lookups = []
    for k in range(200):
        t0 = time.perf_counter()
        rec.at(100.0 + 0.01 * k)
        rec.window(20.0, 100.0 + 0.01 * k)
        lookups.append(time.perf_counter() - t0)
    print(f"scrub (the row and a 20 s window at the cursor): median {1e6 * statistics.median(lookups):.0f} µs")
    t0 = time.perf_counter()
    original = history.branch(runner.sim, 100.0)  # the thread is not running: no race
    print(
        f"branch at t = 100 s: {1e3 * (time.perf_counter() - t0):.1f} ms; original continuation kept: "
        f"{original.shape[0]} rows = {original.nbytes / 1e6:.2f} MB"
    )


if __name__ == "__main__":
    main()
