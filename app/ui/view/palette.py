"""Colours and line styles of every chart (live, downloaded, published): readable without colour vision.

Colours are Okabe and Ito's palette (*Color Universal Design*, 2008), chosen to stay apart for
protan, deutan and tritan viewers; where a chart has more series than such colours can separate
(Ψ̂: eight), the line style does the rest. The rule everywhere: a true value is a solid line and
its estimate dashed (F vs F̂), so the pair reads the same in grey. tests/test_palette.py checks it
with simulated colour-vision deficiencies: two series of one chart with the same dashes differ by
a clearly visible colour difference for every viewer.

A series is (label, colour, dash): dash is uPlot's and canvas's on/off pattern in pixels, () solid.
"""

from __future__ import annotations

#: Okabe-Ito (yellow #F0E442 left out: it vanishes on the white chart).
BLACK = "#000000"
ORANGE = "#E69F00"
SKY_BLUE = "#56B4E9"
BLUISH_GREEN = "#009E73"
BLUE = "#0072B2"
VERMILLION = "#D55E00"
REDDISH_PURPLE = "#CC79A7"
GREY = "#7F7F7F"

#: Dash patterns [px on, px off, ...].
Dash = tuple[float, ...]
SOLID: Dash = ()
DASHED: Dash = (7.0, 4.0)
DOTTED: Dash = (1.5, 3.0)
DASH_DOT: Dash = (9.0, 3.0, 2.0, 3.0)
LONG_DASH: Dash = (14.0, 5.0)

#: One chart line: (label, colour, dash).
Series = tuple[str, str, Dash]

#: F solid (the truth), F̂ dashed (its estimate); x dark, y light.
FORCE: tuple[Series, ...] = (
    ("F_x", VERMILLION, SOLID),
    ("F_y", ORANGE, SOLID),
    ("F̂_x", BLUE, DASHED),
    ("F̂_y", SKY_BLUE, DASHED),
)


def psi_series(names: tuple[str, ...]) -> tuple[Series, ...]:
    """Ψ̂ᵢ/Ψᵢ: a colour each and four line styles in turn, so neighbours never share both."""
    colours = (BLUE, VERMILLION, BLUISH_GREEN, REDDISH_PURPLE, ORANGE, SKY_BLUE, BLACK, GREY)
    dashes = (SOLID, DASHED, DOTTED, DASH_DOT)
    return tuple((name, colours[i % len(colours)], dashes[i % len(dashes)]) for i, name in enumerate(names))


#: τ_r, τ_l (the wheels, solid) and τ_1, τ_2 (the arm, dashed).
TORQUES: tuple[Series, ...] = (
    ("τ_r", BLUE, SOLID),
    ("τ_l", ORANGE, SOLID),
    ("τ_1", BLUISH_GREEN, DASHED),
    ("τ_2", REDDISH_PURPLE, DASHED),
)
#: ‖e_ee‖ (the task) solid, ‖e_p‖ (the platform point) dashed.
ERRORS: tuple[Series, ...] = (("‖e_ee‖", REDDISH_PURPLE, SOLID), ("‖e_p‖", GREY, DASHED))
#: The comparison chart: this run solid, its twin dashed.
COMPARE: tuple[Series, ...] = (("this run", REDDISH_PURPLE, SOLID), ("twin", ORANGE, DASHED))
ARM: tuple[Series, ...] = (("sin θ₂", VERMILLION, SOLID),)
LYAPUNOV: tuple[Series, ...] = (("V", BLUISH_GREEN, SOLID),)
