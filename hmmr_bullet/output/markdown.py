"""Markdown cells and tables of the report's sections."""

from __future__ import annotations


def percent(v) -> str:
    """A rate as a whole percentage, ``–`` for none."""
    return "–" if v is None else f"{100 * v:.0f} %"


def plural(n: int, noun: str) -> str:
    """The noun for ``n`` of it: ``seed`` for one, ``seeds`` for any other number."""
    return noun if n == 1 else f"{noun}s"


def count(n: int, noun: str) -> str:
    """``n`` and the noun, plural unless one: ``1 seed``, ``2 seeds``."""
    return f"{n} {plural(n, noun)}"


def code_list(names: list[str]) -> str:
    """Names in code font, as prose lists them: `a`, `b` and `c`."""
    quoted = [f"`{n}`" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def md_table(head: list[str], rows: list[list[str]]) -> str:
    """A Markdown table from a header and rows of cell strings."""
    align = ["---"] + ["--:"] * (len(head) - 1)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
