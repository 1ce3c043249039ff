"""The shipped entries: every file is a valid record, every task has its floor and ceiling, and the
leaderboard shows every entry."""

from ot_bench import records
from ot_bench.cli import main
from ot_bench.leaderboard import board
from ot_bench.registry import task_ids


def test_every_shipped_entry_is_a_valid_record_where_submit_puts_it():
    files = sorted(board.ENTRIES.rglob("*.json"))
    assert files
    for file in files:
        record = records.load(file)
        assert board.entry_path(record) == file


def test_every_task_has_a_random_floor_below_its_scripted_ceiling():
    shipped, problems = board.entries()
    assert problems == []
    for task in task_ids():
        by_method = {r["method"]: r for r in shipped if r["task"] == task}
        random, expert = by_method["random"], by_method["scripted-expert"]
        assert board.summary(expert)["final"] >= board.summary(random)["final"], task


def test_the_leaderboard_shows_every_entry(capsys):
    shipped, _ = board.entries()
    assert main(["leaderboard"]) == 0
    out = capsys.readouterr().out
    for record in shipped:
        section = out.split(f"{record['task']} (", 1)[1].split("\n\n", 1)[0]
        assert f" {record['method']} " in section, records.label(record)
