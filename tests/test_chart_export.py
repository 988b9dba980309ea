"""*Download chart*: a live chart as a 1920x1080 PNG or an SVG, from the rows and series the chart shows.

The figure's lines are read back from the SVG (matplotlib writes each line as one path) and
from the PNG's size; the download goes through the server to a raw websocket client, in open mode
and to a locked presenter viewer.
"""

from __future__ import annotations

import functools
import io
import re
import xml.etree.ElementTree as ET

import numpy as np
import polling
import pytest
from live_app import shared
from viser_wire import Download, WireClient, WireSwarm

from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.panel.chart_export import chart_bytes, chart_figure, chart_file_stem, chart_titles, window
from app.ui.server import AppServer, Rates
from app.ui.view.plots import CHARTS, COMPARE_TITLE, WINDOW, chart_data

TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)
wait_for = functools.partial(polling.wait_for, timeout=30.0)
FORCE = CHARTS[0].title


@pytest.fixture(scope="module")
def run() -> tuple[np.ndarray, np.ndarray]:
    rec = Simulation(Scenario(duration=25.0, force="square", force_period=8.0)).run()
    return rec.data, np.asarray(rec.psi_true, dtype=float)


def test_every_chart_is_drawn_from_the_live_charts_rows_and_series(run: tuple[np.ndarray, np.ndarray]) -> None:
    rows, psi = run
    shown = window(rows)
    assert shown[0, 0] == pytest.approx(rows[-1, 0] - WINDOW) and shown[-1, 0] == rows[-1, 0]
    for chart in CHARTS:
        data = chart_figure(chart.title, rows, psi, None)
        t, *ys = chart_data(chart, shown, psi)
        assert np.array_equal(data.t, t) and all(np.array_equal(a, b) for a, b in zip(data.ys, ys, strict=True))
        assert data.series == chart.series
    with pytest.raises(KeyError):
        chart_figure(COMPARE_TITLE, rows, psi, None)  # no twin, no comparison chart
    assert chart_titles(twin=True)[0] == COMPARE_TITLE and COMPARE_TITLE not in chart_titles(twin=False)


def test_the_svg_holds_one_line_per_series_and_the_png_is_slide_sized(run: tuple[np.ndarray, np.ndarray]) -> None:
    from PIL import Image

    rows, psi = run
    data = chart_figure(FORCE, rows, psi, None)
    svg = ET.fromstring(chart_bytes(data, "svg"))
    ns = {"s": "http://www.w3.org/2000/svg"}
    lines = [g for g in svg.iterfind(".//s:g", ns) if re.fullmatch(r"line2d_\d+", g.get("id", ""))]
    strokes = [p.get("style", "") for g in lines for p in g.iterfind("s:path", ns)]
    for _, colour, dash in data.series:  # each series is a line in its own colour, dashed where the chart dashes it
        style = next(s for s in strokes if f"stroke: {colour.lower()}" in s)
        assert ("stroke-dasharray" in style) == bool(dash)
    assert svg.get("width") == "921.6pt" and svg.get("height") == "518.4pt"  # 12.8 x 7.2 in
    png = Image.open(io.BytesIO(chart_bytes(data, "png")))
    assert png.size == (1920, 1080)
    psi_chart = chart_figure(CHARTS[1].title, rows, psi, None)
    assert b"-100" in chart_bytes(psi_chart, "svg") or "\u2212100".encode() in chart_bytes(psi_chart, "svg")
    assert chart_file_stem(FORCE, 25.0) == "mm-lab_chart_Force_F_solid_and_estimate_F_dashed_N_t25s"


# -- through the server ----------------------------------------------------------------------------


def _chart(swarm: WireSwarm, c: WireClient, title: str, fmt: str) -> Download:
    before = set(c.downloads)
    swarm.set_value(c, c.find("chart"), title)
    swarm.set_value(c, c.find("download"), fmt)
    return wait_for(
        lambda: next((d for k, d in c.downloads.items() if k not in before and d.complete), None),
        what=f"the {fmt} chart",
    )


@pytest.mark.parametrize("mode", ["open", "presenter"])
def test_download_chart_through_the_server(swarm: WireSwarm, mode: str) -> None:
    from PIL import Image

    passcode = "4321" if mode == "presenter" else None
    lab = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode=mode, passcode=passcode).start()
    try:
        (c,) = swarm.connect(lab.urls()[0], 1)
        wait_for(functools.partial(c.has, "download"), what="the chart download buttons")
        if mode == "presenter":  # a locked viewer: the settings are disabled, the downloads are not
            wait_for(lambda: c.has("F_x [N]") and c.disabled(c.find("F_x [N]")), what="the viewer locked")
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.0, what="1 s of simulation")
        png = _chart(swarm, c, FORCE, "PNG")
        assert png.filename.startswith("mm-lab_chart_Force") and png.filename.endswith(".png")
        assert Image.open(io.BytesIO(png.content)).size == (1920, 1080)
        svg = _chart(swarm, c, CHARTS[2].title, "SVG")
        assert svg.filename.startswith("mm-lab_chart_Tracking_errors") and svg.filename.endswith(".svg")
        assert ET.fromstring(svg.content).tag.endswith("svg")
        wait_for(lambda: f"sent {svg.filename}" in c.shown_text(), what="the 'sent' notice")
        assert lab.render_loop.errors == 0
    finally:
        lab.stop()
