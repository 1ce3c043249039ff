"""`ot-bench submit` and `ot-bench leaderboard`: run directories become entry files, all or nothing; the tables rank
the entries beside the user's runs; malformed input is named."""

import json
import re
import shutil

import pytest

import ot_bench
from ot_bench import records
from ot_bench.cli import main

FAST = {"eval_every": 1_000, "eval_episodes": 5, "gradient_steps": 2, "learn_every": 50, "memory_size": 2_000}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``ours`` on craft/make-stick: seeds 0 1 2, and seed 3 with another config (eval_every 500)."""
    root = tmp_path_factory.mktemp("runs")
    made = {}
    for seed, settings in ((0, FAST), (1, FAST), (2, FAST), (3, {**FAST, "eval_every": 500})):
        config = root / f"config{seed}.json"
        config.write_text(json.dumps(settings))
        out = root / f"seed{seed}"
        argv = ["train", "craft/make-stick", "--learner", "ours", "--budget", "2000", "--seed", str(seed)]
        assert main([*argv, "--out", str(out), "--config", str(config)]) == 0
        made[seed] = out
    return made


def cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# -- submit ---------------------------------------------------------------------------------------


def test_submit_writes_one_valid_entry_with_every_seed_and_a_new_seed_merges(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    code, out, _ = cli(capsys, "submit", str(runs[1]), str(runs[0]), "--to", str(to))
    entry = to / "craft" / "make-stick" / "ours.json"
    assert code == 0 and f"wrote {entry}: craft/make-stick:ours, seeds [0, 1]" in out
    assert [str(p.relative_to(to)) for p in to.rglob("*.json")] == ["craft/make-stick/ours.json"]
    record = records.load(entry)
    assert record["task"] == "craft/make-stick" and record["method"] == "ours"
    assert record["protocol"]["kind"] == "learning" and record["protocol"]["budget"] == 2000
    assert [run["seed"] for run in record["runs"]] == [0, 1]
    assert all(run["status"] == "complete" for run in record["runs"])
    assert "notes" not in record and "description" not in record

    code, out, _ = cli(capsys, "submit", str(runs[2]), "--to", str(to))
    assert code == 0 and "seeds [0, 1, 2]" in out
    merged = records.load(entry)
    assert [run["seed"] for run in merged["runs"]] == [0, 1, 2]
    assert merged["runs"][:2] == record["runs"]  # the earlier seeds are kept as they were


def test_submit_records_notes_description_and_method(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    argv = ["--method", "ours (fast)", "--notes", "2k steps only", "--description", "option templates"]
    code, _, _ = cli(capsys, "submit", str(runs[0]), "--to", str(to), *argv)
    assert code == 0
    record = records.load(to / "craft" / "make-stick" / "ours--fast-.json")
    assert record["method"] == "ours (fast)" and record["notes"] == "2k steps only"
    assert record["description"] == "option templates"


def test_notes_given_when_adding_seeds_to_an_entry_are_kept(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    assert cli(capsys, "submit", str(runs[0]), "--to", str(to))[0] == 0
    assert cli(capsys, "submit", str(runs[1]), "--to", str(to), "--notes", "seed 1 on a laptop")[0] == 0
    record = records.load(to / "craft" / "make-stick" / "ours.json")
    assert [run["seed"] for run in record["runs"]] == [0, 1]
    assert record.get("notes") == "seed 1 on a laptop"


def truncated_config(run):
    path = run / "config.json"
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    return path, "(file)"


def config_without_task(run):
    path = run / "config.json"
    config = json.loads(path.read_text())
    del config["task"]
    path.write_text(json.dumps(config))
    return path, "task"


def negative_seed(run):
    path = run / "config.json"
    config = json.loads(path.read_text())
    config["seed"] = -4
    path.write_text(json.dumps(config))
    return run, "runs/0/seed"


@pytest.mark.parametrize("corrupt", [truncated_config, config_without_task, negative_seed])
def test_a_malformed_run_rejects_the_whole_submission(runs, tmp_path, capsys, corrupt):
    bad = tmp_path / "bad-run"
    shutil.copytree(runs[1], bad)
    source, field = corrupt(bad)
    to = tmp_path / "entries"
    code, out, err = cli(capsys, "submit", str(runs[0]), str(bad), str(runs[2]), "--to", str(to))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"{source}: {field}: " in err and "wrote" not in out
    assert not to.exists()  # nothing written

    # an existing entries folder is left as it was
    assert cli(capsys, "submit", str(runs[0]), "--to", str(to))[0] == 0
    before = snapshot(to)
    code, _, err = cli(capsys, "submit", str(runs[2]), str(bad), "--to", str(to))
    assert code == 2 and str(source) in err and snapshot(to) == before


def test_a_run_with_a_truncated_curve_rejects_the_submission(runs, tmp_path, capsys):
    bad = tmp_path / "bad-run"
    shutil.copytree(runs[1], bad)
    header, row, *_ = (bad / "curve.csv").read_text().splitlines()
    (bad / "curve.csv").write_text(f"{header}\n{row[: len(row) // 3]}")
    to = tmp_path / "entries"
    code, _, err = cli(capsys, "submit", str(runs[0]), str(bad), "--to", str(to))
    assert code == 2 and str(bad / "curve.csv") in err and not to.exists()


def test_an_entry_with_another_config_is_not_overwritten(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    assert cli(capsys, "submit", str(runs[0]), "--to", str(to))[0] == 0
    before = snapshot(to)
    code, _, err = cli(capsys, "submit", str(runs[3]), "--to", str(to))
    assert code == 2 and "with another protocol or config; pass --method" in err and snapshot(to) == before
    assert cli(capsys, "submit", str(runs[3]), "--to", str(to), "--method", "ours-500")[0] == 0
    assert [run["seed"] for run in records.load(to / "craft" / "make-stick" / "ours-500.json")["runs"]] == [3]


def test_two_configs_of_one_method_in_one_submission_are_refused(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    code, _, err = cli(capsys, "submit", str(runs[0]), str(runs[3]), "--to", str(to))
    assert code == 2 and "each with its own --method" in err and not to.exists()


def test_submit_of_nothing_is_exit_code_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = cli(capsys, "submit", str(tmp_path / "empty"), "--to", str(tmp_path / "entries"))
    assert code == 2 and "no runs in" in err and not (tmp_path / "entries").exists()
    code, _, err = cli(capsys, "submit", str(tmp_path / "nowhere"), "--to", str(tmp_path / "entries"))
    assert code == 2 and f"{tmp_path / 'nowhere'}: (path): does not exist" in err


# -- leaderboard ----------------------------------------------------------------------------------


@pytest.fixture
def entries(runs, tmp_path, capsys):
    to = tmp_path / "entries"
    assert cli(capsys, "submit", str(runs[0]), str(runs[1]), str(runs[2]), "--to", str(to))[0] == 0
    return to


def test_the_leaderboard_ranks_your_runs_marked(entries, capsys):
    code, out, err = cli(capsys, "leaderboard", "craft/make-stick", "--runs", str(entries))
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("craft/make-stick (ot_bench/Craft-MakeStick-v0), ranked by final success rate")
    assert "final success rate IQM [95% CI]" in lines[1] and "reached 0.9" in lines[1]
    mine = [line for line in lines if "ours <- yours" in line]
    assert len(mine) == 1 and " learning " in mine[0] and " 3 " in mine[0] and "2,000" in mine[0]
    assert re.search(r" [0-3]/3 ", mine[0])  # seeds that reached the threshold, of 3


def test_run_directories_rank_directly_and_a_corrupt_file_is_skipped_and_named(entries, runs, tmp_path, capsys):
    corrupt = entries / "craft" / "make-stick" / "broken.json"
    corrupt.write_text('{"format": "ot-bench-rec')
    code, out, err = cli(capsys, "leaderboard", "craft/make-stick", "--runs", str(entries))
    assert code == 0 and "ours <- yours" in out
    (line,) = err.strip().splitlines()
    assert line.startswith(f"ot-bench: skipped {corrupt}: (file): not valid JSON")
    code, out, err = cli(capsys, "leaderboard", "craft/make-stick", "--runs", str(runs[0]), str(runs[1]))
    (mine,) = [line for line in out.splitlines() if "ours <- yours" in line]
    assert code == 0 and err == "" and " 2 " in mine and re.search(r" [0-2]/2 ", mine)


def test_the_leaderboard_writes_its_html_page(entries, tmp_path, capsys):
    site = tmp_path / "site"
    code, out, _ = cli(capsys, "leaderboard", "--html", str(site), "--runs", str(entries))
    assert code == 0 and f"wrote {site / 'index.html'}" in out and "craft/make-stick" in out
    page = (site / "index.html").read_text()
    assert page.lstrip().lower().startswith("<!doctype html") and "make-stick" in page and "ours" in page
    assert list((site / "plots").glob("*.png"))


def test_an_unknown_task_lists_the_valid_ones(capsys):
    code, out, err = cli(capsys, "leaderboard", "craft/nope")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "unknown task 'craft/nope'; valid tasks: craft/get-wood" in err and "craft/make-stick" in err
    code, _, err = cli(capsys, "leaderboard", "nowhere")
    assert code == 2 and "unknown task or world 'nowhere'; valid: craft" in err


def test_a_world_shows_every_one_of_its_tasks(entries, capsys):
    code, out, _ = cli(capsys, "leaderboard", "craft", "--runs", str(entries))
    assert code == 0
    headings = [line.split(" ")[0] for line in out.splitlines() if "), ranked by final" in line]
    assert headings == [task for task in ot_bench.task_ids() if task.startswith("craft/")] and len(headings) > 2
    assert out.count("ours <- yours") == 1  # only make-stick has your runs
