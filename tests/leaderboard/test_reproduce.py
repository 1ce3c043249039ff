"""`ot-bench reproduce`: the comparisons as data, trained into entries, and the generated results page."""

from pathlib import Path

from ot_bench import records
from ot_bench.cli import main
from ot_bench.leaderboard import board, reproduce
from ot_bench.registry import resolve
from ot_bench.sweep import grid


def test_every_suite_runs_learners_that_apply_to_its_world(tmp_path):
    suites = reproduce.suites()
    assert sorted(suites) == ["ci", "craft", "football", "football-agents", "stacking"]
    for suite in suites.values():
        cells, left_out = grid(suite.task_ids, suite.learners, range(suite.seeds), suite.budget, tmp_path)
        assert left_out == [] and len(cells) == len(suite.tasks) * len(suite.learners) * suite.seeds
        assert suite.cut and "  " not in suite.cut
        for learner, steps in suite.paper_budgets:  # a learner the paper ran longer than the suite does
            assert learner in suite.learners and steps > suite.budget_of(learner), (suite.name, learner)


def test_every_paper_figure_names_a_task_and_a_measure():
    suites = reproduce.suites()
    for figure in reproduce.figures():
        world, _ = resolve(figure["task"])
        assert figure["measure"] in ("episodes", "steps", "final", "levels", "none"), figure
        if figure["measure"] != "none":
            assert figure["method"] in suites[world.name].learners, figure


def test_the_ci_reference_is_the_ci_suites_entry():
    suite = reproduce.suites()["ci"]
    entry = records.load(Path(__file__).parents[2] / suite.entries / "craft" / "get-wood" / "ours.json")
    assert [run["seed"] for run in entry["runs"]] == list(range(suite.seeds))
    assert entry["notes"].startswith("ot-bench reproduce ci:") and entry["protocol"]["eval_every"] == 2000


def test_a_suite_is_trained_submitted_and_written_up(tmp_path):
    suite = reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 2, 1000, "A test's budget.")
    out, entries = tmp_path / "runs", tmp_path / "entries"
    results = reproduce.train(suite, out, jobs=2)
    assert [r.status for r in results] == ["trained", "trained"]
    written, waiting = reproduce.submit(suite, out, entries)
    assert written == [entries / "craft" / "get-wood" / "ours.json"] and waiting == []
    entry = records.load(written[0])
    assert [run["seed"] for run in entry["runs"]] == [0, 1] and "A test's budget." in entry["notes"]
    found, _ = records.collect([entries])
    page = reproduce.results_page(found, tmp_path / "page").read_text()
    assert "## Table 6 (Craft)" in page and "| `craft/make-bridge` | ours |" in page and "no entry yet" in page
    assert "\n## Compute\n" in page and "\n| craft | 0 | 0 | - | - | - | - | - |\n" in page  # get-wood is no suite's


def test_the_compute_section_sums_each_suite_s_runs_and_names_their_commits():
    def run(seconds: float, commit: str, cpus: int = 2) -> dict:
        return {"runtime_s": seconds, "commit": commit * 40, "hardware": {"cpus": cpus}}

    found = [
        {"task": "craft/make-bridge", "method": "ours", "runs": [run(3600, "a"), run(1800, "a")]},
        {"task": "craft/get-gold", "method": "ovi", "runs": [run(600, "b")]},
        {"task": "craft/get-gold", "method": "random", "runs": [run(10**6, "c")]},  # an anchor: no suite's learner
        {"task": "stacking/stack-3", "method": "hac", "runs": [run(7200, "d", 2), run(7200, "d", 16)]},
    ]
    rows = {line.split(" | ")[0]: line for line in reproduce._compute(found) if line.startswith("| ")}
    # 6,000 s of core time on 2 cores: 3,000 s, but no less than the longest run's 3,600 s
    assert rows["| craft"] == "| craft | 2 | 3 | aaaaaaa, bbbbbbb | 100 minutes | 60 minutes | 60 minutes | 2 cores |"
    assert rows["| stacking"] == "| stacking | 1 | 2 | ddddddd | 4.0 hours | 2.0 hours | - | 2, 16 cores |"
    assert rows["| football"] == "| football | 0 | 0 | - | - | - | - | - |"


def test_an_entry_s_notes_give_the_measured_speed_and_how_long_the_paper_s_budget_would_take(tmp_path):
    paper = (("ours", 10**9),)
    suite = reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 1, 1000, "Cut.", paper_budgets=paper)
    reproduce.train(suite, tmp_path / "runs")
    written, _ = reproduce.submit(suite, tmp_path / "runs", tmp_path / "entries")
    entry = records.load(written[0])
    (run,) = entry["runs"]
    rate = run["final"]["env_steps"] / run["runtime_s"]
    assert f"Cut. Measured in these runs: {rate:,.0f} steps/s, " in entry["notes"]
    assert "the paper's 1,000,000,000 steps would take" in entry["notes"]
    assert "these runs' 1,000 are 0.0001% of them." in entry["notes"]


