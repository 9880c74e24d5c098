"""hmmr_bullet/cli/terminal.py: the printed tables."""

import pytest

from hmmr_bullet.cli.terminal import format_table


def test_a_table_prints_none_as_a_dash_and_refuses_a_key_no_row_holds():
    spec = (("method", "method", ""), ("m1", "M1", ".2f"), ("ok", "ok", ""))
    text = format_table([{"method": "hmmr", "m1": 0.123, "ok": True}, {"method": "gmm", "m1": None, "ok": False}], spec)
    # the first two columns name the row (start, method): left-aligned; the numbers right-aligned
    assert text.splitlines() == ["method  M1     ok", "------  ----  ---", "hmmr    0.12  yes", "gmm     -      no"]
    with pytest.raises(KeyError, match="m1"):  # a column renamed where the rows are made: not a silent "-"
        format_table([{"method": "hmmr", "m_1": 0.1, "ok": True}], spec)
