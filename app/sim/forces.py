"""External end-effector force profiles F(t) [N] in the world frame."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, ClassVar, Protocol

import numpy as np

from app.errors import ConfigError


class ForceProfile(Protocol):
    """F(t) with its discontinuities, so the integrator never steps across one."""

    @property
    def name(self) -> str:
        """Short name (CLI and GUI)."""
        ...

    def sample(self, t: np.ndarray) -> np.ndarray:
        """F at times t (n,), shape (n, 2)."""
        ...

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Times in the open interval (t0, t1) where F jumps."""
        ...

    def steady_from(self) -> float | None:
        """The time from which F stays constant (Assumption 3 holds after it), or None if it never does."""
        ...

    def describe(self) -> str:
        """What a figure's title and a page call this force ('constant force F = [50, 20] N')."""
        ...


_NO_BREAKS = np.empty(0)


@dataclass(frozen=True)
class NoForce:
    """F = 0."""

    name: ClassVar[str] = "none"

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Zeros."""
        return np.zeros((np.size(t), 2))

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """None."""
        return _NO_BREAKS

    def steady_from(self) -> float | None:
        """From the start."""
        return 0.0

    def describe(self) -> str:
        """'no external force'."""
        return "no external force"


@dataclass(frozen=True)
class ConstantForce:
    """F = F_0 (Assumption 3 holds: the paper's Figs. 3, 4, 7)."""

    name: ClassVar[str] = "constant"
    F0: tuple[float, float] = (50.0, 20.0)

    def sample(self, t: np.ndarray) -> np.ndarray:
        """F_0 at every time."""
        return np.tile(np.asarray(self.F0, dtype=float), (np.size(t), 1))

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """None."""
        return _NO_BREAKS

    def steady_from(self) -> float | None:
        """From the start."""
        return 0.0

    def describe(self) -> str:
        """'constant force F = [50, 20] N'."""
        return f"constant force F = [{self.F0[0]:g}, {self.F0[1]:g}] N"


@dataclass(frozen=True)
class SineForce:
    """F(t) = F_0 sin(2 pi t / P) (the paper does not state its sine; this one is adjustable)."""

    name: ClassVar[str] = "sine"
    F0: tuple[float, float] = (50.0, 20.0)
    period: float = 10.0

    def sample(self, t: np.ndarray) -> np.ndarray:
        """F_0 sin(2 pi t / P)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.sin(2 * np.pi * t / self.period)[:, None] * np.asarray(self.F0, dtype=float)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """None: the sine is smooth."""
        return _NO_BREAKS

    def steady_from(self) -> float | None:
        """Never."""
        return None

    def describe(self) -> str:
        """'sinusoidal force F = [50, 20] sin(2πt/10 s) N'."""
        return f"sinusoidal force F = [{self.F0[0]:g}, {self.F0[1]:g}] sin(2πt/{self.period:g} s) N"


@dataclass(frozen=True)
class SquareForce:
    """F = F_0 on [kP, kP + P/2), -F_0 on [kP + P/2, (k+1)P)."""

    name: ClassVar[str] = "square"
    F0: tuple[float, float] = (50.0, 20.0)
    period: float = 10.0

    def sample(self, t: np.ndarray) -> np.ndarray:
        """+-F_0 by half period."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        half = 0.5 * self.period
        # The piece index k with k * half <= t < (k + 1) * half in floating point, so F jumps exactly at
        # the edges `breakpoints` reports (t mod P would jump up to an ulp away from them).
        k = np.floor(t / half)
        k -= k * half > t
        k += (k + 1) * half <= t
        sign = np.where(np.mod(k, 2) == 0, 1.0, -1.0)
        return sign[:, None] * np.asarray(self.F0, dtype=float)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Multiples of P/2 strictly inside (t0, t1)."""
        half = 0.5 * self.period
        # k * half is rounded, so the candidates are filtered on the products, not on k (3 * 0.05 == t1).
        edges = np.arange(np.floor(t0 / half), np.ceil(t1 / half) + 1) * half
        return edges[(edges > t0) & (edges < t1)]

    def steady_from(self) -> float | None:
        """Never: it flips every half period."""
        return None

    def describe(self) -> str:
        """'square force ±[50, 20] N, period 10 s'."""
        return f"square force ±[{self.F0[0]:g}, {self.F0[1]:g}] N, period {self.period:g} s"


@dataclass(frozen=True)
class DragSpring:
    """The drag handle's virtual spring: F = k_s (p_handle - p_ee), |F| clipped to F_max."""

    k_s: float = 200.0  #: stiffness [N/m]
    F_max: float = 100.0  #: largest force it applies [N]

    def force(self, p_handle: np.ndarray, p_ee: np.ndarray) -> np.ndarray:
        """The spring force on the end-effector [N] (world x, y)."""
        F = self.k_s * (np.asarray(p_handle, dtype=float)[:2] - np.asarray(p_ee, dtype=float)[:2])
        norm = float(np.hypot(F[0], F[1]))
        if norm > self.F_max > 0:
            F *= self.F_max / norm
        return F


class DragForce:
    """The force of the live drag handle, set from outside while the simulation runs; thread-safe.

    The live app sets it from `DragSpring.force` before each chunk of steps; a headless run has no
    one dragging, so it is not offered there.
    """

    name = "drag"

    def __init__(self, F0: tuple[float, float] = (0.0, 0.0)) -> None:
        self._lock = threading.Lock()
        self._value = np.asarray(F0, dtype=float)

    def set(self, F: np.ndarray | tuple[float, float]) -> None:
        """Apply F [N] from now on."""
        value = np.asarray(F, dtype=float).reshape(2)
        if not np.all(np.isfinite(value)):
            raise ConfigError(f"drag force must be finite, got {value.tolist()}")
        with self._lock:
            self._value = value

    def get(self) -> np.ndarray:
        """The force now applied."""
        with self._lock:
            return self._value.copy()

    def sample(self, t: np.ndarray) -> np.ndarray:
        """The current value, held."""
        return np.tile(self.get(), (np.size(t), 1))

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """None within a step (changes take effect at step boundaries)."""
        return _NO_BREAKS

    def steady_from(self) -> float | None:
        """Unknown: someone moves it."""
        return None

    def describe(self) -> str:
        """The drag handle's force."""
        return "force applied live (drag handle)"


@dataclass(frozen=True)
class CallableForce:
    """Any Python callable t -> (F_x, F_y); evaluated at every RK4 stage."""

    fn: Callable[[float], object]
    name: str = "callable"

    def sample(self, t: np.ndarray) -> np.ndarray:
        """fn at each time."""
        out = np.array([np.asarray(self.fn(float(ti)), dtype=float).reshape(2) for ti in np.atleast_1d(t)])
        return out.reshape(-1, 2)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Unknown: treated as continuous."""
        return _NO_BREAKS

    def steady_from(self) -> float | None:
        """Unknown."""
        return None

    def describe(self) -> str:
        """The callable's name."""
        return f"force F(t) = {self.name}(t)"


class SharedForce:
    """Whatever force another simulation is pushed by, looked up at every call (it may be swapped).

    A comparison twin runs on it: the same constant, sine, square or live drag force pushes both.
    """

    def __init__(self, source: Callable[[], ForceProfile]) -> None:
        self._source = source

    @property
    def name(self) -> str:
        """The source's name."""
        return self._source().name

    def sample(self, t: np.ndarray) -> np.ndarray:
        """The source's force at each time."""
        return self._source().sample(t)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """The source's edges."""
        return self._source().breakpoints(t0, t1)

    def steady_from(self) -> float | None:
        """The source's."""
        return self._source().steady_from()

    def describe(self) -> str:
        """The source's."""
        return self._source().describe()


class ForceSettings(Protocol):
    """The scenario fields a profile is built from (a Scenario is one)."""

    @property
    def force_x(self) -> float:
        """F_0 x [N]."""
        ...

    @property
    def force_y(self) -> float:
        """F_0 y [N]."""
        ...

    @property
    def force_period(self) -> float:
        """Period of periodic profiles [s]."""
        ...


#: Every force profile by name, and how to build it from the scenario's settings. A new profile is
#: its class and one entry here (plus a declared Scenario field for each parameter it adds).
FORCE_PROFILES: dict[str, Callable[[ForceSettings], ForceProfile]] = {
    NoForce.name: lambda s: NoForce(),
    ConstantForce.name: lambda s: ConstantForce((s.force_x, s.force_y)),
    SineForce.name: lambda s: SineForce((s.force_x, s.force_y), s.force_period),
    SquareForce.name: lambda s: SquareForce((s.force_x, s.force_y), s.force_period),
    DragForce.name: lambda s: DragForce(),
}
#: Profiles that need someone at the browser (a headless run cannot replay them).
LIVE_ONLY: frozenset[str] = frozenset({DragForce.name})


def force_types(live: bool = True) -> tuple[str, ...]:
    """The profiles the live app (live=True) or a headless run offers."""
    return tuple(k for k in FORCE_PROFILES if live or k not in LIVE_ONLY)


def make_force(settings: ForceSettings, kind: str | None = None) -> ForceProfile:
    """The profile named by `kind` (default: the settings' own `force`); a ConfigError lists the names."""
    name = kind if kind is not None else getattr(settings, "force", "")
    if settings.force_period <= 0:
        raise ConfigError(f"force period must be > 0 s, got {settings.force_period}")
    try:
        build = FORCE_PROFILES[name]
    except KeyError:
        raise ConfigError(f"unknown force {name!r}; choose one of {list(FORCE_PROFILES)}") from None
    return build(settings)


#: Names older recordings gave a profile that has another name now.
_FORMER_NAMES: dict[str, str] = {"external": DragForce.name}


def recorded_force(scenario: Mapping[str, Any]) -> ForceProfile | None:
    """The profile a recorded scenario (a dict) names, or None when this version has no such profile."""
    settings = SimpleNamespace(
        force_x=float(scenario.get("force_x", 0.0)),
        force_y=float(scenario.get("force_y", 0.0)),
        force_period=float(scenario.get("force_period", 10.0)),
    )
    name = str(scenario.get("force", ConstantForce.name))
    try:
        return make_force(settings, _FORMER_NAMES.get(name, name))
    except ConfigError:
        return None
