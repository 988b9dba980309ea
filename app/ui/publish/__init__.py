"""`mm-lab publish`: a recording as one self-contained HTML page (no server, no network).

It owns the page a recording becomes (the live app's scene posed row by row and serialized, charts
and facts in a side panel): the CLI and the panel's *Download page* use it. It imports `view` (the
scene, camera and palette) and `run.sim_thread` (the snapshot a row becomes), nothing that serves.

replay.py   the 3D replay: the live app's RobotScene posed row by row, through viser's scene serializer
charts.py   which signals the page charts, thinned and rounded for the page
page.py     the page: viser's player with a side panel (title, status, charts, scenario) injected
page.js     the side panel in the browser: canvas charts with a cursor at the replay's time
page.css    the layout: 3D view on the left, side panel on the right
"""

from app.ui.publish.page import publish_html

__all__ = ["publish_html"]
