"""The wire to viewers: one render loop for every session, frames encoded once, rates that adapt to the room.

It owns `RenderLoop` (one thread rendering each live session at the scene rate, one wake of viser's
event loop per round), `shared_frames` (the shared scene's messages encoded once for every viewer in
place of viser's per-connection producer, `one_wake`) and `rota` (viewers' cameras and locked panels
served in turn within budgets). `rota` and `shared_frames` import nothing of app.ui (the camera and
the session use `rota`, the server installs `shared_frames`); `render_loop` drives sessions
(`app.ui.session`) and is started by the server.
"""
