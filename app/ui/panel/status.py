"""The status line: what the simulation is doing and what to watch out for, as short markdown.

Pure functions of a Snapshot, so they are tested without a browser.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from app.control.controllers import is_controller_file
from app.sim.divergence import NEAR_SINGULAR_SIN
from app.sim.recorder import COLUMN_INDEX
from app.sim.settings import SETTING
from app.sim.student_loop import CONTROLLER_STATUS_NAME
from app.ui.literal import literal
from app.ui.run.snapshot import Snapshot

#: Warn when an arm joint comes this close to its URDF limit [rad].
LIMIT_MARGIN = 0.25


def warnings_for(snapshot: Snapshot, arm_limits: np.ndarray) -> list[str]:
    """Plain-text warnings for the current state (empty when all is well)."""
    row = snapshot.row
    out: list[str] = []
    if not np.isfinite(row[[COLUMN_INDEX["theta_1"], COLUMN_INDEX["theta_2"]]]).all():
        return out  # a diverged row: no pose to warn about (and math.sin(inf) raises)
    theta_2 = float(row[COLUMN_INDEX["theta_2"]])
    if abs(math.sin(theta_2)) < NEAR_SINGULAR_SIN:
        det = float(row[COLUMN_INDEX["det_J_e"]])
        pose = "stretched" if math.cos(theta_2) > 0 else "folded"
        out.append(
            f"near-singular arm ({pose}): det J_e = {det:.2g}, θ₂ = {theta_2:.2f} rad; "
            "J_e is singular at θ₂ = 0 or π, torques grow as it gets close"
        )
    for j, name in enumerate(("θ₁", "θ₂")):
        q = float(row[COLUMN_INDEX[f"theta_{j + 1}"]])
        lo, hi = float(arm_limits[j, 0]), float(arm_limits[j, 1])
        if q < lo + LIMIT_MARGIN or q > hi - LIMIT_MARGIN:
            out.append(f"joint {name} = {q:.2f} rad is near its limit [{lo:.1f}, {hi:.1f}] rad")
    return out


def _ee_error(row: np.ndarray) -> float:
    return float(np.hypot(row[COLUMN_INDEX["e_x_ee"]], row[COLUMN_INDEX["e_y_ee"]]))


def _shown(controller: str) -> str:
    """A controller as the status line names it: a built-in's name, a file's file name."""
    return Path(controller).name if is_controller_file(controller) else controller


def _metres(value: float) -> str:
    return f"{1000 * value:.1f} mm" if value < 0.1 else f"{value:.3f} m"


def _value(v: object) -> str:
    """A setting's value, short: 0.005, 100, (2.0,) -> 2."""
    if isinstance(v, (tuple, list)) and len(v) == 1:
        v = v[0]
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _label(name: str) -> str:
    return SETTING[name].label if name in SETTING else name


def twin_line(snapshot: Snapshot) -> str:
    """The comparison twin against this run: |e_ee| of each (or why the twin stopped)."""
    twin = snapshot.twin
    assert twin is not None
    cell = "".join(f", {literal(_label(k))} = {_value(v)}" for k, v in twin.overrides.items())
    label = f"Twin ({literal(_shown(twin.controller))}{cell}, translucent orange)"
    if twin.stop is not None:
        return f"{label} stopped at t = {twin.stop.t:.2f} s: {literal(twin.stop.message)}"
    frozen = " (frozen with the stopped run)" if snapshot.stop is not None else ""
    return (
        f"{label}{frozen}: |e_ee| = {_metres(_ee_error(twin.row))} · this run "
        f"({literal(_shown(snapshot.scenario.controller))}): {_metres(_ee_error(snapshot.row))}"
    )


def replay_head(snapshot: Snapshot) -> str:
    """The status line's first line(s) during a replay: playing, paused or at the end, and how the file ends."""
    run = snapshot.replay
    assert run is not None
    t_end = float(run.recording.data[-1, 0])
    where = f"t = {snapshot.t:.2f} s of {t_end:.2f} s"
    name = literal(Path(run.name).name)
    if not snapshot.paused:
        head = f"**▶ Replaying** {name} · {where} · {snapshot.rtf:.2f}× real time"
    elif snapshot.t >= t_end - 1e-9:
        head = f"**‖ End of the recording** {name} · {where} · Play replays it from the start"
    else:
        head = f"**‖ Replay paused** {name} · {where} · Play (space) plays the file"
    status = run.recording.status
    if status not in ("ok", "unknown"):
        head += f"  \n⚠️ the recorded run stopped ({literal(status)}): {literal(run.recording.message)}"
    return head


def status_markdown(
    snapshot: Snapshot, arm_limits: np.ndarray, notice: str | None = None, notice_icon: str = "⚠️"
) -> str:
    """The status line: state, time, speed, then warnings (one per line)."""
    if snapshot.replay is not None:
        head = replay_head(snapshot)
    elif snapshot.stop is not None and snapshot.stop.status == CONTROLLER_STATUS_NAME:
        head = (
            f"**‖ Paused**, your controller {literal(snapshot.stop.message)}  \n"
            "**Fix the file and save it**: mm-lab reloads it and restarts at t = 0."
        )
    elif snapshot.stop is not None:
        head = f"**■ Stopped** at t = {snapshot.stop.t:.2f} s: {literal(snapshot.stop.message)}. **Press Reset.**"
    elif snapshot.paused:
        head = f"**‖ Paused** · t = {snapshot.t:.2f} s"
    elif snapshot.stall is not None:
        head = f"**⏳ Not advancing** · t = {snapshot.t:.2f} s · {literal(snapshot.stall)}"
    else:
        head = f"**▶ Running** · t = {snapshot.t:.2f} s · {snapshot.rtf:.2f}× real time"
    lines = [head]
    if snapshot.twin is not None:
        lines.append(twin_line(snapshot))
    lines += [f"⚠️ {w}" for w in warnings_for(snapshot, arm_limits)]
    if snapshot.error:
        lines.append(f"⚠️ {literal(snapshot.error)}")
    if notice:
        lines.append(f"{notice_icon} {literal(_after_stop(notice, snapshot))}")
    return "  \n".join(lines)


def _after_stop(notice: str, snapshot: Snapshot) -> str:
    """A notice that the run restarted, told that it has stopped again since (not "restarted" beside "stopped")."""
    stop = snapshot.stop
    if stop is None or not notice.endswith("restarted at t = 0") or snapshot.replay is not None:
        return notice
    return f"{notice}, and it stopped again at t = {stop.t:.3f} s (above)"
