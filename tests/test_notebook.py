"""The notebook API without Jupyter: settings checked as the CLI checks them, a cell's controller as a file, URLs.

A "cell" here is code compiled under a file name that exists only in linecache, as IPython compiles
a cell (the real kernel: tests/test_jupyter.py).
"""

from __future__ import annotations

import itertools
import json
import linecache
import os
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from app.cli import build_parser
from app.cli.scenario_options import scenario_from_args, scenario_from_settings
from app.errors import MMLabError
from app.notebook import Lab, LiveView
from app.notebook.cell import CellError, controller_text
from app.notebook.proxy import PAGE, app_url, jupyter_base_url, server_process, to_index

ROOT = Path(__file__).resolve().parents[1]
SOLUTION = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
_cells = itertools.count()


def cell(text: str, namespace: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run `text` as IPython runs a cell (its source in linecache only); the namespace it defined."""
    name = f"/tmp/ipykernel_0/{next(_cells)}.py"  # not on disk, as ipykernel's cell files
    lines = text.splitlines(keepends=True)
    linecache.cache[name] = (len(text), None, lines, name)
    namespace = {"__name__": "__main__"} if namespace is None else namespace
    exec(compile(text, name, "exec"), namespace)
    return namespace


# -- settings: what mm-lab run accepts ------------------------------------------------------------
CASES = [
    (
        {"duration": 5, "K": 100, "controller": "estimated"},
        ["--duration", "5", "--k", "100", "--controller", "estimated"],
    ),
    ({"lam": (2, 2, 3, 3), "force": "sine"}, ["--lambda", "2", "2", "3", "3", "--force", "sine"]),
    ({"dt": 0.002}, ["--dt", "0.002"]),
    ({"sensor_bias": (1, 2)}, ["--sensor-bias", "1", "2"]),
    ({"duration": "abc"}, ["--duration", "abc"]),
    ({"duration": -1}, ["--duration", "-1"]),
    ({"force": "drag"}, ["--force", "drag"]),
    ({"K": (1, 2, 3)}, ["--k", "1", "2", "3"]),
    ({"sensor_bias": (1, 2, 3)}, ["--sensor-bias", "1", "2", "3"]),
    ({"controller": "nope"}, ["--controller", "nope"]),
    ({"seed": 1.5}, ["--seed", "1.5"]),
    ({"log_dt": 0.0015}, ["--log-dt", "0.0015"]),
]


@pytest.mark.parametrize(("settings", "argv"), CASES)
def test_settings_are_checked_as_mm_lab_run_checks_its_flags(settings: dict[str, Any], argv: list[str]) -> None:
    try:
        cli = scenario_from_args(build_parser().parse_args(["run", *argv]))
    except (SystemExit, MMLabError):
        cli = None
    try:
        ours = scenario_from_settings(settings)
    except MMLabError:
        ours = None
    assert ours == cli


def test_unknown_setting_names_the_settings() -> None:
    with pytest.raises(MMLabError, match=r"unknown settings \['gain'\].*'K'.*'duration'"):
        Lab(gain=3)


def test_a_lesson_takes_no_other_settings() -> None:
    with pytest.raises(MMLabError, match="lesson= loads the lesson's own scenario, so duration would be ignored"):
        Lab(lesson=5, duration=3)
    lab = Lab(lesson=5)
    assert lab.lesson is not None and lab.scenario == lab.lesson.scenario


# -- a cell's controller --------------------------------------------------------------------------
def test_a_cell_s_display_lines_are_blanked_and_line_numbers_kept() -> None:
    lines = [
        "import numpy as np\n",
        "n_states = 0\n",
        "def control(obs):\n",
        "    return 1\n",
        "control\n",
        "print(2)\n",
    ]
    text = controller_text(lines, {}, lambda value: False)
    assert text.splitlines() == ["import numpy as np", "n_states = 0", "def control(obs):", "    return 1", "", ""]


def test_a_name_from_another_cell_is_refused_with_its_name() -> None:
    lines = ["def control(obs):\n", "    return {'tau': GAIN * obs.X}\n"]
    with pytest.raises(CellError, match="uses GAIN from other cells"):
        controller_text(lines, {"GAIN": 3.0}, lambda value: False)


def test_a_cell_that_uses_a_lab_is_refused() -> None:
    lines = ["def control(obs):\n", "    return {}\n", "run = lab.run()\n"]
    with pytest.raises(CellError, match="make and use the Lab in another cell"):
        controller_text(lines, {"lab": object()}, lambda value: True)


def test_a_cell_s_controller_runs_supervised_and_a_new_version_swaps_in(tmp_path: Path) -> None:
    ns = cell(SOLUTION)
    lab = Lab(controller=ns["control"], duration=4)
    try:
        run = lab.run()
        assert run.status == "ok" and run.summary["final_force_error"] < 0.1, run
        assert run.summary["controller_name"] == "my force estimator (Theorem 2)"
        flipped = SOLUTION.replace("F_hat_dot = -(obs.E_x.T @ s)", "F_hat_dot = +(obs.E_x.T @ s)")
        assert flipped != SOLUTION
        cell(flipped, ns)  # the cell run again, the sign flipped
        lab._after_cell()  # what IPython's post_run_cell does
        assert lab.run().summary["final_force_error"] > 10.0
        # the kernel is never at risk: a controller that ends its process stops its own run only
        cell(SOLUTION.replace("    e, e_dot =", "    import os; os._exit(3)\n    e, e_dot ="), ns)
        stopped = lab.run(duration=1)
        assert stopped.status != "ok" and "exit code 3" in stopped.recording.message, stopped
        assert os.getpid() > 0
    finally:
        lab.close()


# -- runs -----------------------------------------------------------------------------------------
def test_a_run_has_the_csv_s_columns_read_only_and_a_frame(tmp_path: Path) -> None:
    run = Lab(controller="estimated", duration=1).run()
    assert run["t"][-1] == pytest.approx(1.0) and run.columns["f_x"][0] == 50.0
    with pytest.raises(ValueError):
        run["f_x"][0] = 1.0
    with pytest.raises(KeyError, match="no column 'fx'; the columns: t, "):
        run["fx"]
    try:
        import pandas  # noqa: F401  (the notebook extra's; not the test extra's)
    except ImportError:
        with pytest.raises(MMLabError, match=r"Run.frame needs pandas: pip install 'mm-lab\[notebook\]'"):
            _ = run.frame
    else:
        assert list(run.frame.columns) == list(run.columns) and np.array_equal(run.frame["e_x_ee"], run["e_x_ee"])
    run.write_csv(tmp_path / "run.csv")
    assert (tmp_path / "run.csv").read_text().startswith("# mm-lab recording")


# -- URLs and the launcher ------------------------------------------------------------------------
def test_the_live_view_is_an_iframe_with_its_url_escaped() -> None:
    view = LiveView('/user/a"><script>/proxy/1/index.html', 500)
    assert '<iframe src="/user/a&quot;&gt;&lt;script&gt;/proxy/1/index.html"' in view._repr_html_()
    assert "<script>" not in view._repr_html_()


def test_urls_through_the_proxy_under_hub_and_lab(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("JUPYTERHUB_SERVICE_PREFIX", "/user/ada")
    assert jupyter_base_url() == "/user/ada/"
    assert app_url(8080, "/user/ada/") == f"/user/ada/proxy/8080/{PAGE}"
    monkeypatch.delenv("JUPYTERHUB_SERVICE_PREFIX")
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path))
    assert jupyter_base_url() is None and app_url(8080, None) == "http://127.0.0.1:8080/"


def test_a_kernel_finds_the_jupyter_server_that_started_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("jupyter_core")  # a kernel has it (ipykernel needs it)
    monkeypatch.delenv("JUPYTERHUB_SERVICE_PREFIX", raising=False)
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path))
    assert jupyter_base_url() is None
    (tmp_path / f"jpserver-{os.getppid()}.json").write_text(json.dumps({"base_url": "/lab-server/", "port": 8888}))
    assert jupyter_base_url() == "/lab-server/"


def test_the_launcher_runs_mm_lab_serve_and_redirects_its_root() -> None:
    entry = server_process()
    assert entry["command"][1:3] == ["-m", "app"] and entry["command"][-1] == "{port}"
    args = build_parser().parse_args([*entry["command"][3:-1], "8123"])  # what the proxy starts
    assert (args.command, args.host, args.port, args.mode) == ("serve", "127.0.0.1", 8123, None)  # open mode
    assert entry["launcher_entry"]["path_info"] == f"mm-lab/{PAGE}"
    assert Path(entry["launcher_entry"]["icon_path"]).is_file()
    response = SimpleNamespace(code=200, headers={"Content-Encoding": "gzip"}, body=b"page")
    to_index(response, "/")
    assert response.code == 302 and response.headers["Location"] == PAGE and "Content-Encoding" not in response.headers
    page = SimpleNamespace(code=200, headers={}, body=b"page")
    to_index(page, "/index.html")
    assert page.code == 200 and page.body == b"page"


def test_show_serves_the_app_and_a_dropped_lab_stops_its_server() -> None:
    import gc
    import urllib.request

    lab = Lab(controller="estimated")
    view = lab.show(proxy=False)
    assert view.url.startswith("http://127.0.0.1:") and lab.show(proxy=False).url == view.url  # one server per Lab
    with urllib.request.urlopen(view.url, timeout=30) as page:
        assert b"Viser client" in page.read()
    del lab  # what running `lab = Lab(...)` again does to the old Lab
    gc.collect()
    with pytest.raises(OSError):
        urllib.request.urlopen(view.url, timeout=5)
