"""The run of a session: the simulation thread and what may change it, its history, a replay in its place.

It owns the `SimThread` (the `Simulation` stepped at real time × speed, its `Snapshot`s) and the
`Pacer` that steps many of them (lab mode), `Commands` (everything a GUI callback may do to a run:
validated settings, load, reset, pause, compare, a controller file reloaded on save) with each
browser's fair share of it, the `Timeline` over the recorded history (scrub, branch), a recording
replayed in place of a simulation, the controllers a session offers, and one simulation's background
sweep. It shows nothing: it imports app.sim and below, and of app.ui only `literal`; every other
room imports it.
"""
