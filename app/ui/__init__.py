"""The live browser app (`mm-lab serve`); the only package that imports viser.

One folder per room (each subpackage's docstring says what it owns and what it may import):

server.py       AppServer (start/stop) and serve() (blocking): binds the port, hands browsers to its mode
session.py      Session: one simulation (SimThread + Commands) with its scene, plots and seats (SeatView)
literal.py      text from files, links and students as markdown that shows exactly that text
widgets.py      widget helpers every room uses: checked inputs (Bounds, Gate, guarded), LogSlider, set_value
modes/          classroom modes behind `Mode`: OpenMode, PresenterMode (shared.py), LabMode (lab.py), its
                WaitingLine (waiting_line.py); Stage (base.py); lab mode's class roll and Class tab
                (class_roll.py, class_view.py and its thread class_watch.py; its table and chart data:
                class_table.py; what it does to a seat, here or in another process: class_seats.py);
                open mode's notice (open_notice.py)
hall/           a lab on several processes behind one URL (`--processes`): the door that sends a page on
                to the process with the fewest seats (door.py), each process's place (hall.py), the others
                started (siblings.py), requests between them (peers.py) and a room of seats asked across
                (room.py: the class view sees, leads and spotlights every seat)
wire/           the fan-out to viewers: RenderLoop (render_loop.py: every live session at the scene rate,
                one wake per round, a round at once when the teacher pulls: nudge), the shared scene's
                frames encoded once and the teacher's sent first (shared_frames.py; one_wake, FirstServed),
                rates that adapt to the room (rota.py: viewers' cameras and locked panels in turn)
panel/          the control panel: Panels and its tabs (panels.py; each declared setting's widget:
                setting_widgets.py; fixed texts: panel_text.py), the Run tab made in one place (run_tab.py)
                with its timeline (timeline_panel.py), Copy link and a page's link (link_panel.py, links.py),
                downloads (export.py, chart_export.py); the replay box (replay_panel.py), the Sweep tab
                (sweep_tab.py), the keys (keys.py), the status line (status.py); Seat (seat.py: one panel
                on a session, its lock: lock.py)
lessons/        the Lessons tab (lessons_view.py), the reader (reading.py), equations drawn (lesson_math.py)
page/           the page beyond viser's widgets: style sheet and script (page.py), the page's channel to
                the server (page_script.py), the panels' placement (layout.py), presentation mode
                (presentation.py), seat tokens for a reloaded page (seat_token.py)
view/           the 3D scene (scene.py), the follow camera (camera.py), the grab ball (drag_handle.py) and
                a pointer on the force's plane (grab.py), the uPlot charts (plots.py) and their
                colour-blind-safe palette (palette.py)
run/            the simulation thread (sim_thread.py; what it publishes: snapshot.py; Pacer: pacer.py),
                Commands (commands.py: what GUI callbacks may do; each browser's share: fair_share.py), the
                Timeline (timeline.py), a recording replayed (replay.py), the controllers offered
                (controller_choices.py) and reloaded on save (controller_watch.py), a simulation's
                background sweep (sweep_desk.py)
publish/        `mm-lab publish`: a recording as one offline HTML page (3D replay, charts, scenario)

Imports inside app/ui go one way: server -> hall -> modes -> session -> panel -> (lessons, page, publish) -> view
-> run, with `wire.render_loop` between server and session; `literal`, `widgets`, `wire.rota` and
`wire.shared_frames` import nothing above them. A session knows its seats only through SeatView.
"""
