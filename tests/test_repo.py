"""Repository rules: one-way imports, small modules, no import cycle, CI runs README's tests, any callable force."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

from app.sim.forces import CallableForce
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("model", "control", "sim", "ui", "notebook")
#: The issue's "done when" (#19): no module of app/ over this many lines, no function over that many.
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def test_imports_go_one_way() -> None:
    """model <- control <- sim <- ui <- notebook: nothing imports a layer above it; only ui imports viser."""
    pattern = re.compile(r"^\s*(?:from|import)\s+(app\.(\w+)|viser)\b", re.M)
    for rank, layer in enumerate(LAYERS):
        for path in (ROOT / "app" / layer).rglob("*.py"):
            for full, sub in pattern.findall(path.read_text()):
                if full == "viser":
                    assert layer == "ui", f"{path} imports viser"
                elif sub in LAYERS:
                    assert LAYERS.index(sub) <= rank, f"{path} imports app.{sub}, a layer above {layer}"


def test_modules_and_functions_stay_small() -> None:
    """No module of app/ over MAX_MODULE_LINES lines, no function (or method) over MAX_FUNCTION_LINES."""
    too_long = []
    for path in sorted((ROOT / "app").rglob("*.py")):
        text, name = path.read_text(), path.relative_to(ROOT).as_posix()
        if len(text.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f"{name}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = (node.end_lineno or node.lineno) - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    too_long.append(f"{name}:{node.lineno} {node.name}(): {lines} lines")
    assert not too_long, too_long


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_time_imports(body: list[ast.stmt]) -> list[str]:
    """What a module's body imports when it runs (not inside functions, not under TYPE_CHECKING)."""
    out: list[str] = []
    for node in body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out += _import_time_imports(node.orelse)
        elif isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out += [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
        elif not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for block in ("body", "orelse", "finalbody", "handlers"):
                inner = getattr(node, block, None)
                if isinstance(inner, list):
                    out += _import_time_imports(inner)
    return out


def test_no_import_cycle() -> None:
    """No module of app/ imports itself back, through any chain, when it is imported (the parent
    packages an import runs count too; a function's own imports and TYPE_CHECKING's do not)."""
    paths = {_module_name(p): p for p in (ROOT / "app").rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        deps = {i for i in _import_time_imports(ast.parse(path.read_text()).body) if i in paths and i != name}
        parents = {".".join(d.split(".")[:i]) for d in deps for i in range(2, d.count(".") + 1)}
        graph[name] = deps | {p for p in parents if p in paths and p != name and not name.startswith(p + ".")}
    done: set[str] = set()

    def visit(name: str, chain: list[str]) -> None:
        assert name not in chain, " -> ".join([*chain[chain.index(name) :], name])
        if name in done:
            return
        for dep in sorted(graph[name]):
            visit(dep, [*chain, name])
        done.add(name)

    for name in sorted(graph):
        visit(name, [])


def test_ci_runs_exactly_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    test_cmd = next(b.strip() for b in blocks if "pytest" in b)
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_cmd in ci_lines


def test_callable_force_is_sampled_at_every_stage() -> None:
    calls: list[float] = []

    def push(t: float) -> tuple[float, float]:
        calls.append(t)
        return (10.0 * t, -5.0)

    sim = Simulation(Scenario(controller="estimated", duration=0.05), force=CallableForce(push))
    rec = sim.run()
    assert rec.scenario["force"] == "callable"
    assert len(calls) >= 3 * 50  # three distinct stage times per step
    assert np.allclose(rec.column("f_x")[1:], 10.0 * rec.column("t")[1:], atol=1e-6)
    assert np.allclose(rec.column("f_y"), -5.0)


def test_every_benchmark_prints_its_machine_first() -> None:
    """#20: a figure comes with the CPU, its vector flags, numba's target, the versions and the load."""
    import ast
    import sys

    bench = ROOT / "benchmarks"
    for path in sorted(bench.glob("bench_*.py")):
        main = next(n for n in ast.parse(path.read_text()).body if isinstance(n, ast.FunctionDef) and n.name == "main")
        calls = [n.func.id for n in ast.walk(main) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
        assert "print_machine" in calls, f"{path.name}: main() does not print_machine()"
    sys.path.insert(0, str(bench))
    try:
        from machine import machine_lines
    finally:
        sys.path.remove(str(bench))
    lines = machine_lines()
    assert lines[0].startswith("machine: ") and "numba target " in lines[0] and "cores" in lines[0]
    assert "numba " in lines[1] and "numpy " in lines[1] and "load average" in lines[2]
