"""Exercises: a lesson's template for the student's controller file, its graded criteria, solutions.

`NN_slug.py` defines `EXERCISE = Exercise(...)` (`app.grading`) for lesson NN; `templates/NN_slug.py`
is what `mm-lab exercise NN --init FILE.py` writes; `solutions/NN_slug.py` earns full marks.
"""
