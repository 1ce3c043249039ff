"""The leaderboard's tables as data, and their three renderings: text (the command line), Markdown (the
results page) and HTML (the static site).

A table is built once, its cells as text (:func:`ot_bench.leaderboard.board.ranking`, the per-task ranking;
:func:`ot_bench.leaderboard.aggregate.tables`, the aggregates); a renderer only lays the cells out, marks the
user's rows and, in HTML, escapes every cell.
"""

from __future__ import annotations

import html as _html
from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class Table:
    """``rows`` of cells under ``headers``; ``numbers``: the columns of figures (right-aligned in HTML);
    ``yours``: per row, whether it is the user's (marked in its ``method`` column, where it has one, and in
    HTML by the row's class); ``links``: per row, the anchor its method cell links to in HTML (or none)."""

    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    numbers: frozenset[int] = frozenset()
    yours: tuple[bool, ...] = ()
    method: int | None = None
    links: tuple[str | None, ...] = ()
    empty: str = "(no entries)"

    def __post_init__(self) -> None:
        if any(len(row) != len(self.headers) for row in self.rows):
            raise ValueError(f"every row needs {len(self.headers)} cells: {self.headers}")

    def is_yours(self, index: int) -> bool:
        return bool(self.yours) and self.yours[index]


def _marked(table: Table, mark: str) -> list[list[str]]:
    rows = [list(row) for row in table.rows]
    for index, row in enumerate(rows):
        if table.method is not None and table.is_yours(index):
            row[table.method] += mark
    return rows


def text(table: Table) -> str:
    """The table as aligned text, the user's rows marked ``<- yours``."""
    if not table.rows:
        return table.empty
    return pd.DataFrame(_marked(table, " <- yours"), columns=list(table.headers)).to_string(index=False)


def markdown(table: Table) -> str:
    """The table in Markdown, the user's rows marked ``(yours)``."""
    if not table.rows:
        return table.empty

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", r"\|") for cell in cells) + " |"

    return "\n".join([line(table.headers), "|---" * len(table.headers) + "|", *map(line, _marked(table, " (yours)"))])


def _e(value: str) -> str:
    return _html.escape(value, quote=True)


def html(table: Table, css_class: str) -> str:
    """The table in HTML, every cell escaped; the user's rows have class ``yours`` and a badge."""
    if not table.rows:
        return f"<p>{_e(table.empty)}</p>"
    rows = []
    for index, row in enumerate(table.rows):
        cells = []
        for column, cell in enumerate(row):
            shown = _e(cell)
            if column == table.method:
                link = table.links[index] if table.links else None
                shown = f'<a href="#{_e(link)}">{shown}</a>' if link else shown
                shown += ' <span class="badge">yours</span>' if table.is_yours(index) else ""
            number = ' class="number"' if column in table.numbers else ""
            cells.append(f"<td{number}>{shown}</td>")
        marked = ' class="yours"' if table.is_yours(index) else ""
        rows.append(f"<tr{marked}>{''.join(cells)}</tr>")
    return (
        f'<table class="{_e(css_class)}">\n<thead><tr>'
        + "".join(f"<th>{_e(header)}</th>" for header in table.headers)
        + "</tr></thead>\n<tbody>\n"
        + "\n".join(rows)
        + "\n</tbody>\n</table>"
    )
