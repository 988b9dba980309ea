"""Repository rules: one-way imports, CI runs README's test command, forces from any callable."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from app.sim.forces import CallableForce
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("model", "control", "sim", "ui", "notebook")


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
