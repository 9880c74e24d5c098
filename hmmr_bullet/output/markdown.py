"""Markdown cells and tables of the report's sections."""

from __future__ import annotations


def percent(v) -> str:
    """A rate as a whole percentage, ``–`` for none."""
    return "–" if v is None else f"{100 * v:.0f} %"


def md_table(head: list[str], rows: list[list[str]]) -> str:
    """A Markdown table from a header and rows of cell strings."""
    align = ["---"] + ["--:"] * (len(head) - 1)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
