"""The ranking table is built once (board.ranking) and rendered as text (the command line), Markdown (the results
page) and HTML (the site): the same headers and cells in all three, the user's rows marked in each."""

from html.parser import HTMLParser

import pytest

from ot_bench.leaderboard import board, reproduce, tables
from ot_bench.leaderboard import html as site
from ot_bench.registry import resolve
from ot_bench.testing import learning_record

TASK = "craft/make-bridge"
PROTOCOL = resolve(TASK)[0].protocol_of(resolve(TASK)[1])


class Cells(HTMLParser):
    """The header and body cells of each table of a page, as text."""

    def __init__(self):
        super().__init__()
        self.tables, self._cell = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th") and self.tables:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append(self._cell.strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.fixture(scope="module")
def ranked():
    shipped, _ = board.entries()
    mine = learning_record(TASK, "mine | <b>yours</b>", [[(300_000, 0.5)]] * 2, 300_000, board.YOURS)
    found = [record for record in shipped if record["task"] == TASK] + [mine]
    frame = board.table(found, TASK)
    return found, frame, board.ranking(frame, PROTOCOL)


def test_text_markdown_and_html_show_the_same_cells_and_mark_your_row(ranked):
    _, _, table = ranked
    assert table.headers[8:11] == ("final success rate IQM [95% CI]", "normalized IQM [95% CI]", "AUC IQM [95% CI]")
    text_lines = tables.text(table).splitlines()[1:]
    markdown_lines = tables.markdown(table).splitlines()
    assert markdown_lines[0] == "| " + " | ".join(table.headers) + " |"
    parser = Cells()
    parser.feed(tables.html(table, "ranking"))
    (html_rows,) = parser.tables
    assert html_rows[0] == list(table.headers)
    for index, row in enumerate(table.rows):
        yours = table.yours[index]
        shown = [*row[:1], row[1] + (" yours" if yours else ""), *row[2:]]
        assert html_rows[index + 1] == shown
        assert markdown_lines[index + 2] == "| " + " | ".join(
            cell.replace("|", r"\|") + (" (yours)" if yours and column == 1 else "") for column, cell in enumerate(row)
        ) + " |"  # fmt: skip
        assert all(cell in text_lines[index] for cell in row if cell) and ("<- yours" in text_lines[index]) == yours
    assert sum(table.yours) == 1 and "&lt;b&gt;yours&lt;/b&gt;" in tables.html(table, "ranking")


def test_the_site_and_the_results_page_render_the_rankings_columns(ranked, tmp_path, monkeypatch):
    found, frame, table = ranked
    monkeypatch.setattr(reproduce, "_football_as_it_plays", lambda folder: [])  # a game's GIF: not wanted here
    shipped = [record for record in found if record["source"] == board.SHIPPED]
    page = reproduce.results_page(shipped, tmp_path / "page").read_text()
    section = page.split(f"### `{TASK}`\n\n", 1)[1]
    assert section.startswith(tables.markdown(board.ranking(board.table(shipped, TASK), PROTOCOL)))
    parser = Cells()
    parser.feed(site.write_site(found, tmp_path / "site").read_text())
    ranking = next(t for t in parser.tables if t and t[0][0] == "rank")
    assert ranking[0] == list(table.headers) and len(ranking) == len(frame) + 1
    assert board.format_table(frame, PROTOCOL) == tables.text(table)


def test_an_empty_table_says_so_in_every_rendering():
    empty = tables.Table(headers=("a", "b"), rows=(), empty="(nothing)")
    assert tables.text(empty) == tables.markdown(empty) == "(nothing)" and tables.html(empty, "x") == "<p>(nothing)</p>"
    with pytest.raises(ValueError, match="every row needs 2 cells"):
        tables.Table(headers=("a", "b"), rows=(("1",),))
