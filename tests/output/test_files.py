"""output/files.py: the CSV writers keep DIGITS significant digits, the same text; a result set
is staged and swapped in whole."""

import csv

import numpy as np
import pytest

from hmmr_bullet.limits import MAX_COORD
from hmmr_bullet.output.files import DIGITS, staged, swap_in, write_csv, write_numeric_csv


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


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_text() for p in root.rglob("*") if p.is_file()}


def _old_set(out):
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "a.csv").write_text("old run")
    (out / "index.csv").write_text("old index")
    (out / "extra.csv").write_text("old extra")


def test_a_staged_set_replaces_the_old_one_folders_included(tmp_path):
    _old_set(tmp_path)
    (tmp_path / "notes.txt").write_text("not the set's")
    with staged(tmp_path, "set") as tmp:
        (tmp / "runs").mkdir()
        (tmp / "runs" / "b.csv").write_text("new run")
        (tmp / "index.csv").write_text("new index")
        swap_in(tmp, tmp_path, ("index.csv", "extra.csv", "runs"))
    # the old run's files gone with their folder, extra.csv too (the new set has none); what is
    # not the set's stays; no temporary folder left
    assert _tree(tmp_path) == {"index.csv": "new index", "runs/b.csv": "new run", "notes.txt": "not the set's"}


def test_a_set_interrupted_before_its_swap_leaves_the_old_one(tmp_path):
    _old_set(tmp_path)
    before = _tree(tmp_path)
    with pytest.raises(KeyboardInterrupt):
        with staged(tmp_path, "set") as tmp:
            (tmp / "index.csv").write_text("new index")
            raise KeyboardInterrupt
    assert _tree(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["extra.csv", "index.csv", "runs"]


def test_the_run_a_folder_held_is_read_without_trusting_the_folder(tmp_path, fifo):
    """What an earlier run's results JSON says it was (the note a replacing run prints) is read
    from a regular file of ours only: a pipe would wait forever, and any JSON of other keys or
    types is no run of ours, never a crash after the new set was written."""
    import json

    from hmmr_bullet.output.files import earlier_run, provenance, replaced_note

    index = tmp_path / "compare.json"
    assert earlier_run(index, ("compare.json", "compare.csv")) is None  # nothing there
    (tmp_path / "compare.csv").write_text("a,b\n")
    assert earlier_run(index, ("compare.json", "compare.csv")) == "foreign"  # a CSV without its JSON
    ours = {"scenario_file": "v.toml", "methods": ["gmm", "hmmr"], "seeds": [0, 1], **provenance()}
    for bad in ({}, {"seeds": 5, **provenance()}, {"methods": 5, **provenance()}, {"config": "abc", **provenance()},
                [1, 2], {"scenario_file": "v.toml", "methods": ["gmm"]}):  # the last: no provenance
        index.write_text(json.dumps(bad))
        assert earlier_run(index, ("compare.json",)) == "foreign", bad
    index.unlink()
    fifo("compare.json")
    assert earlier_run(index, ("compare.json",)) == "foreign"
    index.unlink()
    index.mkdir()
    assert earlier_run(index, ("compare.json",)) == "foreign"
    index.rmdir()
    index.write_text(json.dumps(ours))
    before = earlier_run(index, ("compare.json",))
    assert replaced_note(before, index) is None  # the same run again
    index.write_text(json.dumps({**ours, "seeds": [4]}))
    assert replaced_note(before, index) == f"replaced the run of v.toml (gmm, hmmr; seeds 0..1) in {tmp_path}"
    assert replaced_note("foreign", index).startswith(f"replaced the files in {tmp_path} that this command writes")