def test_unfinished_runs_are_not_submitted(tmp_path):
    suite = reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 3, 1000, "cut")
    reproduce.train(reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 1, 1000, "cut"), tmp_path / "runs")
    written, waiting = reproduce.submit(suite, tmp_path / "runs", tmp_path / "entries")
    assert written == [] and waiting == ["craft/get-wood ours: 1 of 3 runs finished at 1,000 steps"]


def test_runs_finished_below_a_raised_budget_wait_for_it(tmp_path):
    short = reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 1, 1000, "cut")
    reproduce.train(short, tmp_path / "runs")
    raised = reproduce.Suite("test", "craft", ("get-wood",), ("ours",), 1, 2000, "cut")
    written, waiting = reproduce.submit(raised, tmp_path / "runs", tmp_path / "entries")
    assert written == [] and waiting == ["craft/get-wood ours: 0 of 1 runs finished at 2,000 steps"]


def test_an_unknown_world_is_one_line_and_exit_code_2(capsys):
    assert main(["reproduce", "chess"]) == 2
    err = capsys.readouterr().err
    assert "unknown suite 'chess'; valid: craft, stacking, football, football-agents, ci, anchors, all" in err
    assert len(err.splitlines()) == 1


def test_a_learner_may_have_its_own_budget(tmp_path):
    suite = reproduce.Suite("test", "craft", ("get-wood",), ("ours", "flat-dqn"), 1, 1000, "cut", (("flat-dqn", 500),))
    cells, _ = grid(suite.task_ids, suite.learners, [0], suite.budget, tmp_path)
    assert [suite.budget_of(cell.learner) for cell in cells] == [1000, 500]
    assert reproduce.suites()["football"].budget_of("flat-dqn") < reproduce.suites()["football"].budget


def test_a_learner_may_have_its_own_budget_on_one_task(tmp_path, monkeypatch):
    suite = reproduce.Suite("test", "craft", ("get-wood", "make-stick"), ("ours",), 1, 1000, "cut",
                            task_budgets=(("make-stick", "ours", 1500),))  # fmt: skip
    assert [suite.budget_of("ours", task) for task in suite.tasks] == [1000, 1500]
    trained = []
    monkeypatch.setattr(reproduce, "sweep", lambda cells, **_: trained.extend(cells) or [])
    reproduce.train(suite, tmp_path)
    assert [(cell.task, cell.budget) for cell in trained] == [("craft/get-wood", 1000), ("craft/make-stick", 1500)]
    stacking = reproduce.suites()["stacking"]
    assert stacking.budget_of("hac", "stack-3") == 6_700_000 > stacking.budget_of("hac", "stack-4")


def test_a_figure_met_by_some_seeds_shows_the_final_metric_beside_the_median():
    entry = records.load(board.ENTRIES / "stacking" / "stack-3" / "ours.json")
    cell = reproduce._measured({"measure": "steps"}, entry)
    summary = board.summary(entry)
    assert f"(median, {summary['reached']} seeds reached); final success rate " in cell
    assert board.format_interval(summary["final"], summary["final_low"], summary["final_high"]) in cell


def test_a_figure_lists_each_seed_s_final_metric_in_seed_order():
    entry = records.load(board.ENTRIES / "stacking" / "stack-3" / "ours.json")
    entry["runs"] = entry["runs"][::-1]  # the order of the file is not the seeds'
    cell = reproduce._measured({"measure": "final"}, entry)
    runs = sorted(entry["runs"], key=lambda run: run["seed"])
    seeds = ", ".join(str(run["seed"]) for run in runs)
    assert cell.endswith(f"; seeds {seeds}: " + ", ".join(f"{run['final']['success']:.2f}" for run in runs))


def test_the_anchors_cover_every_task_of_every_world_a_suite_compares():
    anchors = reproduce.anchors()
    assert dict(anchors.agents) == {board.FLOOR: "ot_bench.agents:random_agent",
                                    board.CEILING: "ot_bench.agents:scripted_expert"}  # fmt: skip
    compared = {task for suite in reproduce.suites().values() for task in suite.task_ids}
    assert compared - {"craft/get-wood"} <= set(anchors.task_ids)  # (get wood is the CI suite's, craft's too)
    assert "craft/get-wood" in anchors.task_ids and "football/academy-corner" in anchors.task_ids


