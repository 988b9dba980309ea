"""The Lessons tab: pick a lesson, read it (its equations drawn, in a wide reading panel), load its scenario.

It owns `LessonsView` (the lesson dropdown, its text, Load and the challenge score), `ReadingView`
(the lesson as a reader sees it) and `lesson_math` (`$...$` and `$$...$$` drawn by matplotlib
mathtext). It imports app.lesson and of app.ui only `run.commands` and `widgets`; the panel's seat
and the links (`panel.link_panel`) use it.
"""
