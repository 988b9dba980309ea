"""Cells of the CSV files teachers open in a spreadsheet, from text students control."""

from __future__ import annotations

#: First characters a spreadsheet reads as the start of a formula (OWASP, "CSV Injection").
FORMULA_START: tuple[str, ...] = ("=", "+", "-", "@", "\t", "\r")


def text_cell(text: str) -> str:
    """`text` (a submission's id, file name or error) as a cell no spreadsheet runs as a formula."""
    return "'" + text if text.startswith(FORMULA_START) else text
