"""What a session draws: the 3D scene, the follow camera, the pointer's grab and the live charts.

It owns `RobotScene` (the URDF robot posed from a `Snapshot`, force arrows, desired paths, trails,
the comparison twin, the drag handle), each browser's `FollowCamera`, the pointer seen through a
camera as a point on the force's plane (`grab`), the uPlot charts and the palette every chart uses
(live, downloaded, published). It reads a run only through `run.sim_thread`'s snapshots and imports
of app.ui only that and `wire.rota` (the camera's budget in a crowded room); the panel, the page,
the modes and `publish` draw with it.
"""
