"""The bounds of hmmr_bullet/limits.py: the README's table of them is what they render."""

import re
from pathlib import Path

from hmmr_bullet import limits

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_holds_exactly_the_rendered_bounds():
    m = re.search(r"<!-- bounds: rendered by hmmr_bullet\.limits\.bounds_table\(\);.*?-->\n(.*?)\n<!-- end of bounds -->",
                  README.read_text(encoding="utf-8"), flags=re.S)
    assert m, "README: the bounds table's markers are missing"
    assert m.group(1) == limits.bounds_table()


def test_the_table_is_written_from_the_constants(monkeypatch):
    monkeypatch.setattr(limits, "MAX_STEPS", 4_000)
    monkeypatch.setattr(limits, "MAX_PUSH_FORCE", 500.0)
    table = limits.bounds_table()
    assert "| 4,000 (the DTW of M2 holds three T x T matrices: 384 MB) |" in table
    assert "| 100 / 500 N / 60 s |" in table
    assert len(table.splitlines()) == 2 + 13
