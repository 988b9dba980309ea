"""The closed loop with a student's Python controller: plant and controller states by one RK4.

The compiled loop (`app.sim.closed_loop.rk4_steps`) cannot call Python, so this one calls the
file's `control(obs)` in every RK4 stage and, between two calls, one compiled kernel
(`app.sim.student_stage.stage_into`: the plant's rates, the RK4 arithmetic, the checks, the next
`obs` buffer). It takes the same step plan and inputs and follows the same arithmetic and stop
rules as the compiled loop, so a file implementing a built-in law reproduces it to round-off.
State w = [q (7), eta_dot (4), the controller's states].

Recorder rows are the compiled loop's (`closed_loop_outputs`; for a file's run compiled in
`app.sim.student_row`) with the controller's returns in the controller columns: tau (as
applied), f_x_hat/f_y_hat and f_x_est/f_y_est = F_hat (0 when the file returns none), the *_hat
parameters = psi_hat (the nominal Psi when it returns none); V is (28) with the F~ term when it
returns F_hat and the Psi~ term when it returns psi_hat.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from app.control import obs_buffer, student
from app.control.controllers import ControllerSpec, ForceSource
from app.control.laws import LawParams
from app.control.observation import ControllerModel, Observation, own_float64
from app.control.student import Command, ControllerError, LoadedController
from app.sim import closed_loop as cl
from app.sim import student_row
from app.sim import student_stage as stage

STATUS_CONTROLLER = 4
CONTROLLER_STATUS_NAME = "controller_error"
N_PLANT = 11
_CONTROL = "control(obs)"
_ARRAY = np.ndarray
_NO_STATES = np.zeros(0)
_NO_F, _NO_PSI, _STAGE = stage.NO_F_HAT, stage.NO_PSI_HAT, stage.stage_into
_TAU = slice(cl.OUTPUT_COLUMNS.index("tau_r"), cl.OUTPUT_COLUMNS.index("tau_2") + 1)
#: Columns that come from the controller: NaN in a row whose controller call failed.
_CONTROLLER_COLUMNS = [
    cl.OUTPUT_COLUMNS.index(c)
    for c in cl.OUTPUT_COLUMNS
    if c.endswith(("_hat", "_est")) or c in ("tau_r", "tau_l", "tau_1", "tau_2", "V")
]


class Steps(NamedTuple):
    """What `StudentLoop.steps` did (the compiled loop's tuple, plus the controller's error)."""

    w: np.ndarray  #: the last good state
    done: int  #: sub-steps completed
    status: int  #: closed_loop.STATUS_* or STATUS_CONTROLLER
    rows: np.ndarray  #: recorder rows (n, len(OUTPUT_COLUMNS))
    n_rows: int
    w_rejected: np.ndarray  #: the state the failing step produced
    error: str | None  #: the controller's one-line error


class StudentLoop:
    """RK4 of plant + controller states for one loaded controller file."""

    def __init__(
        self,
        controller: LoadedController,
        model: ControllerModel,
        law: LawParams,
        plant: cl.PlantParams,
        limits: cl.Limits,
    ) -> None:
        self.controller = controller
        self.model = model
        self.law = law
        self.plant = plant
        self.limits = limits
        self.returns: tuple[bool, bool] | None = None  #: (F_hat, psi_hat) returned, from the first call
        self._plain = True  #: the returns go to the kernel unconverted (until one is not a float64 vector)
        self._no_states = _NO_STATES if controller.n_states == 0 else None  #: state_dot when not returned
        self._size = obs_buffer.size(controller.n_states)
        self._row_ws = student_row.workspace(law, plant)
        self._ws = stage.workspace(N_PLANT + controller.n_states, law, plant, limits, model.geo)
        stage.compiled()
        student_row.compiled()

    @property
    def spec(self) -> ControllerSpec:
        """The file's ControllerSpec: F_hat estimated when it returns F_hat, Psi adapted when psi_hat."""
        force, psi = self.returns or (False, False)
        return self.controller.spec(force, psi)

    def initial_state(self, q0: np.ndarray, scenario: object) -> np.ndarray:
        """w(0) = [q0, 0, initial_state(scenario)] (ControllerError from the file's initial_state)."""
        return np.concatenate([q0, np.zeros(4), self.controller.initial_state(scenario)])

    def adopt(self, plant_state: np.ndarray, scenario: object) -> tuple[np.ndarray, str | None]:
        """w for a live switch to this file: the robot's state, then initial_state(scenario) (zeros and
        the error if that fails)."""
        try:
            return np.concatenate([plant_state, self.controller.initial_state(scenario)]), None
        except ControllerError as exc:
            return np.concatenate([plant_state, np.zeros(self.controller.n_states)]), str(exc)

    def command(self, t: float, w: np.ndarray, ref: np.ndarray, F_sensor: np.ndarray) -> tuple[Observation, Command]:
        """obs at state w and the controller's checked command."""
        obs = Observation(t, w[:N_PLANT], ref, F_sensor, w[N_PLANT:], self.model)
        cmd = self.controller.command(obs)
        if self.returns is None:
            self.returns = (cmd.F_hat is not None, cmd.psi_hat is not None)
        return obs, cmd

    def derivative(self, t: float, w: np.ndarray, ref: np.ndarray, F: np.ndarray, F_sensor: np.ndarray) -> np.ndarray:
        """w_dot: the plant under the controller's torques (motors saturate at tau_max), its states."""
        _, cmd = self.command(t, w, ref, F_sensor)
        w_dot = np.empty(w.shape[0])
        own = [np.array(a, dtype=float) for a in (w, cmd.tau, cmd.state_dot, F)]  # C, writable: one compiled form
        stage.rates_into(self._ws, *own, w_dot)
        return w_dot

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
        """RK4 over the planned sub-steps; stops before a step that leaves a bad state or fails.

        With a `budget` [s of wall time] it also stops, status OK, after the first sub-step that
        completes a step (`complete`) once the budget is spent: a slow file answers in time.
        """
        end = None if budget is None else time.perf_counter() + budget
        rows = np.empty((int(np.count_nonzero(log_after)), len(cl.OUTPUT_COLUMNS)))
        r = 0
        # What the controller sees: read-only copies, as row views made at once (X_d, X_d_dot, X_d_ddot
        # of step i's stage input k at 9 i + 3 k; the sensor at 3 i + k); the kernels get the originals.
        seen, readings = own_float64(refs.reshape(-1, 4)), own_float64(sensors.reshape(-1, 2))
        seen.flags.writeable = readings.flags.writeable = False
        seen_rows, reading_rows = list(seen), list(readings)
        pushes = np.array(forces, dtype=float, order="C")  # the kernel's own
        ws, (w, w_next) = self._ws, stage.states(self._ws)
        buf = np.empty(self._size)
        stage.begin_into(ws, np.array(w0, dtype=float), buf)
        clock = student.CALL_CLOCK
        if clock is not None:
            clock[1] = student.CALL_CONTROL  # then only each call's start: cleared once, after the chunk
        status = cl.STATUS_OK
        try:
            for i, h in enumerate(hs.tolist()):
                t, a, b = starts[i], 9 * i, 3 * i
                last = seen_rows[a + 6], seen_rows[a + 7], seen_rows[a + 8], reading_rows[b + 2]
                try:
                    status, buf = self._step(i, t, h, seen_rows, reading_rows, last, pushes, buf, clock)
                except ControllerError as exc:
                    return Steps(w.copy(), i, STATUS_CONTROLLER, rows, r, w.copy(), str(exc))
                if status != cl.STATUS_OK:
                    return Steps(w.copy(), i, status, rows, r, w_next.copy(), None)
                if log_after[i]:
                    error = self._recorded(t + h, w, last, refs[i, 2], forces[i, 2], sensors[i, 2], rows[r])
                    r += 1
                    if error is not None:
                        return Steps(w.copy(), i + 1, STATUS_CONTROLLER, rows, r, w.copy(), error)
                if end is not None and complete is not None and complete[i] and time.perf_counter() > end:
                    return Steps(w.copy(), i + 1, cl.STATUS_OK, rows, r, w.copy(), None)
        finally:
            if clock is not None:
                clock[0] = 0.0
        return Steps(w.copy(), hs.shape[0], cl.STATUS_OK, rows, r, w.copy(), None)

    def _step(
        self,
        i: int,
        t: float,
        h: float,
        seen: list[np.ndarray],
        readings: list[np.ndarray],
        last: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        pushes: np.ndarray,
        buf: np.ndarray,
        clock: Any,
    ) -> tuple[int, np.ndarray]:
        """Step i's four stages: the file's control(obs), then the compiled stage, each (ControllerError
        when the file raises or breaks the contract); the status and the next step's `obs` buffer."""
        ctrl, model, observe, stage_into, ws, size = (
            self.controller,
            self.model,
            Observation.of,
            _STAGE,
            self._ws,
            self._size,
        )
        control, no_states, plain, status = ctrl.control, self._no_states, self._plain, cl.STATUS_OK
        a, b, t_mid = 9 * i, 3 * i, t + 0.5 * h
        mid = seen[a + 3], seen[a + 4], seen[a + 5], readings[b + 1]
        for s, t_s, (Xd, Xd_dot, Xd_ddot, F_sensor) in (
            (0, t, (seen[a], seen[a + 1], seen[a + 2], readings[b])),
            (1, t_mid, mid),
            (2, t_mid, mid),
            (3, t + h, last),
        ):
            obs = observe(t_s, buf, Xd, Xd_dot, Xd_ddot, F_sensor, model)
            if clock is not None:
                clock[0] = time.monotonic()
            try:
                out = control(obs)
            except BaseException as exc:  # whatever the file raises ends its run, never the process
                raise ctrl.failure(exc, control, _CONTROL) from None
            # Vectors go to the kernel as they are (its signature checks float64 and 1-D, it checks
            # lengths); anything else gets the full check, which converts or says what is wrong.
            if type(out) is dict and plain:
                get = out.get
                tau, state_dot, F_hat, psi_hat = (
                    get("tau"),
                    get("state_dot", no_states),
                    get("F_hat", _NO_F),
                    get("psi_hat", _NO_PSI),
                )
                vectors = type(tau) is _ARRAY and type(state_dot) is _ARRAY
                if not (vectors and type(F_hat) is _ARRAY and type(psi_hat) is _ARRAY):
                    tau, state_dot, F_hat, psi_hat = self._returned(out)
            else:
                tau, state_dot, F_hat, psi_hat = self._returned(out)
            if self.returns is None:
                self.returns = (F_hat is not _NO_F, psi_hat is not _NO_PSI)
            buf = np.empty(size)
            try:
                status = stage_into(ws, tau, state_dot, F_hat, psi_hat, pushes, i, s, h, buf)
            except TypeError:  # another dtype or a column: from now on this loop converts as `checked` does
                if not plain:
                    raise
                plain = self._plain = False
                status = stage_into(ws, *self._returned(out), pushes, i, s, h, buf)
            if status == stage.BAD_RETURN:
                raise _refused(ctrl, out)
        return status, buf

    def _returned(self, out: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`LoadedController.returned`, with the kernel's zeros for an F_hat or psi_hat not returned."""
        tau, state_dot, F_hat, psi_hat = self.controller.returned(out)
        return tau, state_dot, _NO_F if F_hat is None else F_hat, _NO_PSI if psi_hat is None else psi_hat

    def outputs(
        self, t: float, w: np.ndarray, ref: np.ndarray, F: np.ndarray, F_sensor: np.ndarray, call: bool = True
    ) -> tuple[np.ndarray, str | None]:
        """One recorder row for state w, and the controller's error (its columns NaN) if it failed."""
        if not call:
            return record_row(self.law, self.plant, w, ref, F, F_sensor, None), None
        ro_ref, ro_sensor = own_float64(ref), own_float64(F_sensor)
        ro_ref.flags.writeable = ro_sensor.flags.writeable = False
        row = np.empty(len(cl.OUTPUT_COLUMNS))
        seen = (ro_ref[0], ro_ref[1], ro_ref[2], ro_sensor)
        return row, self._recorded(t, np.array(w, dtype=float), seen, ref, F, F_sensor, row)

    def _recorded(
        self,
        t: float,
        w: np.ndarray,
        seen: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        ref: np.ndarray,
        F: np.ndarray,
        F_sensor: np.ndarray,
        row: np.ndarray,
    ) -> str | None:
        """outputs() into row: the controller called at w (C float64) on seen = (X_d, X_d_dot, X_d_ddot, F_sensor)."""
        buf = np.empty(obs_buffer.size(self.controller.n_states))
        obs_buffer.observe_state_into(w, self.model.geo, buf)
        ctrl = self.controller
        try:
            out = ctrl.call(
                ctrl.control, Observation.of(t, buf, seen[0], seen[1], seen[2], seen[3], self.model), _CONTROL
            )
            tau, state_dot, F_hat, psi_hat = ctrl.returned(out)
            F_hat_or_0 = stage.NO_F_HAT if F_hat is None else F_hat
            psi_hat_or_0 = stage.NO_PSI_HAT if psi_hat is None else psi_hat
            if not stage.returns_finite(tau, state_dot, F_hat_or_0, psi_hat_or_0):
                raise _refused(ctrl, out)
        except ControllerError as exc:
            row[:] = record_row(self.law, self.plant, w, ref, F, F_sensor, None)
            return str(exc)
        if self.returns is None:
            self.returns = (F_hat is not None, psi_hat is not None)
        force = int(ForceSource.ESTIMATE if F_hat is not None else ForceSource.NONE)
        student_row.row_into(
            self._row_ws, w, ref, F, F_sensor, tau, F_hat_or_0, psi_hat_or_0, force, psi_hat is not None, row
        )
        return None


def _refused(controller: LoadedController, out: object) -> ControllerError:
    """The error for a return with a non-finite value, as the full check names it."""
    try:
        controller.checked(out)
    except ControllerError as exc:
        return exc
    return ControllerError(f"{controller.path}: control(obs) returned a non-finite value")


def row_law(law: LawParams, force: bool, psi: bool) -> LawParams:
    """The law a recorder row is computed with: F_hat and psi_hat as the file returns them, tau unsaturated."""
    source = int(ForceSource.ESTIMATE if force else ForceSource.NONE)
    return law._replace(force_source=source, adapts=psi, tau_max=np.full(4, np.inf))


def record_row(
    law: LawParams,
    plant: cl.PlantParams,
    w: np.ndarray,
    ref: np.ndarray,
    F: np.ndarray,
    F_sensor: np.ndarray,
    cmd: Command | None,
) -> np.ndarray:
    """The recorder row of state w under the controller's command (None: no command, its columns NaN)
    (the loop computes its rows with `app.sim.student_row`, the same arithmetic compiled)."""
    y = np.zeros(cl.N_STATE)
    y[:N_PLANT] = w[:N_PLANT]
    if cmd is not None and cmd.F_hat is not None:
        y[cl.F_HAT] = cmd.F_hat
    if cmd is not None and cmd.psi_hat is not None:
        y[cl.PSI_HAT] = cmd.psi_hat
    force, psi = (cmd.F_hat is not None, cmd.psi_hat is not None) if cmd is not None else (False, False)
    row = cl.closed_loop_outputs(y, ref, F, F_sensor, row_law(law, force, psi), plant)
    if cmd is None:
        row[_CONTROLLER_COLUMNS] = np.nan
    else:
        row[_TAU] = np.minimum(np.maximum(cmd.tau, -law.tau_max), law.tau_max)
    return row


def unloaded_spec(path: str) -> ControllerSpec:
    """The spec of a controller file that does not load: it runs nothing, so it estimates nothing."""
    p = Path(path)
    return ControllerSpec(str(p), ForceSource.NONE, False, p.stem, f"your file {p.name}", from_file=True)
