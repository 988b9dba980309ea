"""One self-contained HTML page of a run: viser's 3D player plus a side panel of charts and facts.

The side panel (page.css, page.js) is injected into viser's player page: its data travels as one
JSON script element, the script builds the panel with textContent only (never HTML from data).
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import PurePath
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec, ForceSource
from app.figures import default_title, force_description
from app.model.parameters import psi_from_model
from app.model.robot import RobotModel
from app.sim.claims import recorded_spec, summarize
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.ui.publish.charts import chart_payload
from app.ui.publish.replay import replay_html

HINT = (
    "Play/pause, the scrub bar and the speed menu are under the 3D view (space: play/pause). "
    "Click a chart to jump there (it pauses); while paused , and . step one row. Drag to orbit, scroll to zoom."
)
#: The live app's downloads say this in their status line (app.ui.panel.export).
LIVE_MARK = "from mm-lab serve"


def _asset(name: str) -> str:
    return resources.files("app.ui.publish").joinpath(name).read_text(encoding="utf-8")


def _gain(values: tuple[float, ...]) -> str:
    return ", ".join(f"{v:g}" for v in values) if len(values) > 1 else f"{values[0]:g}"


def controller_row(spec: ControllerSpec) -> str:
    """The controller as the page names it; a file by its recorded `name` and file name (it is never loaded)."""
    if spec.from_file:
        return f"{spec.title}: the controller file {PurePath(spec.name).name} (as recorded; not loaded)"
    return f"{spec.name}: {spec.title}"


def scenario_rows(sc: Scenario, spec: ControllerSpec) -> list[tuple[str, str]]:
    """The scenario as (label, value) lines, in the app's words."""
    rows = [
        ("controller", controller_row(spec)),
        ("trajectory", sc.trajectory),
        ("force", force_description(sc.to_dict())),
        ("gains", f"Λ = {_gain(sc.lam)}, K = {_gain(sc.K)}, K_f = {_gain(sc.Kf)}, K_u = {_gain(sc.Ku)}"),
        ("plant", f"payload {sc.payload:g} kg, masses and inertias × {sc.param_scale:g}"),
    ]
    if spec.force_source == ForceSource.SENSOR:
        rows.append(("force sensor", f"noise σ = {sc.sensor_noise:g} N, bias {list(sc.sensor_bias)} N"))
    if math.isfinite(sc.torque_limit):
        rows.append(("torque limit", f"{sc.torque_limit:g} N m"))
    rows.append(("integration", f"RK4, dt = {sc.dt * 1e3:g} ms, rows every {sc.log_dt * 1e3:g} ms"))
    return rows


def status_text(rec: Recording, cut: str | None = None) -> str:
    """The run's status line: how it ended and which times its rows cover (and why the last were dropped)."""
    t = rec.data[:, 0]
    span = f"rows t = {t[0]:.2f} to {t[-1]:.2f} s" + (f"; {cut}" if cut else "")
    message = f": {rec.message}" if rec.message else ""
    if rec.status == "ok" and LIVE_MARK in rec.message:  # the live app's Download page: still running
        return f"● Live run, running when downloaded{message} · {span}"
    if rec.status == "ok":
        return f"✓ Run completed{message} · {span}"
    return f"✗ Run stopped early ({rec.status}){message} · {span}"


def summary_rows(rec: Recording) -> list[tuple[str, str]]:
    """Final and RMS errors of the run (app.sim.runner.summarize)."""
    s = summarize(rec)
    fx, fy = s["final_f_hat"]
    return [
        ("end-effector ‖e_ee‖", f"final {s['final_e_ee']:.3g} m, RMS {s['rms_e_ee']:.3g} m, max {s['max_e_ee']:.3g} m"),
        ("platform ‖e_p‖", f"final {s['final_e_p']:.3g} m, RMS {s['rms_e_p']:.3g} m"),
        ("force used F̂", f"[{fx:.3g}, {fy:.3g}] N, final ‖F − F̂‖ {s['final_force_error']:.3g} N"),
        ("largest |τ|", ", ".join(f"{v:.3g}" for v in s["max_abs_tau"]) + " N m"),
    ]


def page_data(
    rec: Recording, sc: Scenario, psi_true: np.ndarray, file_name: str, cut: str | None = None
) -> dict[str, Any]:
    """Everything page.js shows, JSON-ready."""
    spec = recorded_spec(rec)
    return {
        "title": default_title(rec),
        "status": status_text(rec, cut),
        "hint": HINT,
        "scenario": scenario_rows(sc, spec),
        "summary": summary_rows(rec),
        "reproduce": f"mm-lab run --from {file_name} --out again.csv",
        "scenario_json": json.dumps(rec.scenario, indent=1, sort_keys=True),
        **chart_payload(rec.data, spec, psi_true),
    }


def _script_json(data: dict[str, Any]) -> str:
    """JSON safe inside a <script> element (no '<' can close it)."""
    return json.dumps(data, ensure_ascii=False, separators=(",", ":")).replace("<", "\\u003c")


def publish_html(rec: Recording, robot: RobotModel, file_name: str = "run.csv", cut: str | None = None) -> bytes:
    """The run as one self-contained HTML page: 3D replay, charts with a time cursor, scenario, status.

    A controller file's run is shown from its rows and recorded name: the file is never loaded. `cut` is
    `SavedRun.cut` (why the file's last rows, not finite, are not drawn).
    """
    sc = Scenario.from_dict(rec.scenario)
    # the plant's Psi the recording carries; older files: the drawn robot's, as Simulation builds it
    psi_true = (
        np.asarray(rec.psi_true, dtype=float)
        if rec.psi_true is not None
        else psi_from_model(robot.model) * sc.param_scale
    )
    page = replay_html(rec, sc, robot)
    data = page_data(rec, sc, psi_true, PurePath(file_name).name, cut)
    head = f"<style>{_asset('page.css')}</style>"
    body = (
        '<aside id="mmlab-side"></aside>'
        f'<script type="application/json" id="mmlab-data">{_script_json(data)}</script>'
        f"<script>{_asset('page.js')}</script>"
    )
    head_end = page.index("</head>")
    page = page[:head_end] + head + page[head_end:]
    body_end = page.rindex("</body>")
    page = page[:body_end] + body + page[body_end:]
    return page.encode("utf-8")
