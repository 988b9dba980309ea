"""The page in one browser beyond viser's widgets: its own script, its layout, presentation mode, its seat token.

It owns the constant style sheet and script added to every page (`page`), the page's channel back to
the server (`page_script`: key presses, the page's URL and size, copy results and the seat token as
tokens in one text widget), where the panels sit on a small or presenting page (`layout`), presentation
mode's panel of 1-3 large charts (`presentation`) and the seat tokens that give a reloaded page its run
back (`seat_token`). It imports `view.plots` (presentation's charts) and `widgets`; the panel's seat,
the session and the modes use it.
"""
