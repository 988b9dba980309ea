"""The live browser app (`mm-lab serve`); the only package that imports viser.

server.py       AppServer (start/stop) and serve() (blocking): binds the port, hands browsers to its mode
modes/          one object per classroom mode behind `Mode`: OpenMode, PresenterMode (shared.py),
                LabMode (lab.py) and its WaitingLine (waiting_line.py); Stage (base.py)
render_loop.py  RenderLoop: one thread rendering every live session at the scene rate, one wake per round
shared_frames.py the shared scene's frames encoded once for every viewer (viser's producer, replaced);
                one_wake: a round's per-viewer messages sent after one wake of viser's event loop
rota.py         rates that adapt to the room: viewers' cameras and locked panels in turn, within budgets
session.py      Session: one simulation (SimThread + Commands) with its scene, plots and seats (SeatView)
seat.py         Seat: one control panel on a session (shared, or one per browser), its lock and downloads
commands.py     Commands: what GUI callbacks may do (validated settings, load, reset, pause, compare)
lock.py         presenter mode's passcode lock; open / presenter / lab defaults by host
export.py       the Download CSV / Download figure files
sim_thread.py   SimThread: owns the Simulation, steps it at real time x speed, publishes Snapshots;
                Pacer: one thread stepping many SimThreads (lab mode)
panels.py       the control panel (Run, Controller, Force, Plant tabs, one builder each) and its callbacks
lessons_view.py the Lessons tab
sweep_tab.py    the Sweep tab: two settings of the schema, a map, its cells loaded live or as the twin
sweep_desk.py   SweepDesk: one simulation's background sweep (one worker process), progress and map
scene.py        the 3D scene: URDF robot, force arrows, paths, trails, drag handle
camera.py       the follow camera (FollowCamera) and its cheap translation write
plots.py        the uPlot charts
status.py       the status line (pure functions of a Snapshot)
publish/        `mm-lab publish`: a recording as one offline HTML page (3D replay, charts, scenario)
links.py        links that open the app on a scenario (?lesson=5&kf=0.001), parsed like any input
link_panel.py   LinkDesk: a page's link applied to its seat's run (held for a locked viewer); Copy link
page_script.py  the page's own script: key presses and the page's URL reach the server as tokens
keys.py         a seat's keyboard shortcuts (space, arrows, r, f; p from the session): a dict of handlers,
                gated like clicks; the ? overlay (HelpOverlay)
presentation.py presentation mode (p): one browser's panel of 1-3 large charts, its other panels minimized
layout.py       the panels' placement for one browser (narrower on small pages, minimized for presenting)
palette.py      the charts' colours and line styles (Okabe-Ito; true solid, estimate dashed)
timeline.py     Timeline: where a session's views look in its history (the present or a cursor), branching
timeline_panel.py the Run tab's timeline slider, its readout and "Resume from here"
replay.py       `serve --replay`: ReplayThread (a recording's rows played back as a SimThread's snapshots)
                and ReplayTimeline (the playhead); replay_panel.py: the read-only box, "Run this scenario live"

Imports inside app/ui go one way: server -> modes, render_loop -> session, seat -> keys, timeline_panel,
link_panel, replay_panel, commands, panels, lessons_view, scene, plots -> replay -> timeline -> sim_thread; a
session knows its seats only through the SeatView protocol.
"""
