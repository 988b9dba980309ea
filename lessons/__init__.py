"""The lessons of mm-lab: one runnable file per lesson (see app/lesson.py)."""
