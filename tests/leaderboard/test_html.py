"""The static leaderboard site: one ranked table and one plot per task, in the table's order, every record's
text escaped."""

from html.parser import HTMLParser
from pathlib import Path

import numpy as np

from ot_bench import records
from ot_bench.leaderboard import board
from ot_bench.leaderboard import html as site
from ot_bench.testing import learning_record, policy_record

PNG = b"\x89PNG\r\n\x1a\n"


def learner(task, method, curves, source=board.YOURS, budget=10_000, **fields):
    """A learning record: one run per curve, each a list of (env_steps, success)."""
    return learning_record(task, method, curves, budget, source, **fields)


def policy(task, method, successes, source=board.SHIPPED):
    return policy_record(task, method, successes, source)


def board_records():
    return [
        learner("craft/get-gold", "slow", [[(2_000, 0.1), (8_000, 0.5)], [(4_000, 0.3)], [(6_000, 0.4)]]),
        learner("craft/get-gold", "fast", [[(1_000, 0.5), (3_000, 1.0)], [(2_000, 0.9)]], source=board.SHIPPED),
        learner("craft/get-gold", "never-composed", [[], []]),  # a hierarchical learner that never had an agent
        policy("craft/get-gold", "expert", [1.0, 1.0, 0.97]),
        policy("craft/get-gold", "random", [0.0, 0.03]),
        learner("stacking/stack-3", "ours", [[(5_000, 0.2)]], budget=20_000),
    ]


class Page(HTMLParser):
    """Per ranking table, the text of its rows' method cells; and the summaries of the details blocks."""

    def __init__(self):
        super().__init__()
        self.tables, self.summaries, self.images, self.links = [], [], [], []
        self._in_ranking = self._in_body = self._in_summary = False
        self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table" and attrs.get("class") == "ranking":
            self._in_ranking = True
            self.tables.append([])
        elif tag == "tbody" and self._in_ranking:
            self._in_body = True
        elif tag == "tr" and self._in_body:
            self._cell = -1
            self.tables[-1].append(["", attrs.get("class")])
        elif tag == "td" and self._cell is not None:
            self._cell += 1
        elif tag == "summary":
            self._in_summary = True
            self.summaries.append("")
        elif tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_ranking = self._in_body = False
        elif tag == "tr":
            self._cell = None
        elif tag == "summary":
            self._in_summary = False

    def handle_data(self, data):
        if self._cell == 1 and not self.tables[-1][-1][0]:
            self.tables[-1][-1][0] = data
        if self._in_summary:
            self.summaries[-1] += data


def parse(index: Path) -> tuple[str, Page]:
    text = index.read_text()
    page = Page()
    page.feed(text)
    return text, page


def test_the_site_has_one_ranked_table_and_one_plot_per_task(tmp_path):
    index = site.write_site(board_records(), tmp_path / "site")
    assert index == tmp_path / "site" / "index.html"
    text, page = parse(index)
    assert len(page.tables) == 2
    assert text.index("craft/get-gold") < text.index("stacking/stack-3")
    assert "ot_bench/Craft-GetGold-v0" in text
    assert page.images == ["plots/craft-get-gold.png", "plots/stacking-stack-3.png"]
    for image in page.images:
        assert (index.parent / image).read_bytes().startswith(PNG)
    assert sorted(p.name for p in (index.parent / "plots").iterdir()) == ["craft-get-gold.png", "stacking-stack-3.png"]
    # the user's rows are marked, the shipped ones are not
    marks = {method: mark for method, mark in page.tables[0]}
    assert marks["slow"] == "yours"
    assert marks["fast"] is None
    assert "<script" not in text


def test_the_html_ranks_as_the_board_does_and_details_follow_the_ranking(tmp_path):
    all_records = board_records()
    _, page = parse(site.write_site(all_records, tmp_path))
    for rows, task in zip(page.tables, ("craft/get-gold", "stacking/stack-3"), strict=True):
        assert [method for method, _ in rows] == list(board.table(all_records, task)["method"])
    expected = [m for task in ("craft/get-gold", "stacking/stack-3") for m in board.table(all_records, task)["method"]]
    assert [summary.split(" ")[1] for summary in page.summaries] == expected
    assert [summary.split(" ")[0] for summary in page.summaries] == ["#1", "#2", "#3", "#4", "#5", "#1"]


def test_methods_level_on_the_final_metric_and_the_auc_share_a_rank_and_keep_their_own_details(tmp_path):
    half = [[(5_000, 0.5)], [(5_000, 0.5)]]
    tied = [
        learner("stacking/stack-3", "first", [[(5_000, 1.0)]]),
        learner("stacking/stack-3", "level-a", half),
        learner("stacking/stack-3", "level-b", half),
        learner("stacking/stack-3", "late", [[(9_000, 0.5)]]),  # the same final, a smaller AUC
        policy("stacking/stack-3", "no-curve", [0.5]),  # no AUC: level with the learner above on the final
        learner("stacking/stack-3", "last", [[(5_000, 0.0)]]),
    ]
    frame = board.table(tied, "stacking/stack-3")
    assert list(frame["method"]) == ["first", "level-a", "level-b", "late", "no-curve", "last"]
    assert list(frame["rank"]) == [1, 2, 2, 4, 4, 6]
    text, page = parse(site.write_site(tied, tmp_path))
    assert [summary.split(" ")[0] for summary in page.summaries] == ["#1", "#2", "#2", "#4", "#4", "#6"]
    ids = [f'id="task-stacking-stack-3-{position}"' for position in range(1, 7)]
    assert all(text.count(anchor) == 1 for anchor in ids)  # one details block each, though ranks repeat


