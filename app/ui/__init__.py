"""The live browser app (`mm-lab serve`); the only package that imports viser.

server.py       LabServer (start/stop) and serve() (blocking): modes, clients, sessions, render loop
session.py      Session: one simulation (SimThread + LabControl) with its scene, plots and seats
seat.py         Seat: one control panel on a session (shared, or one per browser), its lock and downloads
lock.py         presenter mode's passcode lock; open / presenter / lab defaults by host
export.py       the Download CSV / Download figure files
sim_thread.py   SimThread: owns the Simulation, steps it at real time x speed, publishes Snapshots;
                Pacer: one thread stepping many SimThreads (lab mode)
control.py      LabControl: what GUI callbacks may do (validated settings, load, reset, pause)
panels.py       the control panel (Run, Controller, Force, Plant tabs) and its callbacks
lessons_view.py the Lessons tab
scene.py        the 3D scene: URDF robot, force arrows, paths, trails, drag handle, follow camera
plots.py        the uPlot charts
status.py       the status line (pure functions of a Snapshot)
publish/        `mm-lab publish`: a recording as one offline HTML page (3D replay, charts, scenario)
"""
