"""A student's controller file: load it, re-load it, call it and check what it returns.

The contract (docs/controller.md, "Write your own controller"; types in `app.student`): a Python file with
`control(obs)` (required), and optionally `name` (str), `n_states` (int >= 0) and
`initial_state(scenario)`. Errors name the file and the line, in one line, never a traceback:
`ControllerFileError` when the file cannot be loaded (the CLI exits 2), `ControllerError` when a
call raises or returns something wrong (the run stops with status `controller_error`).

Security: a file is executed only when the command line names it (`app.sim.controller_files.
trust`), and only in a supervised worker process (`app.sim.supervisor`): this module's `load` and
`LoadedController` run there, never in the server. The server knows a file by its `ControllerInfo`.
"""

from __future__ import annotations

import ast
import inspect
import itertools
import math
import sys
import time
import traceback
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from app.control.controllers import ControllerSpec, ForceSource
from app.errors import MMLabError

_module_ids = itertools.count()


class ControllerFileError(MMLabError):
    """The controller file cannot be loaded: syntax error, no control(obs), bad n_states, ..."""


class ControllerError(MMLabError):
    """A call of the controller raised, or returned a wrong shape or a non-finite value."""

    def __init__(self, message: str, kind: str = "") -> None:
        super().__init__(message)
        self.kind = kind  #: the exception's class name when the file raised, else ""


#: What a call of the file is doing, written where the supervisor reads it (`app.sim.supervisor`):
#: [monotonic time the call started (0: none), which call (CALL_*)]. None outside a worker. (The
#: loop's stages leave the last call's start there through the compiled stage that follows it, a
#: few microseconds, and clear it after their chunk: one write a call.)
CALL_CLOCK: Any = None
#: The memory limit of the worker [MB], named when the file runs out of it (0: none known).
MEMORY_MB = 0.0
CALL_NONE, CALL_CONTROL, CALL_INITIAL_STATE, CALL_LOAD = 0.0, 1.0, 2.0, 3.0
CALL_NAMES = {
    CALL_CONTROL: "control(obs)",
    CALL_INITIAL_STATE: "initial_state(scenario)",
    CALL_LOAD: "loading the file",
}


def set_call_clock(clock: Any, memory_mb: float = 0.0) -> None:
    """Where calls of the file stamp their start (a worker's shared array; None: nowhere), and its memory limit."""
    global CALL_CLOCK, MEMORY_MB
    CALL_CLOCK, MEMORY_MB = clock, memory_mb


class _Stamped:
    """A context that stamps one call of the file's code on CALL_CLOCK (cheap: two float writes)."""

    __slots__ = ("kind",)

    def __init__(self, kind: float) -> None:
        self.kind = kind

    def __enter__(self) -> None:
        clock = CALL_CLOCK
        if clock is not None:
            clock[1] = self.kind
            clock[0] = time.monotonic()

    def __exit__(self, *exc: object) -> None:
        clock = CALL_CLOCK
        if clock is not None:
            clock[0] = 0.0


_STAMP = {kind: _Stamped(kind) for kind in (CALL_CONTROL, CALL_INITIAL_STATE, CALL_LOAD)}


@dataclass(frozen=True)
class ControllerInfo:
    """What the server knows of one load of a controller file (picklable: the load itself is in a worker)."""

    path: Path
    name: str
    n_states: int
    has_initial_state: bool
    mtime: float

    def spec(self, returns_force: bool, returns_psi: bool) -> ControllerSpec:
        """The ControllerSpec the simulator and the claims read (what the file's returns show)."""
        return ControllerSpec(
            name=str(self.path),
            force_source=ForceSource.ESTIMATE if returns_force else ForceSource.NONE,
            adapts_parameters=returns_psi,
            title=self.name,
            equations=f"your file {self.path.name}",
            from_file=True,
        )


@dataclass(frozen=True)
class Command:
    """A checked return of control(obs): arrays of the right shapes, all finite."""

    tau: np.ndarray  #: (4,)
    state_dot: np.ndarray  #: (n_states,)
    F_hat: np.ndarray | None  #: (2,) or None when not returned
    psi_hat: np.ndarray | None  #: (8,) or None when not returned


#: control(obs)'s return as arrays of the contract's shapes: tau, state_dot, F_hat, psi_hat (None: not returned).
Returned = tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]
_NO_STATES = np.zeros(0)
_F64 = np.dtype(np.float64)
_TAU_SHAPE, _F_HAT_SHAPE, _PSI_SHAPE = (4,), (2,), (8,)


def _plain(value: Any, shape: tuple[int, ...]) -> TypeGuard[np.ndarray]:
    """Whether value is a float64 ndarray of this shape (the returns that need no conversion)."""
    return type(value) is np.ndarray and value.dtype is _F64 and value.shape == shape