def test_a_hostile_record_is_shown_as_text(tmp_path):
    hostile = learner(
        "craft/get-gold",
        "<script>alert(1)</script>",
        [[(1_000, 0.5)]],
        code={"url": "javascript:alert(1)", "commit": '"><img src=x onerror=alert(2)>'},
        description="<iframe src=//evil></iframe>",
        notes="</details><script>alert(3)</script>",
    )
    hostile["config"] = {"</pre><script>alert(4)</script>": "x"}
    hostile["runs"][0]["hardware"] = {"<b>cpu</b>": "<script>alert(5)</script>"}
    maths = learner("craft/get-gold", r"$\notacommand{$_", [[(1_000, 0.2)]])  # matplotlib's mathtext fails on it
    code = {"url": "https://example.org/x?a=1&b=2", "commit": ""}
    fine = learner("craft/get-gold", "linked", [[(1_000, 0.1)]], code=code)
    text, page = parse(site.write_site([hostile, maths, fine], tmp_path))
    assert "<script" not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert 'href="javascript:' not in text
    assert "javascript:alert(1)" in text  # as text
    assert "<img src=x" not in text
    assert "<iframe" not in text
    assert "</details><script>" not in text
    assert "https://example.org/x?a=1&b=2" in page.links
    assert all(link.startswith(("#", "https://")) for link in page.links)
    assert (tmp_path / "plots" / "craft-get-gold.png").read_bytes().startswith(PNG)


def test_a_runtime_that_covers_part_of_a_run_says_so(tmp_path):
    partly_timed = learner("stacking/stack-3", "resumed", [[(5_000, 0.5)], [(5_000, 0.5)]])
    partly_timed["runs"][1]["runtime_steps"] = 4_000
    text, _ = parse(site.write_site([partly_timed], tmp_path))
    assert text.count("12.5</td>") == 1 and "12.5 (its last 4,000 steps)" in text


def test_policy_records_alone_or_with_learners_are_plotted(tmp_path):
    only_policies = [policy("stacking/stack-3", "expert", [1.0, 0.95]), policy("stacking/stack-3", "random", [0.0])]
    index = site.write_site(only_policies + board_records()[:1], tmp_path)
    _, page = parse(index)
    assert [method for method, _ in page.tables[1]] == ["expert", "random"]
    assert (tmp_path / "plots" / "stacking-stack-3.png").read_bytes().startswith(PNG)


def test_no_records_write_a_page_that_says_so(tmp_path):
    text, page = parse(site.write_site([], tmp_path / "empty"))
    assert "No records." in text
    assert page.tables == [] and page.images == []


def test_the_same_records_give_the_same_files(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1767225600")
    first = site.write_site(board_records(), tmp_path / "a")
    second = site.write_site(board_records(), tmp_path / "b")
    assert "generated 2026-01-01 00:00 UTC" in first.read_text()
    for name in ("index.html", "plots/craft-get-gold.png", "plots/stacking-stack-3.png"):
        assert (first.parent / name).read_bytes() == (second.parent / name).read_bytes()


def test_a_run_is_a_step_function_of_its_evaluations():
    grid = np.array([0, 999, 1_000, 2_500, 3_000, 9_000])
    runs = [{"curve": [{"env_steps": 1_000, "success": 0.5}, {"env_steps": 3_000, "success": 0.8}]}, {"curve": []}]
    curves = records.step_values(runs, grid)
    assert curves.tolist() == [[0, 0, 0.5, 0.5, 0.8, 0.8], [0, 0, 0, 0, 0, 0]]


def test_level_curves_have_one_panel_per_node_and_skip_learners_without_levels(tmp_path):
    with_levels = learner("craft/make-stick", "ours", [[(1_000, 0.5), (2_000, 0.9)]] * 2)
    for run in with_levels["runs"]:
        run["levels"] = [
            {"env_steps": 1_000, "episodes": 10, "level": 1, "task": "make-stick", "success": 0.5},
            {"env_steps": 2_000, "episodes": 30, "level": 2, "task": "get-wood", "success": 0.9},
        ]
        run["levels"][0]["train_success"], run["levels"][1]["train_success"] = 0.4, None
    records.validate({key: value for key, value in with_levels.items() if key != "source"})
    flat = learner("craft/make-stick", "flat-dqn", [[(1_000, 0.2)]])
    path = tmp_path / "levels.png"
    site.plot_levels([with_levels, flat], "craft/make-stick", path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
