"""Reading a CSV that may be hostile (csvfile.py): rows with their file lines, and every way a
file can fail as one line naming it."""

import pytest

from hmmr_bullet import csvfile
from hmmr_bullet.errors import DataError
from hmmr_bullet.csvfile import read_rows


def test_rows_are_non_blank_stripped_and_numbered_as_the_file_s_lines(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes("\ufeff t , x\r\n\r\n 0,1 \r\n , \r\n\"1\",\"2,5\"\r\n".encode("utf-8"))
    assert read_rows(path, "a demonstration CSV") == [(1, ["t", "x"]), (3, ["0", "1"]), (5, ["1", "2,5"])]
    path.write_text("\n \n")
    assert read_rows(path, "a demonstration CSV") == []


@pytest.mark.parametrize("content, match", [
    (b"t,x\n0,\xff\n", r"a\.csv: not a text \(UTF-8\) CSV file$"),
    (b"t,x\n0,1\n\"" + b"9" * 200_000 + b"\"\n", r"a\.csv: malformed CSV \(line 3: field larger than field limit"),
])
def test_what_is_not_a_csv_is_one_line_naming_the_file(tmp_path, content, match):
    path = tmp_path / "a.csv"
    path.write_bytes(content)
    with pytest.raises(DataError, match=match) as e:
        read_rows(path, "a guide CSV")
    assert "\n" not in str(e.value)


def test_unreadable_or_too_large_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "folder.csv").mkdir()
    for name, reason in (("folder.csv", "a folder, not a CSV file"), ("gone.csv", r"cannot read \(No such file or directory\)")):
        with pytest.raises(DataError, match=rf"{name}: {reason}$"):
            read_rows(tmp_path / name, "a guide CSV")
    path = tmp_path / "a.csv"
    path.write_text("t,x\n0,1\n")
    monkeypatch.setattr(csvfile, "MAX_CSV_BYTES", 4)
    with pytest.raises(DataError, match=r"a\.csv: 8 bytes; a guide CSV has at most 4 \(use npy\)$"):
        read_rows(path, "a guide CSV", " (use npy)")