@dataclass(frozen=True)
class LoadedController:
    """One successful load of a controller file."""

    path: Path
    name: str
    n_states: int
    control: Callable[[Any], Any]
    initial_state_fn: Callable[[Any], Any] | None
    mtime: float

    def info(self) -> ControllerInfo:
        """This load as the server knows it."""
        return ControllerInfo(self.path, self.name, self.n_states, self.initial_state_fn is not None, self.mtime)

    def spec(self, returns_force: bool, returns_psi: bool) -> ControllerSpec:
        """The ControllerSpec the simulator and the claims read (what the file's returns show)."""
        return self.info().spec(returns_force, returns_psi)

    def initial_state(self, scenario: Any) -> np.ndarray:
        """initial_state(scenario) checked, or zeros(n_states)."""
        if self.initial_state_fn is None:
            return np.zeros(self.n_states)
        value = self.call(self.initial_state_fn, scenario, "initial_state(scenario)", CALL_INITIAL_STATE)
        return self._array(value, (self.n_states,), "a state", self.initial_state_fn)

    def call(self, fn: Callable[[Any], Any], arg: Any, what: str, kind: float = CALL_CONTROL) -> Any:
        """fn(arg); any exception (KeyboardInterrupt and SystemExit too) becomes a one-line
        ControllerError naming the file and line."""
        clock = CALL_CLOCK  # stamped inline, not with _STAMP: this runs in every RK4 stage
        if clock is not None:
            clock[1] = kind
            clock[0] = time.monotonic()
        try:
            value = fn(arg)
        except BaseException as exc:  # whatever the file raises ends its run, never the process
            if clock is not None:
                clock[0] = 0.0
            raise self.failure(exc, fn, what) from None
        if clock is not None:
            clock[0] = 0.0
        return value

    def failure(self, exc: BaseException, fn: Callable[[Any], Any], what: str) -> ControllerError:
        """The one-line ControllerError for an exception that fn (what: 'control(obs)', ...) raised."""
        if isinstance(exc, MemoryError) and MEMORY_MB:
            text = f"used more than {MEMORY_MB:g} MB of memory (the limit; MemoryError)"
        else:
            text = f"raised {describe(exc)}"
        return ControllerError(f"{where(exc, self.path, fn)}: {what} {text}", type(exc).__name__)

    def command(self, obs: Any) -> Command:
        """control(obs), checked against the contract."""
        return self.checked(self.call(self.control, obs, "control(obs)"))

    def returned(self, out: Any) -> Returned:
        """What control(obs) returned as the contract's float64 arrays (tau, state_dot, F_hat, psi_hat),
        as `checked` would give them except that a non-finite value is not looked for: the caller
        looks (in compiled code) and calls `checked` to raise the error that names it."""
        if type(out) is dict:
            get = out.get
            tau, state_dot, F_hat, psi_hat = get("tau"), get("state_dot"), get("F_hat"), get("psi_hat")
            if state_dot is None and self.n_states == 0:
                state_dot = _NO_STATES
            if (
                _plain(tau, _TAU_SHAPE) and _plain(state_dot, (self.n_states,))
                and (F_hat is None or _plain(F_hat, _F_HAT_SHAPE)) and (psi_hat is None or _plain(psi_hat, _PSI_SHAPE))
            ):  # fmt: skip
                return tau, state_dot, F_hat, psi_hat
        cmd = self.checked(out)  # anything else: the full check (it converts lists, reshapes a column, ...)
        return cmd.tau, cmd.state_dot, cmd.F_hat, cmd.psi_hat

    def checked(self, out: Any) -> Command:
        """What control(obs) returned, checked against the contract (ControllerError if it breaks it)."""
        if out is None:
            raise ControllerError(self._at_control("control(obs) returned None (a missing `return`?)"))
        get = out.get if isinstance(out, dict) else (lambda key: getattr(out, key, None))
        tau = get("tau")
        if tau is None:
            raise ControllerError(self._at_control("control(obs) returned no 'tau' (4 joint torques)"))
        state_dot = get("state_dot")
        if state_dot is None:
            if self.n_states > 0:
                raise ControllerError(
                    self._at_control(f"control(obs) returned no 'state_dot' ({self.n_states} values, n_states)")
                )
            state_dot = np.zeros(0)
        F_hat, psi_hat = get("F_hat"), get("psi_hat")
        return Command(
            self._array(tau, (4,), "tau", self.control),
            self._array(state_dot, (self.n_states,), "state_dot", self.control),
            None if F_hat is None else self._array(F_hat, (2,), "F_hat", self.control),
            None if psi_hat is None else self._array(psi_hat, (8,), "psi_hat", self.control),
        )

    def _at_control(self, message: str) -> str:
        return f"{self.path}:{self.control.__code__.co_firstlineno}: {message}"

    def _array(self, value: Any, shape: tuple[int, ...], what: str, fn: Callable[[Any], Any]) -> np.ndarray:
        """value as a float array of `shape`, all finite; ControllerError naming what is wrong."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ControllerError(f"{self._line(fn)} {what} that is not numbers ({type(value).__name__})") from None
        if arr.shape != shape:
            if arr.size == shape[0] and shape:
                arr = arr.reshape(shape)  # a (4, 1) column or a (1, 4) row: accept it
            else:
                raise ControllerError(f"{self._line(fn)} {what} of shape {arr.shape}, expected {shape}")
        # One dot product catches inf and nan (it overflows only past 1e154: then look closer).
        if not math.isfinite(arr.dot(arr)) and not np.isfinite(arr).all():
            raise ControllerError(f"{self._line(fn)} a non-finite {what}: {np.array2string(arr, precision=4)}")
        return arr

    def _line(self, fn: Callable[[Any], Any]) -> str:
        """'FILE:LINE: control(obs) returned' for the function that produced a value."""
        call = "control(obs)" if fn is self.control else "initial_state(scenario)"
        return f"{self.path}:{fn.__code__.co_firstlineno}: {call} returned"


def describe(exc: BaseException) -> str:
    """'ZeroDivisionError: float division by zero'."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def where(exc: BaseException, path: Path, fn: Callable[..., Any] | None = None) -> str:
    """'FILE:LINE' of the deepest traceback frame inside the controller file."""
    target = str(path)
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if frame.filename == target:
            line = frame.lineno
    if line is None and fn is not None:
        line = fn.__code__.co_firstlineno
    return f"{path}:{line}" if line is not None else str(path)


