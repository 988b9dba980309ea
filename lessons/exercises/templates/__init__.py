"""Exercise templates: what `mm-lab exercise LESSON --init FILE.py` writes."""
