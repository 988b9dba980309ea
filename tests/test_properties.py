"""Properties that must hold for every input, checked with hypothesis (it shrinks a failure to a small case).

The scenario survives its JSON round trip (a downloaded CSV replays its run); piecewise forces
report every jump and are constant between them; the integrator's step plan covers the steps
exactly, with a node at every jump; the drag spring never exceeds F_max and pulls toward the handle.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from app.sim.forces import DragSpring, SquareForce
from app.sim.scenario import CONTROLLER_NAMES, Scenario
from app.sim.simulation import Simulation

positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)
force = st.floats(min_value=-200.0, max_value=200.0, allow_nan=False)
period = st.floats(min_value=0.05, max_value=30.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    controller=st.sampled_from(CONTROLLER_NAMES),
    trajectory=st.sampled_from(["paper", "circle", "exciting", "hold"]),
    lam=st.lists(positive, min_size=4, max_size=4),
    Kf=st.one_of(st.tuples(positive), st.tuples(positive, positive)),
    fx=force,
    fy=force,
    bias=st.tuples(force, force),
    torque_limit=st.one_of(st.just(float("inf")), positive),
)
def test_scenario_survives_its_json_round_trip(
    controller: str,
    trajectory: str,
    lam: list[float],
    Kf: tuple[float, ...],
    fx: float,
    fy: float,
    bias: tuple[float, float],
    torque_limit: float,
) -> None:
    sc = Scenario(
        controller=controller,
        trajectory=trajectory,
        lam=tuple(lam),
        Kf=Kf,
        force_x=fx,
        force_y=fy,
        sensor_bias=bias,
        torque_limit=torque_limit,
    )
    assert Scenario.from_dict(json.loads(sc.to_json())) == sc


@settings(max_examples=200, deadline=None)
@given(P=period, t0=st.floats(min_value=0.0, max_value=100.0), span=st.floats(min_value=1e-3, max_value=20.0))
@example(P=0.05, t0=0.05, span=0.1)  # 0.05 + 0.1 == 3 * 0.025 after rounding: the edge is t1 itself
@example(P=0.05, t0=1e-12, span=1.0)  # 1.0 mod 0.05 = 0.04999…: t mod P jumped an ulp after the edge 40 * 0.025
@example(P=0.05000000000000001, t0=1.0, span=1.0)  # the first edge is one ulp after t0
def test_square_force_reports_every_jump_and_is_constant_between(P: float, t0: float, span: float) -> None:
    f = SquareForce((3.0, -1.0), P)
    t1 = t0 + span
    edges = f.breakpoints(t0, t1)
    assert np.all((edges > t0) & (edges < t1)) and np.all(np.diff(edges) > 0)
    nodes = np.concatenate([[t0], edges, [t1]])
    for a, b in itertools.pairwise(nodes):
        # F is right-continuous: [a, b) is one piece, its edge a included (points that round up to b are not).
        inner = a + (b - a) * np.array([0.0, 1e-6, 0.25, 0.5, 0.75, 1 - 1e-6])
        values = f.sample(inner[inner < b])
        assert np.all(values == values[0]), f"F jumps inside ({a}, {b}) without a breakpoint"


@settings(max_examples=60, deadline=None)
@given(P=st.floats(min_value=0.004, max_value=5.0), k0=st.integers(0, 20_000), n=st.integers(1, 400))
def test_step_plan_covers_the_steps_with_a_node_at_every_jump(P: float, k0: int, n: int) -> None:
    sim = Simulation(Scenario(force="square", force_period=P))
    dt = sim.scenario.dt
    starts, sizes, ends = sim._plan(k0, n)
    assert np.all(sizes > 0)
    assert np.isclose(starts[0], k0 * dt) and np.isclose(starts[-1] + sizes[-1], (k0 + n) * dt)
    assert np.allclose(starts[1:], starts[:-1] + sizes[:-1])  # contiguous
    assert sorted(ends[ends > 0].tolist()) == list(range(k0 + 1, k0 + n + 1))  # every step completes once
    nodes = np.concatenate([starts, [starts[-1] + sizes[-1]]])
    for edge in sim.force.breakpoints(k0 * dt, (k0 + n) * dt):
        assert np.min(np.abs(nodes - edge)) < 1e-9, f"no sub-step boundary at the force edge {edge}"


@settings(max_examples=200, deadline=None)
@given(
    k_s=positive,
    F_max=st.floats(min_value=0.1, max_value=500.0),
    handle=st.tuples(force, force),
    ee=st.tuples(force, force),
)
def test_drag_spring_is_capped_and_pulls_toward_the_handle(
    k_s: float, F_max: float, handle: tuple[float, float], ee: tuple[float, float]
) -> None:
    F = DragSpring(k_s, F_max).force(np.array(handle), np.array(ee))
    pull = np.array(handle) - np.array(ee)
    assert np.hypot(*F) <= F_max * (1 + 1e-12)
    assert F @ pull >= 0.0 and abs(F[0] * pull[1] - F[1] * pull[0]) <= 1e-9 * max(1.0, np.hypot(*F) * np.hypot(*pull))
