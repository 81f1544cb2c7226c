"""Tests of the markdown table and interval cell helpers (grasp_env.tables)."""

from __future__ import annotations

import pytest

from grasp_env.tables import interval, interval_cell, markdown_row, markdown_table


def test_a_table_is_its_header_the_separator_and_its_rows():
    assert markdown_table(["object", "", "n"], [["bar", "new", 10], ["box", "", 0]]) == [
        "| object | | n |",
        "|---|---|---|",
        "| bar | new | 10 |",
        "| box | | 0 |",
    ]
    assert markdown_table(["a"], []) == ["| a |", "|---|"]
    assert markdown_row([0.5, None]) == "| 0.5 | None |"


def test_a_row_of_the_wrong_width_is_refused():
    with pytest.raises(ValueError, match=r"table row: expected 2 cells \(the header's\), got 1"):
        markdown_table(["a", "b"], [["x"]])


def test_interval_cells():
    assert interval(0.3125, 0.7) == "[0.31, 0.70]"
    assert interval(0.1, 0.2, digits=3) == "[0.100, 0.200]"
    assert interval_cell(0.5, 0.3125, 0.7) == "0.50 [0.31, 0.70]"
