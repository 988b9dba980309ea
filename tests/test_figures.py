"""mm-lab figures: seven real PNGs and a report whose numbers are summarize() of the runs drawn."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from app.figures import figure_for_recording
from app.model.parameters import PSI_NAMES
from app.paper_figures import PAPER_FIGURES, REPORT_ROWS, FigureReport, paper_scenario, write_paper_figures
from app.sim.claims import summarize
from app.sim.simulation import Simulation

REPO = Path(__file__).resolve().parents[1]
#: Every test here draws figures of fresh runs (~15 s each on 2 cores).
pytestmark = pytest.mark.slow
DURATION = 3.0  #: short runs [s]: the figures' content is not what is tested here
EXPECTED = [f"fig{n}.png" for n in range(3, 10)]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> FigureReport:
    return write_paper_figures(tmp_path_factory.mktemp("figs"), duration=DURATION)


def _section(markdown: str, number: int) -> str:
    """The report's text from '## Fig. N' to the next '## '."""
    match = re.search(rf"^## Fig\. {number} .*?(?=^## |\Z)", markdown, flags=re.S | re.M)
    assert match, f"report.md has no section for Fig. {number}"
    return match.group(0)


def _row(section: str, label: str) -> list[str]:
    """The cells after the label of the table row that starts with `| label |`."""
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if cells and cells[0] == label:
            return cells[1:]
    raise AssertionError(f"no row {label!r} in\n{section}")


def _close(text: str, value: float) -> bool:
    """A 4-significant-digit cell equals value (or both are round-off, below 1e-9)."""
    return float(text) == pytest.approx(value, rel=1e-3, abs=1e-9)


def test_seven_named_pngs(report: FigureReport) -> None:
    assert [p.name for p in report.figures] == EXPECTED
    assert report.markdown.name == "report.md"
    for path in report.figures:
        assert path.is_file() and path.parent == report.markdown.parent
        image = mpimg.imread(path)
        assert image.ndim == 3 and image.shape[0] > 500 and image.shape[1] > 1000, image.shape
        assert float(np.std(image[..., :3])) > 0.05, f"{path.name} looks blank"


def test_report_lists_every_figure(report: FigureReport) -> None:
    text = report.markdown.read_text()
    for spec in PAPER_FIGURES:
        section = _section(text, spec.number)
        assert f"]({spec.filename})" in section
        assert "status | ok" in section


@pytest.mark.parametrize("spec", PAPER_FIGURES, ids=lambda s: f"fig{s.number}")
def test_report_numbers_are_summarize_of_an_independent_run(report: FigureReport, spec) -> None:
    section = _section(report.markdown.read_text(), spec.number)
    sums = [summarize(Simulation(paper_scenario(c, f, DURATION)).run()) for c, f in spec.runs]
    for label, key in REPORT_ROWS:
        cells = _row(section, label)
        assert len(cells) == len(sums)
        for cell, s in zip(cells, sums, strict=True):
            assert _close(cell, s[key]), f"Fig. {spec.number} {key}: report {cell}, summarize {s[key]}"
    for cell, s in zip(_row(section, "final F̂ [N]"), sums, strict=True):
        assert all(_close(v, f) for v, f in zip(cell.split(", "), s["final_f_hat"], strict=True))
    if spec.runs[0][0] == "adaptive":
        for name in PSI_NAMES:
            unit = "kg" if name.startswith("m") else "kg m^2"
            final, _true = _row(section, f"{name} [{unit}]")
            assert _close(final, sums[0]["final_psi_hat"][name])


def test_figure_for_one_recording_has_psi_panels_only_when_adapting() -> None:
    adaptive = Simulation(paper_scenario("adaptive", "square", 1.0)).run()
    measured = Simulation(paper_scenario("measured", "none", 1.0)).run()
    fig_a, fig_m = figure_for_recording(adaptive), figure_for_recording(measured, title="test")
    assert len(fig_a.get_axes()) == 1 + 8 + 8
    assert len(fig_m.get_axes()) == 1 + 8
    assert fig_m.get_suptitle() == "test"


def test_cli_figures_exits_zero(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "app", "figures", "--out", str(out), "--duration", "2"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "wrote 7 figures" in proc.stdout
    assert sorted(p.name for p in out.glob("*.png")) == EXPECTED
    assert (out / "report.md").is_file()
