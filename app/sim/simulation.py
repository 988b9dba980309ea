"""Simulation: a Scenario's closed loop stepped by RK4, recorded, and stopped with a reason."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.control.controllers import ControllerSpec, controller_spec, is_controller_file
from app.control.laws import LawParams
from app.control.references import Reference, make_reference
from app.control.student import ControllerError, ControllerFileError, ControllerInfo
from app.errors import ConfigError
from app.model.parameters import PlantModification, beta_from_model, psi_from_model, psi_to_beta
from app.model.robot import RobotModel, load_robot
from app.sim import closed_loop as cl
from app.sim.controller_files import ControllerFile, trusted
from app.sim.divergence import (
    JUMP_MEMORY,
    REFERENCE_JUMP,
    ReferenceJump,
    divergence_cause,
    reference_jump,
    stop_message,
)
from app.sim.forces import DragForce, ForceProfile, make_force
from app.sim.history import FrozenPsi
from app.sim.recorder import Recorder, Recording
from app.sim.scenario import Scenario
from app.sim.student_loop import (
    CONTROLLER_STATUS_NAME,
    N_PLANT,
    STATUS_CONTROLLER,
    unloaded_spec,
)
from app.sim.supervised_loop import FILE_CHUNK, SupervisedLoop, supervised_loop
from app.sim.supervisor import Supervision, Worker

#: Stage times are pulled this fraction of a step inside the step, so a piecewise force is read on
#: the step's own side of an edge (the step is split at any edge strictly inside it).
_EDGE_NUDGE = 1e-9
#: Steps integrated per call into the compiled loop (inputs for them are sampled at once).
_MAX_CHUNK = 1000
#: Steps of a controller file's run without a budget per request to its worker (answered in parts):
#: each request costs ~1.7 ms of the server's side and messages (measured), 0.3 us a step at this.
_MAX_FILE_PLAN = 5000


@dataclass(frozen=True)
class StopReason:
    """Why a run stopped early."""

    status: str  #: diverged | singular | joint_limit | controller_error
    t: float  #: simulation time of the last good state [s]
    message: str


class Simulation:
    """The closed loop of one Scenario; `advance` moves it on, `reset` puts it back to t = 0.

    A scenario whose controller is a .py path runs that student's file (`app.control.student`):
    the `controller` given here, or the file the command line trusted; the Python RK4 path
    (`app.sim.student_loop`) then replaces the compiled loop, with the same API and outputs, in a
    supervised worker process (`app.sim.supervisor`, under `supervision`'s limits).
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotModel | None = None,
        force: ForceProfile | None = None,
        max_rows: int | None = None,
        controller: ControllerFile | None = None,
        supervision: Supervision | None = None,
    ) -> None:
        self.robot = robot or load_robot()
        self.recorder = Recorder(max_rows)
        #: Psi_hat's state where the recorder rows do not hold it (app.sim.history: rewind and branch)
        self.frozen_psi = FrozenPsi()
        self._force_override = force
        self.controller_file = controller
        self.supervision = supervision
        self._worker: Worker | None = None  #: the worker of the controller file, started at its first run
        self.student: SupervisedLoop | None = None
        self.jump: ReferenceJump | None = None  #: the last live reference jump since t = 0
        self.scenario = scenario
        self.step_count = 0
        self.stop: StopReason | None = None
        self._call_at_record = True
        self._configure(scenario)
        self.reset()

    # -- configuration -----------------------------------------------------------------------
    def _configure(self, sc: Scenario) -> None:
        g = self.robot.geometry
        student = is_controller_file(sc.controller)
        spec = self.student.spec if student and self.student else controller_spec("none" if student else sc.controller)
        psi_nominal = psi_from_model(self.robot.model)
        self.law = LawParams(
            force_source=int(spec.force_source),
            adapts=spec.adapts_parameters,
            geo=g.as_array(),
            Pi=psi_to_beta(g.L_c1, g.L_c2),
            psi_nominal=psi_nominal,
            gains=sc.gains(),
            tau_max=np.full(4, sc.torque_limit),
        )
        plant_model = PlantModification(sc.payload, sc.param_scale).apply(self.robot)
        self.plant = cl.PlantParams(
            geo=g.as_array(), beta=beta_from_model(plant_model), psi=psi_nominal * sc.param_scale
        )
        self.limits = cl.Limits(arm=np.array(self.robot.arm_limits, dtype=float), singular_sin=sc.singular_sin)
        self.reference: Reference = make_reference(sc.trajectory)
        if self._force_override is not None:
            self.force: ForceProfile = self._force_override
        elif sc.force == DragForce.name:
            keep = getattr(self, "force", None)
            self.force = keep if isinstance(keep, DragForce) else DragForce()
        else:
            self.force = make_force(sc)
        self.log_every = max(1, round(sc.log_dt / sc.dt))
        self.student = None if not student else self._student_loop(sc, fresh=False)
        if self.student is None:
            self._w_for: ControllerInfo | None = None  # w is stale once a built-in law runs

    @property
    def worker(self) -> Worker | None:
        """The supervised worker process that runs the controller file (None: none started)."""
        return self._worker

    def close(self) -> None:
        """Stop the controller file's worker, if any (it also stops when the Simulation is dropped)."""
        if self._worker is not None:
            self._worker.close()

    def _student_loop(self, sc: Scenario, fresh: bool) -> SupervisedLoop | None:
        """The Python loop of the scenario's controller file, or None (and a stop) if it does not load.

        A live change (`fresh` False) keeps the version of the file the run started with; a reset
        takes the file as loaded now, so a saved edit runs from t = 0 and never mid-run.
        """
        if self.controller_file is None or self.controller_file.path.resolve() != Path(sc.controller).resolve():
            self.controller_file = trusted(sc.controller)
        if self._worker is None:
            self._worker = Worker(self.supervision)
        file = self.controller_file
        try:
            return supervised_loop(self._worker, file, self.student, fresh, self.law, self.plant, self.limits)
        except (ControllerFileError, ControllerError) as exc:  # a worker stopped while loading: the same
            self._call_at_record = False  # nothing to call: the file does not load
            self.stop = StopReason(CONTROLLER_STATUS_NAME, self.t, f"does not load: {exc}")
            return None

    @property
    def controller_spec(self) -> ControllerSpec:
        """What the running controller estimates and adapts (a file's: from what it returns)."""
        if self.student is not None:
            return self.student.spec
        if is_controller_file(self.scenario.controller):
            return unloaded_spec(self.scenario.controller)
        return controller_spec(self.scenario.controller)

    def update(self, scenario: Scenario) -> None:
        """Take new settings now, keeping the state (live changes of gains, controller, force).

        A new trajectory is taken as it is at the current t: if that moves X_d by more than
        REFERENCE_JUMP, the jump is remembered and a stop soon after names it.
        """
        old_name, old_reference = self.scenario.trajectory, self.reference
        self.scenario = scenario
        self._configure(scenario)
        if scenario.trajectory != old_name and self.step_count > 0:
            size = reference_jump(old_reference, self.reference, self.t)
            if size > REFERENCE_JUMP:
                self.jump = ReferenceJump(self.t, size, old_name, scenario.trajectory)
        self.frozen_psi.switch(self.t, self.law.adapts, self.y[cl.PSI_HAT])
        span = self.recorder.span()
        if span is not None:
            self.frozen_psi.prune(span[0])

    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0; the recording restarts."""
        sc = self.scenario
        y = np.zeros(cl.N_STATE)
        y[cl.Q] = sc.q0
        if sc.psi_hat0 is not None:
            y[cl.PSI_HAT] = sc.psi_hat0
        status = int(cl.check_state(y, self.limits))
        if status != cl.STATUS_OK:
            raise ConfigError(f"initial state q0 = {list(sc.q0)} is not admissible: {cl.STATUS_NAMES[status]}")
        self.y = y
        self._rng = np.random.default_rng(sc.seed)  # at reset only: a live change keeps the noise going
        self.step_count = 0
        self.stop = None
        self.jump = None
        self.recorder.clear()
        self._call_at_record = True
        if is_controller_file(sc.controller):
            self.student = self._student_loop(sc, fresh=True)  # the file as loaded now
            self.w = np.concatenate([y[:11], np.zeros(0 if self.student is None else self.student.controller.n_states)])
        self._w_for = None if self.student is None else self.student.controller
        if self.student is not None:
            self.student.returns = None  # what it returns is probed afresh
            try:
                self.w = self.student.initial_state(y[cl.Q], sc)
            except ControllerError as exc:
                self.stop = StopReason(CONTROLLER_STATUS_NAME, 0.0, f"stopped at t = 0.000 s: {exc}")
                self._call_at_record = False  # no state to call control() with
        self.frozen_psi.restart(self.law.adapts, y[cl.PSI_HAT])
        self._record()

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self.step_count * self.scenario.dt

    @property
    def running(self) -> bool:
        """False once the run stopped on a bad state."""
        return self.stop is None

    # -- stepping ------------------------------------------------------------------------------
    def _inputs(self, t_starts: np.ndarray, hs: np.ndarray) -> tuple[np.ndarray, ...]:
        """refs (n, 3, 3, 4), forces (n, 3, 2), sensor readings (n, 3, 2) at each step's stages."""
        n = hs.shape[0]
        times = np.stack([t_starts, t_starts + 0.5 * hs, t_starts + hs], axis=1)
        X, dX, ddX = self.reference.sample(times.ravel())
        refs = np.stack([X, dX, ddX], axis=1).reshape(n, 3, 3, 4)
        inner = times.copy()
        inner[:, 0] += _EDGE_NUDGE * hs
        inner[:, 2] -= _EDGE_NUDGE * hs
        forces = self.force.sample(inner.ravel()).reshape(n, 3, 2)
        sensors = forces + np.asarray(self.scenario.sensor_bias, dtype=float)
        if self.scenario.sensor_noise > 0:
            noise = self._rng.normal(0.0, self.scenario.sensor_noise, size=(n, 1, 2))
            sensors = sensors + noise
        return refs, forces, sensors

    def _plan(self, k0: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sub-steps covering steps k0..k0+n, split at any force edge strictly inside a step.

        Returns start times, sizes, and for each sub-step the global step it completes (-1 if it
        ends at an edge inside a step).
        """
        dt = self.scenario.dt
        steps = k0 + np.arange(n)
        starts = steps * dt
        t0, t1 = starts[0], starts[-1] + dt
        edges = self.force.breakpoints(t0, t1)
        if edges.size == 0:
            return starts, np.full(n, dt), steps + 1
        grid = np.concatenate([starts, [t1]])
        tol = _EDGE_NUDGE * 1e3 * dt
        inside = np.array([e for e in edges if np.min(np.abs(grid - e)) > tol])
        nodes = np.sort(np.concatenate([grid, inside]))
        ends = np.full(nodes.size - 1, -1)
        on_grid = np.isin(nodes[1:], grid[1:])
        ends[on_grid] = steps + 1
        return nodes[:-1], np.diff(nodes), ends

    def advance(self, n_steps: int, budget: float | None = None) -> int:
        """Integrate up to n_steps steps of dt (at most _MAX_CHUNK, a file's without a budget _MAX_FILE_PLAN),
        recording every log_dt; returns the steps done.

        `budget` [s of wall time]: a controller file's run returns once it is spent, with fewer steps
        done (the live app keeps a slow file answering its buttons); the compiled laws ignore it.
        """
        if self.student is None or budget is None:  # a file's worker answers a long plan in parts
            return self._advance_chunk(min(int(n_steps), _MAX_CHUNK if self.student is None else _MAX_FILE_PLAN))
        n_steps = min(int(n_steps), _MAX_CHUNK)
        end = time.perf_counter() + budget
        done = 0
        while done < n_steps and self.stop is None:  # a file's worker, with a budget: in smaller requests
            left = end - time.perf_counter()
            if left <= 0:
                break
            did = self._advance_chunk(min(FILE_CHUNK, n_steps - done), left)
            if did == 0:
                break
            done += did
        return done

    def _advance_chunk(self, n_steps: int, budget: float | None = None) -> int:
        """advance() in one call of the compiled loop or one request to the file's worker."""
        n_steps = int(n_steps) if self.stop is None else 0
        if n_steps <= 0:
            return 0
        k0 = self.step_count
        starts, hs, ends = self._plan(k0, n_steps)
        refs, forces, sensors = self._inputs(starts, hs)
        log_after = (ends > 0) & (ends % self.log_every == 0)
        error = None
        if self.student is not None and not self._adopted(self.student):
            return 0
        if self.student is not None:
            w, m, status, rows, n_rows, y_rejected, error = self.student.steps(
                self.w, starts, hs, refs, forces, sensors, log_after, ends > 0, budget
            )
            self.w, y = w, self.y.copy()
            y[:11] = w[:11]
        else:
            y, m, status, rows, n_rows, y_rejected = cl.rk4_steps(
                self.y, hs, refs, forces, sensors, log_after, self.law, self.plant, self.limits
            )
        self.y = y
        times = ends[log_after][:n_rows] * self.scenario.dt
        self.recorder.extend(np.column_stack([times, rows[:n_rows]]))  # one copy, not a call a row
        done_ends = ends[:m][ends[:m] > 0]
        self.step_count = int(done_ends[-1]) if done_ends.size else k0
        if status == STATUS_CONTROLLER:
            t_fail = float(starts[m]) if m < len(starts) else self.t
            self.stop = StopReason(CONTROLLER_STATUS_NAME, self.t, f"stopped at t = {t_fail:.3f} s: {error}")
            self._record()
        elif status != cl.STATUS_OK:
            self._stopped(status, float(starts[m]), y_rejected)
        return self.step_count - k0

    def run(self, duration: float | None = None, progress: Callable[[float], None] | None = None) -> Recording:
        """Run to the scenario's duration (or `duration` more seconds) and return the recording."""
        total = round((duration if duration is not None else self.scenario.duration) / self.scenario.dt)
        done = 0
        while done < total and self.stop is None:
            done += self.advance(min(_MAX_CHUNK if self.student is None else _MAX_FILE_PLAN, total - done))
            if progress is not None:
                progress(done / total)
        last = self.recorder.last()
        if self.stop is None and (last is None or last[0] < self.t - 1e-12):
            self._record()  # the final state, when the duration is not a multiple of log_dt
        return self.recording()

    def recording(self) -> Recording:
        """The rows so far with the scenario and the stop status."""
        status, message = (
            ("ok", f"completed {self.t:.3f} s") if self.stop is None else (self.stop.status, self.stop.message)
        )
        scenario = self.scenario.to_dict()
        if self._force_override is not None:  # record what really pushed, not the scenario's default
            scenario["force"] = getattr(self.force, "name", "callable")
        return Recording(
            self.recorder.array(), scenario, status, message, tuple(self.plant.psi.tolist()), self.controller_spec
        )

    # -- outputs -------------------------------------------------------------------------------
    def outputs(self) -> np.ndarray:
        """The recorder row of the current state."""
        t = np.array([self.t])
        refs, forces, sensors = self._inputs(t, np.array([self.scenario.dt]))
        force_now = self.force.sample(t)[0]
        sensor_now = force_now + (sensors[0, 0] - forces[0, 0])
        if self.student is not None and self._adopted(self.student):
            row, error = self.student.outputs(self.t, self.w, refs[0, 0], force_now, sensor_now, self._call_at_record)
            if error is not None and self.stop is None:
                self.stop = StopReason(CONTROLLER_STATUS_NAME, self.t, f"stopped at t = {self.t:.3f} s: {error}")
            return row
        return cl.closed_loop_outputs(self.y, refs[0, 0], force_now, sensor_now, self.law, self.plant)

    def _adopted(self, loop: SupervisedLoop) -> bool:
        """Whether w holds this file's states; a live switch to the file starts them at initial_state
        (the robot goes on from where it is). False, with a stop, if initial_state fails."""
        if self._w_for is not loop.controller:
            self._w_for = loop.controller
            self.w, error = loop.adopt(self.y[:N_PLANT], self.scenario)
            if error is not None:
                self.stop = StopReason(CONTROLLER_STATUS_NAME, self.t, f"stopped at t = {self.t:.3f} s: {error}")
                self._call_at_record = False
                return False
        return True

    def _record(self) -> None:
        last = self.recorder.last()
        if last is None or last[0] < self.t - 1e-12:
            self.recorder.append(self.t, self.outputs())

    def _divergence_cause(self) -> str:
        """The likeliest reason for a blow-up (app.sim.divergence)."""
        return divergence_cause(self.scenario, self.robot, self.y[cl.Q], self.law)

    def _stopped(self, status: int, t_fail: float, y_rejected: np.ndarray) -> None:
        jump = self.jump if self.jump is not None and t_fail - self.jump.t <= JUMP_MEMORY else None
        # y_rejected: the state the failing step reached, which the message is about
        msg = stop_message(
            status, t_fail, y_rejected[cl.Q], self.scenario, self.limits.arm, jump, self._divergence_cause
        )
        name = cl.STATUS_NAMES[status]
        self.stop = StopReason(name, self.t, msg)
        last = self.recorder.last()
        if last is None or last[0] < self.t - 1e-12:
            self._record()


def warm_up(robot: RobotModel | None = None) -> None:
    """Compile (or load from numba's cache) the closed loop's kernels: one short run of each code path used live."""
    sim = Simulation(Scenario(), robot)
    sim.advance(2)
    sim.outputs()
