"""Reference solutions of the exercises (full marks; tests hold them to the built-in laws)."""