def test_reproduce_anchors_evaluates_submits_and_resumes(tmp_path, monkeypatch, capsys):
    """`ot-bench reproduce anchors`: each agent on each task on the protocol, as that task's entry; a second call
    keeps the finished records; with --no-train only finished records are submitted."""
    data = tmp_path / "reproduce.toml"
    suites = Path(reproduce.SUITES_FILE).read_text()
    tasks = 'tasks = ["craft/get-wood", "stacking/stack-1"]\n'
    data.write_text(suites.replace("seeds = 1\n\n# The CI regression check", f"seeds = 1\n{tasks}\n# The CI"))
    monkeypatch.setattr(reproduce, "SUITES_FILE", data)
    out, entries, page = tmp_path / "runs", tmp_path / "entries", tmp_path / "page"
    arguments = ["reproduce", "anchors", "--out", str(out), "--to", str(entries), "--page", str(page)]
    assert main(arguments) == 0
    written = sorted(path.relative_to(entries).as_posix() for path in entries.rglob("*.json"))
    assert written == ["craft/get-wood/random.json", "craft/get-wood/scripted-expert.json",
                       "stacking/stack-1/random.json", "stacking/stack-1/scripted-expert.json"]  # fmt: skip
    expert = records.load(entries / "craft" / "get-wood" / "scripted-expert.json")
    assert expert["protocol"]["kind"] == "policy" and expert["config"] == {"agent": "ot_bench.agents:scripted_expert"}
    assert expert["runs"][0]["final"]["success"] > records.load(entries / "craft/get-wood/random.json")["runs"][0][
        "final"]["success"]  # fmt: skip
    assert "ot-bench reproduce anchors" in expert["notes"]
    capsys.readouterr()
    record = out / "anchors" / "craft-get-wood" / "random.json"
    before = record.stat().st_mtime_ns
    assert main(arguments) == 0 and record.stat().st_mtime_ns == before  # finished: kept, not played again
    assert "already in" in capsys.readouterr().out
    record.unlink()
    (entries / "craft" / "get-wood" / "random.json").unlink()
    assert main([*arguments, "--no-train"]) == 0
    assert not (entries / "craft" / "get-wood" / "random.json").exists()  # nothing finished to submit


def test_the_page_has_a_multi_agent_section_with_every_method_per_task(tmp_path):
    shipped, _ = records.collect([Path(__file__).parents[2] / "leaderboard" / "entries" / "football"])
    task = "football/academy-3-vs-1-with-keeper-agents"
    # the floor and ceiling only: the learners' cells must then read "-"
    found = [entry for entry in shipped if entry["task"] == task and entry["method"] in ("random", "scripted-expert")]
    page = reproduce.results_page(found, tmp_path).read_text()
    section = page.split("## Multi-agent tasks (`ot-bench reproduce football-agents`)")[1].split("\n## ")[0]
    assert "| task | agents | metric | random | scripted-expert | ours | ovi | ippo | mappo |" in section
    expert = board.summary(next(entry for entry in found if entry["method"] == "scripted-expert"))
    expected = board.format_interval(expert["final"], expert["final_low"], expert["final_high"])
    row = next(line for line in section.splitlines() if line.startswith(f"| `{task}` |"))
    assert row.startswith(f"| `{task}` | 3 | success rate |") and f"| {expected} |" in row
    assert row.endswith("| - | - | - | - |")  # no learner's entry given
    assert "cells (every count among its tasks): random 200, scripted-expert 200." in section  # the protocol's
    assert "arXiv:2103.01955" in section and section.count("\n| `football/") == 9


def test_a_level_figure_gives_each_level_as_the_runs_evaluated_it():
    def point(task: str, steps: int, success: float | None) -> dict:
        return {"task": task, "env_steps": steps, "success": success, "episodes": 0, "level": 0, "train_success": 0}

    runs = [  # get gold's hierarchy: get gold; make bridge; get iron, get wood
        {"levels": [point("get-iron", 5000, 0.5), point("get-iron", 10000, 0.9), point("get-wood", 15000, 0.95),
                    point("make-bridge", 20000, 0.4), point("make-bridge", 25000, 0.6)]},
        {"levels": [point("get-iron", 5000, None), point("get-iron", 30000, 0.93), point("get-wood", 40000, 0.7)]},
        {"levels": []},
    ]  # fmt: skip
    entry = {"task": "craft/get-gold", "protocol": {"threshold": 0.9}, "runs": runs}
    assert reproduce._levels(entry) == (
        "get-gold (level 1) not begun; make-bridge (level 2) 0.9 on 0 of 3 seeds, best 0.60 on 1, not begun on 2; "
        "get-iron (level 3) 0.9 on 2 of 3 seeds (median: at step 20,000, 15,000 steps after its first evaluation), "
        "not begun on 1; get-wood (level 3) 0.9 on 1 of 3 seeds (median: at step 15,000, 0 steps after its first "
        "evaluation), best 0.70 on 1, not begun on 1"
    )
