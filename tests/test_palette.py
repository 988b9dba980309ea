"""Every chart reads without colour vision (#11 B6): simulated protan, deutan and tritan viewers.

Colour-vision deficiencies are simulated with Machado, Oliveira and Fernandes (IEEE TVCG 2009,
severity 1.0) in linear sRGB; differences are CIE76 ΔE in CIELAB (D65). Two lines of one chart must
differ in line style, or in colour by at least MIN_DELTA_E for every viewer.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.ui.publish.charts import ERRORS, FORCE, PSI, TORQUES
from app.ui.view import palette
from app.ui.view.plots import CHARTS, COMPARE_CHART

#: ΔE76 between two same-style lines of a chart: ~2.3 is "just noticeable"; 12 is plainly another colour.
MIN_DELTA_E = 12.0
#: ΔE76 of every line against the white chart background.
MIN_BACKGROUND_DELTA_E = 30.0

_MACHADO = {
    "normal": np.eye(3),
    "protan": np.array(
        [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216], [-0.003882, -0.048116, 1.051998]]
    ),
    "deutan": np.array(
        [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413], [-0.011820, 0.042940, 0.968881]]
    ),
    "tritan": np.array(
        [[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602], [0.004733, 0.691367, 0.303900]]
    ),
}
_SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
_WHITE = np.array([0.95047, 1.0, 1.08883])


def _linear(hex_colour: str) -> np.ndarray:
    c = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)]) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _lab(linear_rgb: np.ndarray) -> np.ndarray:
    xyz = _SRGB_TO_XYZ @ np.clip(linear_rgb, 0.0, 1.0) / _WHITE
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def seen(hex_colour: str, viewer: str) -> np.ndarray:
    """The colour in CIELAB as `viewer` sees it."""
    return _lab(_MACHADO[viewer] @ _linear(hex_colour))


def delta_e(a: str, b: str, viewer: str) -> float:
    return float(np.linalg.norm(seen(a, viewer) - seen(b, viewer)))


def test_the_simulation_reproduces_known_confusions() -> None:
    """The check can fail: red and green, far apart for normal vision, nearly merge for a deutan."""
    red, green = "#D62728", "#2CA02C"  # matplotlib's default C3 and C2, which the charts used before
    assert delta_e(red, green, "normal") > 60.0
    assert delta_e(red, green, "deutan") < MIN_DELTA_E


ALL_CHARTS = {c.title: c.series for c in (*CHARTS, COMPARE_CHART)} | {
    f"page: {c.title}": c.series for c in (ERRORS, FORCE, PSI, TORQUES)
}


@pytest.mark.parametrize("title", sorted(ALL_CHARTS))
@pytest.mark.parametrize("viewer", sorted(_MACHADO))
def test_lines_of_a_chart_differ_in_style_or_in_colour_for_every_viewer(title: str, viewer: str) -> None:
    series = ALL_CHARTS[title]
    for (la, ca, da), (lb, cb, db) in itertools.combinations(series, 2):
        if da == db:
            assert delta_e(ca, cb, viewer) >= MIN_DELTA_E, f"{title}: {la} and {lb} look alike to a {viewer} viewer"
    for label, colour, _ in series:
        assert delta_e(colour, "#FFFFFF", viewer) >= MIN_BACKGROUND_DELTA_E, f"{title}: {label} fades into white"


def test_a_truth_is_solid_and_its_estimate_dashed() -> None:
    styles = {label: dash for label, _, dash in palette.FORCE}
    assert styles["F_x"] == styles["F_y"] == palette.SOLID
    assert styles["F̂_x"] and styles["F̂_y"]


def test_psi_neighbours_never_share_colour_and_style() -> None:
    series = palette.psi_series(tuple(f"p{i}" for i in range(8)))
    assert len({(c, d) for _, c, d in series}) == 8
    assert len({d for _, _, d in series}) == 4  # four line styles carry what eight colours cannot
