"""The panel's fixed texts: what the 3D view's colours mean, the twin's choices."""

from __future__ import annotations

from app.control.controllers import CONTROLLERS

__all__ = ["COMPARE_CHOICES", "COMPARE_OFF", "SCENE_LEGEND"]

#: What the colours in the 3D view mean (shown under the Run tab).
SCENE_LEGEND = (
    '<span style="color:#dc2828">━━</span> true force F, '
    '<span style="color:#1e5adc">━━</span> estimate F̂ (arrows at the end-effector, 10 cm = 10 N)  \n'
    '<span style="color:#783caa">━━</span> end-effector, last 10 s · '
    '<span style="color:#c8aaeb">━━</span> its desired path  \n'
    '<span style="color:#3c3c3c">━━</span> platform point, last 10 s · '
    '<span style="color:#96bee1">━━</span> its desired path  \n'
    '<span style="color:#e61ec8">●</span> grab ball (around the end-effector): press on it and pull, and a '
    "spring (yellow) pulls the end-effector toward the pointer. **Grabbing it replaces the force profile** "
    "(constant, sine, square) "
    "by the drag until you choose one again (Force tab: k_s, F_max); in presenter mode only the unlocked "
    "teacher has one."
)

#: "compare with": no twin, or a twin under one of the four controllers.
COMPARE_OFF = "no twin"
COMPARE_CHOICES: tuple[str, ...] = (COMPARE_OFF, *CONTROLLERS)
