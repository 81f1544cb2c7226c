"""Markdown tables and interval cells, for every report, summary and printed table of the project.

Standard library only, so ``grasp_env`` (a store's summary), ``learners`` and the scripts can all use it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any


def markdown_row(cells: Iterable[Any]) -> str:
    """One row of a markdown table: ``| a | b |``, each cell as ``str(cell)`` (an empty cell as ``| |``).

    :param cells: the row's cells, left to right.
    :returns: the row, without a newline.
    """
    return "|" + "|".join(f" {text} " if text else " " for text in map(str, cells)) + "|"


def markdown_table(header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> list[str]:
    """The lines of a markdown table: the header row, the separator (``|---|---|``), then one line per row.

    :param header: the column titles.
    :param rows: the rows, each as many cells as ``header`` has.
    :returns: the lines, without newlines.
    :raises ValueError: for a row whose number of cells is not the header's.
    """
    lines = [markdown_row(header), "|---" * len(header) + "|"]
    for row in rows:
        cells = list(row)
        if len(cells) != len(header):
            raise ValueError(f"table row: expected {len(header)} cells (the header's), got {len(cells)}: {cells!r}")
        lines.append(markdown_row(cells))
    return lines


def interval(low: float, high: float, digits: int = 2) -> str:
    """An interval as ``[low, high]`` with ``digits`` decimals, e.g. ``[0.31, 0.70]``."""
    return f"[{low:.{digits}f}, {high:.{digits}f}]"


def interval_cell(value: float, low: float, high: float, digits: int = 2) -> str:
    """A value and its interval as ``value [low, high]`` with ``digits`` decimals, e.g. ``0.50 [0.31, 0.70]``."""
    return f"{value:.{digits}f} {interval(low, high, digits)}"
