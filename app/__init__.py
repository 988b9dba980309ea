"""mm-lab: a browser-based teaching lab for adaptive motion/force control of a mobile manipulator."""

__version__ = "0.1.0"
