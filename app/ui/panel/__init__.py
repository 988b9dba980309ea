"""The control panel and the seat that holds it: the status line, the Run, Controller, Force, Plant and Sweep tabs.

It owns `Panels` (every widget handle; the declared settings' widgets made from app.sim.settings'
registry by `setting_widgets` and reached by field name only), the Run tab made in one place
(`run_tab`: the timeline slider, *Copy link* and the links that open the app on a scenario, the
downloads of the run and of one chart), the replay box, the keyboard's handlers, the status line's
text, presenter mode's passcode lock, and `Seat`: one panel on one session's `Commands`, which it
reaches only through them. It imports `run`, `view` (chart data), `lessons` (the Lessons tab), `page`
(the page's channel and extras), `publish` (the page download), `widgets` and `literal`; the session
knows a seat only through `SeatView`, and the modes make seats.
"""
