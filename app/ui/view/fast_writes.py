"""Scene poses, point arrays and chart data written the way viser's setters write them, minus their per-call checks.

In viser 1.1.1 `node.wxyz = q` casts the value, compares it with `np.allclose` (about 10 µs) and
builds its message through a closure; a props write (`arrows.points = ...`, `uplot.data = ...`)
casts through `_cast_value_recursive`, which compares typing aliases (`hint == NDArray[float16]`,
microseconds each, per array of a tuple). The robot's seven joints are written 20 times a second,
its arrows and charts at their rates, for every lab seat: those checks were half of what drawing a
seat cost (benchmarks/bench_lab.py). The functions here queue the same messages through the same
queues and keep the handle's state as the setter does; the field's type is checked once per
handle class (`_props_hint`), and a handle of another layout is written through its setter.
"""

from __future__ import annotations

import functools
from typing import Any, Tuple, get_type_hints  # noqa: UP035 (Tuple: how viser 1.1.1 declares chart data)

import numpy as np
import numpy.typing as npt
from viser._messages import SetOrientationMessage, SetPositionMessage

_FLOAT32 = npt.NDArray[np.float32]
_FLOAT64_TUPLE = Tuple[npt.NDArray[np.float64], ...]  # noqa: UP006 (how viser 1.1.1 declares it)


def _impl(node: Any, field: str, length: int) -> Any:
    """The node's state when it has the layout viser 1.1.1's pose setters write, else None."""
    impl = getattr(node, "_impl", None)
    current = getattr(impl, field, None)
    api = getattr(impl, "api", None)
    ok = isinstance(current, np.ndarray) and current.shape == (length,) and hasattr(api, "_queue_scene_message")
    return impl if ok else None


def _write_pose(node: Any, field: str, value: tuple[float, ...], message: Any) -> None:
    """`setattr(node, field, value)` for a pose field (wxyz or position), queued without the setter's checks."""
    impl = _impl(node, field, len(value))
    if impl is None:
        setattr(node, field, value)
        return
    if impl.removed:
        raise RuntimeError(f"Cannot assign to {field!r} on a removed {type(node).__name__}.")
    getattr(impl, field)[:] = value
    impl.api._queue_scene_message(message(impl.name, value))


def write_wxyz(node: Any, wxyz: tuple[float, float, float, float]) -> None:
    """`node.wxyz = wxyz` (a unit quaternion of floats, one that changed)."""
    _write_pose(node, "wxyz", wxyz, SetOrientationMessage)


def write_position(node: Any, position: tuple[float, float, float]) -> None:
    """`node.position = position` (floats, a position that changed)."""
    _write_pose(node, "position", position, SetPositionMessage)


@functools.cache
def _declared(props_type: type, field: str, hint: Any) -> bool:
    """Whether a props class declares `field` as `hint` (checked once per class: the comparison is slow)."""
    try:
        return bool(get_type_hints(props_type).get(field) == hint)
    except (TypeError, NameError):
        return False


def _props_of(handle: Any, field: str, hint: Any) -> Any:
    """The handle's props object when its `field` is declared `hint` (what the setter would cast to), else None."""
    impl = getattr(handle, "_impl", None)
    props = getattr(impl, "props", None)
    if props is None or getattr(impl, "removed", True) or not hasattr(handle, "_queue_update"):
        return None
    return props if _declared(type(props), field, hint) else None  # type: ignore[arg-type]


def write_points(node: Any, points: np.ndarray) -> None:
    """`node.points = points` for line segments and arrows (float32 points), without the cast's alias checks."""
    props = _props_of(node, "points", _FLOAT32)
    if props is None:
        node.points = points
        return
    value = np.asarray(points, dtype=np.float32)
    current = props.points
    if isinstance(current, np.ndarray) and current.shape == value.shape:
        if np.array_equal(current, value):
            return
        current[:] = value
    else:
        props.points = value.copy()
    node._queue_update("points", value.copy())  # a private copy: the caller may reuse its buffer
    node._on_prop_assigned("points")


def write_data(plot: Any, data: tuple[np.ndarray, ...]) -> None:
    """`plot.data = data` for a uPlot chart (a tuple of float64 arrays), without the cast's alias checks."""
    props = _props_of(plot, "data", _FLOAT64_TUPLE)
    if props is None:
        plot.data = data
        return
    value = tuple(np.asarray(a).astype(np.float64) for a in data)  # astype copies, as the setter's cast does
    props.data = value
    plot._queue_update("data", value)
    plot._on_prop_assigned("data")