def _assignment_line(tree: ast.Module, name: str) -> int:
    """The line of the file's top-level `name = ...` (1 if none)."""
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and any(
            isinstance(t, ast.Name) and t.id == name for t in targets
        ):
            return node.lineno
    return 1


def _one_argument(fn: Any) -> bool:
    try:
        inspect.signature(fn).bind(None)
    except TypeError:
        return False
    except ValueError:  # a builtin without a signature: let the call tell
        return True
    return True


def load(path: str | Path) -> LoadedController:
    """Execute a controller file and check its module-level names; ControllerFileError otherwise."""
    path = Path(path)
    if path.suffix != ".py":
        raise ControllerFileError(f"{path}: a controller file must be a .py file")
    try:
        source = path.read_text()
        mtime = path.stat().st_mtime
    except (OSError, UnicodeDecodeError) as exc:
        raise ControllerFileError(f"{path}: cannot read the controller file: {getattr(exc, 'strerror', exc)}") from None
    try:
        code = compile(source, str(path), "exec")
        tree = ast.parse(source)
    except SyntaxError as exc:
        raise ControllerFileError(f"{path}:{exc.lineno}: syntax error: {exc.msg}") from None
    module = types.ModuleType(f"mmlab_controller_{next(_module_ids)}_{path.stem}")
    module.__file__ = str(path)
    sys.modules[module.__name__] = module  # dataclasses and pickling look modules up by name
    try:
        with _STAMP[CALL_LOAD]:
            exec(code, module.__dict__)
    except BaseException as exc:
        sys.modules.pop(module.__name__, None)
        raise ControllerFileError(f"{where(exc, path)}: loading the file raised {describe(exc)}") from None
    return _checked(module, path, tree, mtime)


def _checked(module: types.ModuleType, path: Path, tree: ast.Module, mtime: float) -> LoadedController:
    ns = module.__dict__
    control = ns.get("control")
    if not callable(control) or not hasattr(control, "__code__"):
        raise ControllerFileError(f"{path}: defines no function control(obs) (the one required name)")
    if not _one_argument(control):
        line = control.__code__.co_firstlineno
        raise ControllerFileError(f"{path}:{line}: control must take one argument, obs")
    n_states = ns.get("n_states", 0)
    if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or not 0 <= n_states <= 1000:
        line = _assignment_line(tree, "n_states")
        raise ControllerFileError(f"{path}:{line}: n_states must be a whole number 0-1000, got {n_states!r}")
    name = ns.get("name", path.stem)
    if not isinstance(name, str) or not name.strip() or len(name) > 80:
        line = _assignment_line(tree, "name")
        raise ControllerFileError(f"{path}:{line}: name must be a non-empty string of at most 80 characters")
    init = ns.get("initial_state")
    if init is not None and (not callable(init) or not hasattr(init, "__code__") or not _one_argument(init)):
        raise ControllerFileError(
            f"{path}:{_assignment_line(tree, 'initial_state')}: initial_state must be a "
            "function of one argument, scenario"
        )
    return LoadedController(path, name.strip(), int(n_states), control, init, mtime)
