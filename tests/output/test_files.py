"""The CSV writers (output/files.py): both keep DIGITS significant digits, the same text."""

import csv

import numpy as np

from hmmr_bullet.limits import MAX_COORD
from hmmr_bullet.output.files import DIGITS, write_csv, write_numeric_csv


def test_a_motion_far_from_the_origin_is_not_rounded_away(tmp_path):
    """A 0.3-unit motion at 1e5 units from the origin, and 0.01 units at the bound of
    coordinates: every sample stays distinct and within half a unit of the last digit."""
    x = np.column_stack([1e5 + np.linspace(0, 0.3, 31), np.full(31, MAX_COORD) - np.linspace(0, 1e-2, 31)])
    rows = [{"x": a, "y": b} for a, b in x]
    paths = write_csv(tmp_path / "rows.csv", rows, ["x", "y"]), write_numeric_csv(tmp_path / "array.csv", ["x", "y"], x)
    texts = [p.read_text() for p in paths]
    assert texts[0] == texts[1]
    back = np.array([[float(c) for c in r] for r in list(csv.reader(texts[0].splitlines()))[1:]])
    assert len(np.unique(back[:, 0])) == len(np.unique(back[:, 1])) == 31
    np.testing.assert_allclose(back, x, rtol=0.5 * 10.0 ** (1 - DIGITS), atol=0)


def test_cells_of_other_kinds(tmp_path):
    path = write_csv(tmp_path / "c.csv", [{"a": None, "b": True, "c": float("nan"), "d": 1 / 3, "e": "left"}],
                     "abcde")
    assert path.read_text().splitlines() == ["a,b,c,d,e", ",true,nan,0.3333333333,left"]
