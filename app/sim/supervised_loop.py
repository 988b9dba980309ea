"""The server's side of a controller file's run: `StudentLoop`'s API, answered by a supervised worker.

`Simulation` holds a `SupervisedLoop` where it would hold a `StudentLoop`: the same methods and
results, but the file's code runs in the worker (`app.sim.supervisor`). When the worker had to be
stopped, `steps` and `outputs` answer as a failing controller does (STATUS_CONTROLLER and the
message), so the run stops with everything recorded up to the last chunk the worker returned.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec
from app.control.laws import LawParams
from app.control.student import ControllerError, ControllerInfo
from app.sim import closed_loop as cl
from app.sim.controller_files import ControllerFile
from app.sim.student_loop import STATUS_CONTROLLER, Steps, record_row
from app.sim.supervisor import Worker, WorkerStoppedError

#: Sub-steps per request (a run with a budget: the live app) or per part of a request (a headless
#: run) to a controller file's worker: a worker that has to be stopped loses at most this many
#: steps of rows (0.25 s at dt = 1 ms). Each part costs the worker ~80 us of message and wake-up
#: (measured): 0.3 us a step at 250, 0.8 at 100 (a headless Theorem 3 run 2.4 % faster at 250).
FILE_CHUNK = 250


class SupervisedLoop:
    """One controller file's loop in `worker`, with these settings."""

    def __init__(self, worker: Worker, controller: ControllerInfo, law: LawParams, plant: cl.PlantParams) -> None:
        self.worker = worker
        self.controller = controller
        self.law = law
        self.plant = plant
        self._returns: tuple[bool, bool] | None = None

    @property
    def returns(self) -> tuple[bool, bool] | None:
        """(F_hat, psi_hat) returned, from the file's first call (None: not called yet)."""
        return self._returns

    @returns.setter
    def returns(self, value: tuple[bool, bool] | None) -> None:
        self._returns = value
        if self.worker.alive:
            self._call("returns", value)

    @property
    def spec(self) -> ControllerSpec:
        """The file's ControllerSpec: F_hat estimated when it returns F_hat, Psi adapted when psi_hat."""
        force, psi = self._returns or (False, False)
        return self.controller.spec(force, psi)

    def _call(self, op: str, *args: object, on_part: Callable[[Any], None] | None = None) -> object:
        value, returns = self.worker.request((op, *args), on_part)
        if returns is not None:
            self._returns = returns
        return value

    def initial_state(self, q0: np.ndarray, scenario: object) -> np.ndarray:
        """w(0) = [q0, 0, initial_state(scenario)] (ControllerError when the file's initial_state fails)."""
        value = self._call("initial_state", q0, scenario)
        assert isinstance(value, np.ndarray)
        return value

    def adopt(self, plant_state: np.ndarray, scenario: object) -> tuple[np.ndarray, str | None]:
        """w for a live switch to this file (zeros and the error when initial_state fails)."""
        try:
            value = self._call("adopt", plant_state, scenario)
            assert isinstance(value, tuple)
            return value[0], value[1]
        except ControllerError as exc:
            return np.concatenate([plant_state, np.zeros(self.controller.n_states)]), str(exc)

    def steps(
        self,
        w0: np.ndarray,
        starts: np.ndarray,
        hs: np.ndarray,
        refs: np.ndarray,
        forces: np.ndarray,
        sensors: np.ndarray,
        log_after: np.ndarray,
        complete: np.ndarray | None = None,
        budget: float | None = None,
    ) -> Steps:
        """RK4 over the planned sub-steps, in the worker; a stopped worker stops the run at w0.

        Without a budget, a plan longer than FILE_CHUNK goes in one request answered in parts of
        FILE_CHUNK sub-steps (`steps_in_parts`): the worker never waits for the server between two
        parts, and a worker stopped mid-plan stops the run after the last part it sent.
        """
        plan = (starts, hs, refs, forces, sensors, log_after, complete)
        if budget is None and hs.shape[0] > FILE_CHUNK:
            return self._in_parts(w0, plan)
        try:
            steps = self._call("steps", w0, *plan, budget)
        except ControllerError as exc:  # the worker was stopped (or failed outside a step)
            return _stopped_at(w0, [], str(exc))
        assert isinstance(steps, Steps)
        return steps

    def _in_parts(self, w0: np.ndarray, plan: tuple[np.ndarray | None, ...]) -> Steps:
        """`steps` as one "steps_in_parts" request: the parts' Steps joined."""
        parts: list[Steps] = []

        def take(part: tuple[Steps, tuple[bool, bool] | None]) -> None:
            parts.append(part[0])
            if part[1] is not None:
                self._returns = part[1]

        try:
            self._call("steps_in_parts", FILE_CHUNK, w0, *plan, on_part=take)
        except ControllerError as exc:  # stopped (or failed outside a step) after the parts it sent
            if not parts or parts[-1].status == cl.STATUS_OK:
                return _stopped_at(parts[-1].w if parts else w0, parts, str(exc))
        last = parts[-1]
        return Steps(last.w, sum(p.done for p in parts), last.status, _rows(parts), sum(p.n_rows for p in parts),
                     last.w_rejected, last.error)  # fmt: skip

    def outputs(
        self, t: float, w: np.ndarray, ref: np.ndarray, F: np.ndarray, F_sensor: np.ndarray, call: bool = True
    ) -> tuple[np.ndarray, str | None]:
        """One recorder row for state w and the controller's error; without a call, computed here."""
        if not call:
            return record_row(self.law, self.plant, w, ref, F, F_sensor, None), None
        try:
            value = self._call("outputs", t, w, ref, F, F_sensor, True)
            assert isinstance(value, tuple)
            return value[0], value[1]
        except ControllerError as exc:
            return record_row(self.law, self.plant, w, ref, F, F_sensor, None), str(exc)


def _rows(parts: list[Steps]) -> np.ndarray:
    """The recorder rows of these parts of a plan, in order."""
    return np.concatenate([np.empty((0, len(cl.OUTPUT_COLUMNS)))] + [p.rows[: p.n_rows] for p in parts])


def _stopped_at(w: np.ndarray, parts: list[Steps], error: str) -> Steps:
    """Steps of a worker stopped at state w, after the parts it completed."""
    return Steps(w, sum(p.done for p in parts), STATUS_CONTROLLER, _rows(parts), sum(p.n_rows for p in parts), w, error)


def supervised_loop(
    worker: Worker,
    file: ControllerFile,
    old: SupervisedLoop | None,
    fresh: bool,
    law: LawParams,
    plant: cl.PlantParams,
    limits: cl.Limits,
) -> SupervisedLoop:
    """The loop of `file` with these settings: the file as it is now (`fresh`), else the version `old` runs.

    A live change of settings keeps the file's module in the worker (its globals too); a reset, a
    new file or a worker that had to be stopped loads the file again. Raises ControllerFileError
    when the file does not load and WorkerStoppedError when the worker cannot load it in time.
    """
    worker.path = file.path
    same = old is not None and old.worker is worker and old.controller.path == file.path and worker.alive
    if same and not fresh and old is not None:
        try:
            worker.request(("configure", law, plant, limits))
            loop = SupervisedLoop(worker, old.controller, law, plant)
            loop._returns = old._returns
            return loop
        except WorkerStoppedError:
            pass  # load it again below
    info, _ = worker.request(("load", str(file.path), law, plant, limits))
    assert isinstance(info, ControllerInfo)
    return SupervisedLoop(worker, info, law, plant)
