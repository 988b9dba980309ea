"""A student's controller file: load it, re-load it, call it and check what it returns.

The contract (README, "Write your own controller"; types in `app.student`): a Python file with
`control(obs)` (required), and optionally `name` (str), `n_states` (int >= 0) and
`initial_state(scenario)`. Errors name the file and the line, in one line, never a traceback:
`ControllerFileError` when the file cannot be loaded (the CLI exits 2), `ControllerError` when a
call raises or returns something wrong (the run stops with status `controller_error`).

Security: a file is executed only when the command line names it (`trust`); `trusted` refuses
any other path, so a path arriving in a CSV, a JSON or a websocket message is never run.
"""

from __future__ import annotations

import ast
import inspect
import itertools
import math
import sys
import threading
import traceback
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec, ForceSource
from app.errors import ConfigError, MMLabError

_module_ids = itertools.count()


class ControllerFileError(MMLabError):
    """The controller file cannot be loaded: syntax error, no control(obs), bad n_states, ..."""


class ControllerError(MMLabError):
    """A call of the controller raised, or returned a wrong shape or a non-finite value."""


@dataclass(frozen=True)
class Command:
    """A checked return of control(obs): arrays of the right shapes, all finite."""

    tau: np.ndarray  #: (4,)
    state_dot: np.ndarray  #: (n_states,)
    F_hat: np.ndarray | None  #: (2,) or None when not returned
    psi_hat: np.ndarray | None  #: (8,) or None when not returned


@dataclass(frozen=True)
class LoadedController:
    """One successful load of a controller file."""

    path: Path
    name: str
    n_states: int
    control: Callable[[Any], Any]
    initial_state_fn: Callable[[Any], Any] | None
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

    def initial_state(self, scenario: Any) -> np.ndarray:
        """initial_state(scenario) checked, or zeros(n_states)."""
        if self.initial_state_fn is None:
            return np.zeros(self.n_states)
        value = self.call(self.initial_state_fn, scenario, "initial_state(scenario)")
        return self._array(value, (self.n_states,), "a state", self.initial_state_fn)

    def call(self, fn: Callable[[Any], Any], arg: Any, what: str) -> Any:
        """fn(arg); an exception becomes a one-line ControllerError naming the file and line."""
        try:
            return fn(arg)
        except (Exception, SystemExit) as exc:  # sys.exit() in a controller must not end the sim thread
            raise ControllerError(f"{where(exc, self.path, fn)}: {what} raised {describe(exc)}") from None

    def command(self, obs: Any) -> Command:
        """control(obs), checked against the contract."""
        out = self.call(self.control, obs, "control(obs)")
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
        exec(code, module.__dict__)
    except (Exception, SystemExit) as exc:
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


class ControllerFile:
    """A controller file that can be re-loaded (the live app reloads it on save); thread-safe.

    `current` is the last good load, or None while the file does not load; `error` says why;
    `version` counts the load attempts, so a simulation can tell that the file changed.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.current: LoadedController | None = None
        self.error: ControllerFileError | None = None
        self.mtime: float | None = None
        self.version = 0  #: +1 at every load attempt
        self._signature: tuple[int, int] | None = None  #: (mtime_ns, size) when last loaded
        self._lock = threading.Lock()
        self._name = self.path.stem
        self.reload()

    @property
    def name(self) -> str:
        """The controller's `name`: of the current load, else of the last good one, else the file's stem."""
        return self._name

    def _stat(self) -> tuple[int, int] | None:
        try:
            st = self.path.stat()
        except OSError:
            return None
        return st.st_mtime_ns, st.st_size

    def changed(self) -> bool:
        """Whether the file's modification time (or size) differs from the last load attempt."""
        return self._stat() != self._signature

    def refresh(self) -> bool:
        """Reload the file if it changed since the last attempt; returns whether it did."""
        with self._lock:
            if self._stat() == self._signature:
                return False
        self.reload()
        return True

    def reload(self) -> ControllerFileError | None:
        """Load the file again; returns the error (also kept in `error`), None when it loaded."""
        with self._lock:
            self._signature = self._stat()
            self.mtime = None if self._signature is None else self._signature[0] / 1e9
            previous = self.current
            try:
                self.current, self.error = load(self.path), None
                self._name = self.current.name
            except ControllerFileError as exc:
                self.current, self.error = None, exc
            if previous is not None and previous is not self.current:
                sys.modules.pop(previous.control.__module__, None)  # its functions keep their globals
            self.version += 1
            return self.error

    def loaded(self) -> LoadedController:
        """The current load, or the load error."""
        with self._lock:
            current, error = self.current, self.error
        if current is None:
            raise error or ControllerFileError(f"{self.path}: not loaded")
        return current


_TRUSTED: dict[Path, ControllerFile] = {}


def trust(path: str | Path) -> ControllerFile:
    """Load a file the user named on the command line and allow simulations to run it."""
    key = Path(path).resolve()
    if key not in _TRUSTED:
        _TRUSTED[key] = ControllerFile(path)
    else:
        _TRUSTED[key].refresh()
    return _TRUSTED[key]


def trusted(path: str | Path) -> ControllerFile:
    """The file `trust` loaded, or a ConfigError: paths from anywhere else are never executed."""
    found = _TRUSTED.get(Path(path).resolve())
    if found is None:
        raise ConfigError(
            f"controller file {path} was not named on the command line: mm-lab runs a controller file only "
            f"when you name it with --controller {path}"
        )
    return found
