"""The leaderboard across tasks: normalized scores (0 at the random agent's entry, 1 at the scripted expert's),
rliable's aggregates of them per world and for the suite, worked by hand on made-up records, and
`ot-bench leaderboard --aggregate` run through its entry point."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ot_bench import records, stats
from ot_bench.leaderboard import aggregate, board
from ot_bench.registry import resolve
from ot_bench.testing import learning_record, policy_record

CRAFT = aggregate.tasks_of("craft")
OT_BENCH = Path(sys.executable).with_name("ot-bench")  # the console script of this environment


def scale(task, floor, ceiling):
    """The shipped random and scripted-expert entries of ``task``, at ``floor`` and ``ceiling``."""
    return [policy_record(task, board.FLOOR, [floor], board.SHIPPED), policy_record(task, board.CEILING, [ceiling],
            board.SHIPPED)]  # fmt: skip


def finals(task, method, scores, source=board.SHIPPED, budget=300_000):
    """A learning record whose runs end at ``scores`` (each run: one evaluation, at the budget)."""
    return learning_record(task, method, [[(budget, score)] for score in scores], budget, source)


# random 0.2 and expert 1.0 on craft's four tasks: a final 0.2 is 0, 0.6 is 0.5, 1.0 is 1
A = dict(zip(CRAFT, ([0.6, 1.0], [0.2, 0.6], [1.0, 1.0], [0.2, 0.6]), strict=True))  # normalized 0.5 1 | 0 0.5 | ...


def made_up():
    found = [entry for task in CRAFT for entry in scale(task, 0.2, 1.0)]
    found += [finals(task, "a", A[task]) for task in CRAFT]
    found += [policy_record(task, "b", [0.6], board.YOURS) for task in CRAFT]  # 0.5 on every task
    found += [finals(task, "c", [1.0, 1.0]) for task in CRAFT[:2]]  # two tasks only
    return found


def test_normalized_scores_run_from_the_random_agents_entry_to_the_scripted_experts():
    normalize = board.normalization(made_up(), "craft/get-gold")
    assert (normalize.floor, normalize.ceiling) == (0.2, 1.0) and normalize(0.6) == pytest.approx(0.5)
    goals = board.normalization(scale("football/easy", -4.0, 6.0), "football/easy")  # the goal difference
    assert goals(1.0) == pytest.approx(0.5) and goals(-6.0) == pytest.approx(-0.2)
    with pytest.raises(board.NotNormalizable, match="has no random entry at ot_bench/Craft-GetGold-v0"):
        board.normalization(scale("craft/get-gold", 0.2, 1.0)[1:], "craft/get-gold")
    with pytest.raises(board.NotNormalizable, match="does not score above the random agent"):
        board.normalization(scale("craft/get-gold", 0.5, 0.5), "craft/get-gold")
    # the scale is the shipped entries': a user's "random" does not move it
    mine = [{**entry, "source": board.YOURS} for entry in scale("craft/get-gold", 0.9, 1.0)]
    assert board.normalization(mine + made_up(), "craft/get-gold").floor == 0.2


def test_the_per_task_table_has_each_methods_normalized_score_with_its_interval():
    shipped, _ = board.entries()
    for task in ("craft/make-bridge", "stacking/stack-3"):
        frame = board.table(shipped, task)
        random, expert = (frame[frame["method"] == m]["final"].item() for m in (board.FLOOR, board.CEILING))
        ours = frame[frame["method"] == "ours"].iloc[0]
        for key in ("", "_low", "_high"):
            assert ours[f"normalized{key}"] == pytest.approx((ours[f"final{key}"] - random) / (expert - random))
        assert list(frame[frame["method"].isin([board.FLOOR, board.CEILING])]["normalized"]) == [1.0, 0.0]


def test_an_aggregate_is_rliables_metrics_of_the_normalized_scores_worked_by_hand():
    result = aggregate.aggregate(made_up(), "craft")
    a, b = result.aggregated
    assert (a.method, b.method, b.source) == ("a", "b", board.YOURS)
    # a's pooled scores: 0 0 0.5 0.5 0.5 1 1 1; task means 0.75 0.25 1 0.25
    assert a.iqm[0] == pytest.approx(0.625) and a.mean[0] == pytest.approx(0.5625)
    assert a.median[0] == pytest.approx(0.5) and a.gap[0] == pytest.approx(3.5 / 8)
    assert b.iqm == pytest.approx((0.5, 0.5, 0.5)) and b.gap == pytest.approx((0.5, 0.5, 0.5))  # one run a task
    strata = [(np.asarray(A[task]) - 0.2) / 0.8 for task in CRAFT]
    assert a.iqm == stats.bootstrap_ci([strata], stats.aggregate_iqm, aggregate.REPS)
    # P(a > b) per task: 0.5 and 1 against 0.5 (3/4), 0 and 0.5 (1/4), 1 and 1 (1), 0 and 0.5 (1/4)
    p, low, high = result.improvement[("a", "b (yours)")]
    assert p == pytest.approx(2.25 / 4) and low <= p <= high
    assert result.improvement[("b (yours)", "a")] == pytest.approx((1 - p, 1 - high, 1 - low))
    assert result.methods[-1].method == "c" and not result.methods[-1].aggregated
    assert list(result.methods[-1].lacks) == list(CRAFT[2:])
    assert aggregate.text(aggregate.aggregate(made_up(), "craft")) == aggregate.text(result)  # seeded


def test_the_text_names_the_metrics_marks_your_rows_and_lists_what_a_method_lacks():
    text = aggregate.text(aggregate.aggregate(made_up(), "craft"))
    assert "IQM [95% CI]" in text and "optimality gap [95% CI]" in text and "probability of improvement" in text
    (mine,) = [line for line in text.splitlines() if "<- yours" in line]
    assert mine.split()[:2] == ["2", "b"] and "0.50 [0.50, 0.50]" in mine
    (c,) = [line for line in text.splitlines() if line.split()[:2] == ["-", "c"]]
    assert c.rstrip().endswith("craft/make-axe, craft/get-gem") and " 2/4 " in c
    (row,) = [line for line in text.splitlines() if line.lstrip().startswith("b (yours) ")]
    assert row.split()[2] == "0.44"  # P(b > a) = 1 - 0.5625; P(b > b) is "-"


def test_a_comparison_whose_every_task_a_method_lacks_is_named_as_the_comparison():
    agents = ["football/easy-11-agents", "football/hard-11-agents"]
    tasks = ["craft/make-bridge", "craft/get-gold", "stacking/stack-3", "football/easy", "football/hard", *agents]
    groups = aggregate.comparison_groups(tasks)
    hac = aggregate.Method("hac", board.SHIPPED, lacks=dict.fromkeys([*tasks[:2], *tasks[3:]], ""))
    expected = "craft (all 2 tasks), football (all 2 tasks), football-agents (all 2 tasks)"
    assert aggregate.lacking(hac, groups) == expected
    flat = aggregate.Method("flat-dqn", board.SHIPPED, lacks={"stacking/stack-3": "", **dict.fromkeys(agents, "")})
    assert aggregate.lacking(flat, groups) == "stacking/stack-3, football-agents (all 2 tasks)"
    old = aggregate.Method("ours", board.SHIPPED, lacks={"football/easy": "runs of v0 only", "football/hard": ""})
    assert aggregate.lacking(old, groups) == "football/easy (runs of v0 only), football/hard"  # two reasons: each task
    v0 = dict.fromkeys(["football/easy", "football/hard"], "runs of v0 only")
    older = aggregate.Method("ovi", board.SHIPPED, lacks=v0)
    assert aggregate.lacking(older, groups) == "football (all 2 tasks, runs of v0 only)"
    one = aggregate.Method("x", board.SHIPPED, lacks={"stacking/stack-3": ""})
    assert aggregate.lacking(one, groups) == "stacking/stack-3"  # a world of one task keeps its task's name
    assert aggregate.lacking(aggregate.Method("y", board.SHIPPED), groups) == "-"


def test_runs_of_an_older_version_and_a_scale_that_cannot_be_made_are_lacks_with_their_reason():
    found = [entry for task in aggregate.tasks_of("football") for entry in scale(task, -4.0, 6.0)]
    old = finals("football/easy", "ours", [5.0, 6.0], budget=2_100_000)
    found += [{**old, "env_id": "ot_bench/FootballTeam-Easy-v0"}]
    found += [finals(task, "ours", [1.0, 2.0], budget=2_100_000) for task in aggregate.tasks_of("football")[1:]]
    result = aggregate.aggregate(found, "football")
    (ours,) = result.methods
    assert not ours.aggregated and ours.lacks == {"football/easy": "runs of v0 only"}
    assert "football/easy (runs of v0 only)" in aggregate.text(result)
    flat = [e for e in found if not (e["task"] == "football/hard" and e["method"] == board.CEILING)]
    flat += [policy_record("football/hard", board.CEILING, [-4.0], board.SHIPPED)]
    result = aggregate.aggregate(flat, "football")
    assert result.methods[0].lacks["football/hard"] == "cannot be normalized"
    assert "football/hard: football/hard: the scripted expert (-4) does not score above" in aggregate.text(result)


def test_two_records_of_one_method_on_one_task_are_refused():
    found = [*made_up(), {**policy_record(CRAFT[0], "b", [0.4], board.YOURS), "config": {"agent": "other"}}]
    with pytest.raises(ValueError, match=r"b \(yours\) has 2 records on craft/make-bridge .* its own method name"):
        aggregate.aggregate(found, "craft")


def curves_everywhere():
    """A learner on every task of the suite, its runs at half of each task's scale after half of its budget and at
    the top at the end; the shipped scales (success 0 to 1, goal difference -4 to 6)."""
    found = []
    for task in aggregate.tasks_of("all"):
        world, name = resolve(task)
        budget = world.protocol_of(name).budget
        floor, ceiling = (0.0, 1.0) if world.protocol_of(name).metric == "success" else (-4.0, 6.0)
        found += scale(task, floor, ceiling)
        half = floor + (ceiling - floor) / 2
        found.append(learning_record(task, "l", [[(budget // 2, half), (budget, ceiling)]] * 2, budget))
    return found


def test_sample_efficiency_curves_run_along_steps_in_a_world_and_along_the_budget_in_the_suite():
    found = curves_everywhere()
    craft, suite = aggregate.aggregate(found, "craft"), aggregate.aggregate(found, "all")
    assert craft.along == "environment steps" and suite.along == "fraction of the task's learning budget"
    for result, end in ((craft, 300_000), (suite, 1.0)):
        (learner,) = result.aggregated
        x, centre, low, high = learner.curve
        assert x[-1] == end and centre[-1] == learner.iqm[0] == 1.0  # the curve ends at the final scores
        at_half = np.searchsorted(x, end / 2)
        assert centre[at_half - 1] == 0.0 and centre[at_half] == pytest.approx(0.5)  # no agent before: 0
        assert np.all(low <= centre) and np.all(centre <= high)
    # football's goal difference before a run's first evaluation is the random agent's: normalized 0, not 0.4
    football = aggregate.aggregate(found, "football").aggregated[0]
    assert football.curve[1][0] == 0.0


def test_a_profile_is_the_fraction_of_runs_above_each_tau():
    result = aggregate.aggregate(made_up(), "craft")
    a = result.aggregated[0]
    at = {tau: value for tau, value in zip(result.taus, a.profile[0], strict=True)}
    assert at[result.taus[0]] == 6 / 8 and at[1.0] == 0.0  # min(0, scores) = 0: two of a's runs are not above it
    assert result.taus[0] == 0.0 and result.taus[-1] == 1.0


# -- the command line, through its entry point ------------------------------------------------------


def ot_bench(*argv, cwd):
    return subprocess.run([str(OT_BENCH), *argv], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def my_runs(tmp_path_factory):
    """Records of a method of the user's ("mine") on craft's four tasks, beside the shipped entries."""
    folder = tmp_path_factory.mktemp("mine")
    for task in CRAFT:
        record = finals(task, "mine", [0.5, 0.7, 0.9], source=None)
        records.write(folder / f"{task.replace('/', '-')}.json", record)
    return folder


def test_the_command_prints_the_aggregate_with_your_rows_marked(my_runs, tmp_path):
    result = ot_bench("leaderboard", "--aggregate", "craft", "--runs", str(my_runs), cwd=tmp_path)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    out = result.stdout
    assert out.startswith("craft across 4 tasks (craft/make-bridge, craft/get-gold, craft/make-axe, craft/get-gem)")
    assert "IQM [95% CI]" in out and "optimality gap [95% CI]" in out and "probability of improvement" in out
    (mine,) = [line for line in out.splitlines() if "mine <- yours" in line]
    assert " 4/4 " in mine and " 12 " in mine
    shipped, _ = board.entries([my_runs])
    expected = aggregate.aggregate(shipped, "craft")
    ours = next(m for m in expected.aggregated if m.method == "ours")
    assert board.format_interval(*ours.iqm) in out
    (row,) = [line for line in out.splitlines() if line.lstrip().startswith("mine (yours) ")]
    columns = [m.label for m in expected.aggregated]
    cells = re.findall(r"-?\d\.\d\d \[-?\d\.\d\d, -?\d\.\d\d\]|(?<!\S)-(?!\S)", row.split("mine (yours)")[1])
    over_ours = board.format_interval(*expected.improvement[("mine (yours)", "ours")])
    assert len(cells) == len(columns) and cells[columns.index("ours")] == over_ours  # P(mine > ours) [95% CI]


def test_the_command_shows_every_world_then_the_suite_and_writes_the_site(my_runs, tmp_path):
    result = ot_bench("leaderboard", "--aggregate", "all", "--runs", str(my_runs), "--html", "site", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    headings = [line.split(" across ")[0] for line in result.stdout.splitlines() if " across " in line]
    assert headings == ["craft", "stacking", "football", "football-agents", "the whole suite"]
    page = (tmp_path / "site" / "index.html").read_text()
    for name in ("craft", "stacking", "football", "football-agents", "all"):
        assert f'<section id="aggregate-{name}">' in page
    for image in ("aggregate-craft-profiles.png", "aggregate-craft-curves.png", "aggregate-stacking-profiles.png"):
        assert f'src="plots/{image}"' in page and (tmp_path / "site" / "plots" / image).is_file()
    assert '<tr class="yours">' in page and "craft-make-bridge.png" in page  # the tasks' own sections follow


def test_a_bad_aggregate_is_one_line_and_exit_code_2(tmp_path):
    result = ot_bench("leaderboard", "--aggregate", "chess", cwd=tmp_path)
    assert result.returncode == 2 and result.stdout == ""
    assert (
        result.stderr.strip()
        == "ot-bench: error: unknown aggregate 'chess'; valid: craft, stacking, football, football-agents, all"
    )
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "ot-bench-record"}))
    result = ot_bench("leaderboard", "--aggregate", "craft", "--runs", str(bad), cwd=tmp_path)
    assert result.returncode == 0 and f"skipped {bad}" in result.stderr  # a bad record is named and skipped
