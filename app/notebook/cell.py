"""A controller defined in a notebook cell, written out as the controller file it is.

The cell that defines `control(obs)` (with `n_states`, `name`, `initial_state`: the file contract,
docs/controller.md) is the text of a controller file. `CellController` writes that text to a file
of its own and mm-lab runs the file as it runs any other: supervised, in a worker process that
executes the cell's top level and calls `control` there (`app.sim.supervisor`), so a controller
that loops, raises or exits stops its own run and never the kernel. The function object itself is
not sent anywhere (a function cannot be sent to a worker by path): its cell's text is.

What that asks of the cell, as of a file: everything `control` uses is defined or imported in that
cell (a name from another cell is refused at once, with the names); bare expressions (a call of
`lab.show()`, a value to display) are left out of the file, line numbers kept; a cell that uses a
`Lab` is refused (the worker would build one). Running the cell again defines a new `control`:
`update()` (called after every cell by `app.notebook.lab`) writes the new text, which the live
app re-loads as it does a saved file.
"""

from __future__ import annotations

import ast
import builtins
import linecache
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from app.atomic import write_text
from app.errors import MMLabError


class CellError(MMLabError):
    """The cell that defines the controller cannot be run as a controller file; the message says why."""


def cell_lines(fn: Callable[..., Any]) -> list[str]:
    """The whole text of the cell (or file) that defined `fn`, as IPython keeps it in linecache."""
    code = getattr(fn, "__code__", None)
    if code is None:
        raise CellError(f"{fn!r} is not a function defined with def: define control(obs) in a cell")
    lines = linecache.getlines(code.co_filename)
    if not lines:
        raise CellError(f"the text of {fn.__name__} cannot be found: define it in a notebook cell or a .py file")
    return lines


def is_file_function(fn: Callable[..., Any]) -> Path | None:
    """The .py file that defined `fn` when it is a real file (not a notebook cell), else None."""
    name = fn.__code__.co_filename
    path = Path(name)
    if name.endswith(".py") and path.is_file() and not any(p.startswith("ipykernel_") for p in path.parts):
        return path
    return None


def _bound_names(tree: ast.AST) -> set[str]:
    """Every name the text binds anywhere (assignments, defs, arguments, imports): a generous set."""
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
            bound.add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.alias):
            bound.add((node.asname or node.name).split(".")[0])
        elif isinstance(node, (ast.Global, ast.Nonlocal)):
            bound.update(node.names)
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
    return bound


def _loaded_names(tree: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}


def _is_display(stmt: ast.stmt) -> bool:
    """A top-level bare expression that is not a docstring or constant: a call or a value to display."""
    return isinstance(stmt, ast.Expr) and not isinstance(stmt.value, ast.Constant)


def controller_text(lines: list[str], namespace: Mapping[str, Any], is_lab: Callable[[Any], bool]) -> str:
    """The cell as a controller file: bare expressions blanked (line numbers kept); CellError if it cannot be one."""
    text = "".join(lines)
    try:
        tree = ast.parse(text)
    except SyntaxError as exc:  # IPython's magics (%...) are not Python
        raise CellError(
            f"the controller's cell is not plain Python (line {exc.lineno}): keep magics out of it"
        ) from None
    kept = [s for s in tree.body if not _is_display(s)]
    kept_lines = {n for s in kept for n in range(s.lineno, (s.end_lineno or s.lineno) + 1)}
    out = list(lines)
    for stmt in tree.body:
        if _is_display(stmt):
            for n in range(stmt.lineno, (stmt.end_lineno or stmt.lineno) + 1):
                if n not in kept_lines:
                    out[n - 1] = "\n"
    module = ast.Module(body=kept, type_ignores=[])
    used, bound = _loaded_names(module), _bound_names(module)
    labs = sorted(n for n in used if is_lab(namespace.get(n)))
    if labs or "Lab" in used:
        raise CellError(
            f"the controller's cell uses {', '.join(labs or ['Lab'])}: a controller's cell holds the controller "
            "only (it runs on its own, as a file, in a supervised process); make and use the Lab in another cell"
        )
    elsewhere = sorted(n for n in used - bound if n in namespace and not hasattr(builtins, n))
    if elsewhere:
        raise CellError(
            f"control's cell uses {', '.join(elsewhere)} from other cells: a controller runs from its own cell, "
            "as a file does (in a supervised process that sees that cell only); define or import "
            f"{'them' if len(elsewhere) > 1 else 'it'} in the controller's cell"
        )
    return "".join(out)


class CellController:
    """The controller file written from the cell that defines `control` (re-written when the cell runs again)."""

    def __init__(self, fn: Callable[..., Any], folder: Path, is_lab: Callable[[Any], bool]) -> None:
        self.name = fn.__name__
        self.namespace: Mapping[str, Any] = fn.__globals__
        self.path = folder / f"cell_{self.name}.py"
        self._is_lab = is_lab
        self.fn = fn
        self.text = ""
        self._write(fn)

    def _write(self, fn: Callable[..., Any]) -> None:
        text = controller_text(cell_lines(fn), fn.__globals__, self._is_lab)
        write_text(self.path, text)  # the cell's own lines, no header: an error's line number is the cell's
        self.fn, self.text = fn, text

    def update(self) -> bool:
        """Write the cell again if `control` was defined anew (its cell ran again); whether it was."""
        fn = self.namespace.get(self.name)
        if fn is self.fn or not callable(fn) or getattr(fn, "__code__", None) is None:
            return False
        self._write(fn)
        return True
