"""Reading a CSV file that may be hostile, for every reader of CSVs (demonstrations, guides):
the size bound, the encoding and every way the file or Python's ``csv`` can fail become one
:class:`~hmmr_bullet.errors.DataError` line naming the file.
"""

from __future__ import annotations

import csv
from pathlib import Path

from .errors import DataError
from .filekind import other_kind
from .limits import MAX_CSV_BYTES


def read_rows(path: Path, what: str, too_large: str = "") -> list[tuple[int, list[str]]]:
    """The non-blank rows of the CSV file ``path``: ``(line number, cells)``, cells stripped of
    surrounding blanks, line numbers counted from 1 as an editor shows them.

    Parameters
    ----------
    path : Path
        The file, read as UTF-8; a byte-order mark (spreadsheets write one) is skipped.
    what : str
        What the file is, for the size message (``"a demonstration CSV"``).
    too_large : str
        Appended to the size message: what to use instead.

    Returns
    -------
    list of (int, list of str)
        Empty for a file without a non-blank row.

    Raises
    ------
    DataError
        One line naming ``path``: larger than :data:`~hmmr_bullet.limits.MAX_CSV_BYTES`, not
        UTF-8 text, malformed CSV (the line), or unreadable (the reason).
    """
    kind = other_kind(path)
    if kind:  # a pipe or a device would be read forever
        raise DataError(f"{path}: {kind}, not a CSV file")
    try:
        size = path.stat().st_size
        if size > MAX_CSV_BYTES:
            raise DataError(f"{path}: {size:,} bytes; {what} has at most {MAX_CSV_BYTES:,}{too_large}")
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            return [(reader.line_num, cells) for cells in ([c.strip() for c in row] for row in reader)
                    if any(cells)]
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text (UTF-8) CSV file") from None
    except csv.Error as e:
        raise DataError(f"{path}: malformed CSV (line {reader.line_num}: {str(e)[:60]})") from None
    except OSError as e:
        raise DataError(f"{path}: cannot read ({e.strerror or type(e).__name__})") from None
