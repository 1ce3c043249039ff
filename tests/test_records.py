"""Run records: a run directory becomes a valid record, folders of runs merge by task and method, malformed runs and
records are named (path and field) and skipped, and the curve's threshold and area figures."""

import copy
import json
import shutil

import pytest

from ot_bench import records
from ot_bench.cli import main
from ot_bench.evaluation import Protocol

FAST = {"eval_every": 1_000, "eval_episodes": 5, "gradient_steps": 2, "learn_every": 50, "memory_size": 2_000}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``ours`` on craft/make-stick, seeds 0 1 2 (a two-level hierarchy: no composed curve yet at this budget), and
    on craft/get-wood, seed 0 (a one-level hierarchy: its evaluations are the task's curve)."""
    root = tmp_path_factory.mktemp("runs")
    config = root / "fast.json"
    config.write_text(json.dumps(FAST))
    made = {}
    for task, seed in (
        ("craft/make-stick", 0),
        ("craft/make-stick", 1),
        ("craft/make-stick", 2),
        ("craft/get-wood", 0),
    ):
        out = root / task.replace("/", "-") / f"seed{seed}"
        argv = ["train", task, "--learner", "ours", "--budget", "2000", "--seed", str(seed)]
        assert main([*argv, "--out", str(out), "--config", str(config)]) == 0
        made[task, seed] = out
    return made


def copy_run(source, destination):
    shutil.copytree(source, destination)
    return destination


# -- one run directory ----------------------------------------------------------------------------


def test_a_run_directory_is_a_valid_learning_record(runs):
    record = records.from_run_directory(runs["craft/make-stick", 1])
    assert records.validate(record) is record
    assert record["format"] == "ot-bench-record" and record["format_version"] == 1
    assert record["task"] == "craft/make-stick" and record["env_id"] == "ot_bench/Craft-MakeStick-v0"
    assert record["method"] == "ours" and record["config"]["learner"] == "ours"
    assert record["config"]["hyperparameters"]["eval_every"] == 1000
    protocol = record["protocol"]
    assert protocol["kind"] == "learning" and protocol["budget"] == 2000
    assert protocol["episodes"] == 5 and protocol["eval_every"] == 1000 and protocol["threshold"] == 0.9
    (run,) = record["runs"]
    assert run["seed"] == 1 and run["status"] == "complete" and run["budget"] == 2000
    assert run["final"]["env_steps"] >= 2000 and run["final"]["episodes"] > 0
    assert run["commit"] and run["commit"] == record["code"]["commit"] and record["code"]["url"].startswith("https://")
    assert run["hardware"]["cpus"] and run["hardware"]["python"] and run["date"].startswith("20")
    assert run["runtime_s"] is not None and run["runtime_s"] >= 0
    # make-stick's root is learned with the get-wood template: its composed curve starts once every level is learned
    assert run["levels"] and {point["task"] for point in run["levels"]} <= {"make-stick", "get-wood"}
    assert [p["env_steps"] for p in run["levels"]] == sorted(p["env_steps"] for p in run["levels"])
    assert 0.0 <= run["auc"] <= 1.0


def test_a_runtime_that_covers_part_of_the_run_says_how_many_steps(runs, tmp_path):
    assert "runtime_steps" not in records.from_run_directory(runs["craft/get-wood", 0])["runs"][0]
    # A run resumed before ot-bench kept its time: metrics.json timed only the last half, and no timing.json.
    run = copy_run(runs["craft/get-wood", 0], tmp_path / "run")
    (run / "timing.json").unlink()
    metrics = json.loads((run / "metrics.json").read_text())
    del metrics["timed_steps"]
    metrics["steps_per_s"] = metrics["env_steps"] / 2 / metrics["wall_clock_s"]
    (run / "metrics.json").write_text(json.dumps(metrics))
    (figures,) = records.from_run_directory(run)["runs"]
    assert figures["runtime_s"] == metrics["wall_clock_s"]
    assert figures["runtime_steps"] == round(metrics["env_steps"] / 2)


def test_a_one_level_run_has_the_task_curve_in_order_with_its_figures(runs):
    record = records.from_run_directory(runs["craft/get-wood", 0])
    assert record["task"] == "craft/get-wood" and record["env_id"] == "ot_bench/Craft-GetWood-v0"
    (run,) = record["runs"]
    steps = [point["env_steps"] for point in run["curve"]]
    assert len(steps) >= 2 and steps == sorted(steps) and steps[0] >= 1000
    assert all(0.0 <= point["success"] <= 1.0 for point in run["curve"])
    last = run["curve"][-1]
    assert run["final"]["success"] == last["success"] and run["final"]["return"] == last["return"]
    assert run["auc"] is not None and 0.0 <= run["auc"] <= 1.0
    assert run["auc"] == records.curve_metrics(run["curve"], 0.9, 2000)["auc"]
    if run["steps_to_threshold"] is not None:
        assert run["steps_to_threshold"] in steps


# -- collect: folders of runs and records ---------------------------------------------------------


def test_collect_merges_seeds_into_one_record_per_task_and_method_sorted_by_seed(runs, tmp_path):
    folder = tmp_path / "mine"
    # walked in name order: seeds 2, 1 (run directories), then 0 (a record file)
    copy_run(runs["craft/make-stick", 2], folder / "a")
    copy_run(runs["craft/make-stick", 1], folder / "b")
    records.write(folder / "c.json", records.from_run_directory(runs["craft/make-stick", 0]))
    copy_run(runs["craft/get-wood", 0], folder / "d" / "wood")
    found, problems = records.collect([folder])
    assert problems == []
    by_task = {record["task"]: record for record in found}
    assert sorted(by_task) == ["craft/get-wood", "craft/make-stick"] and len(found) == 2
    stick = by_task["craft/make-stick"]
    assert [run["seed"] for run in stick["runs"]] == [0, 1, 2]
    assert stick["method"] == "ours" and stick["protocol"]["budget"] == 2000
    records.validate(stick)
    assert [run["seed"] for run in by_task["craft/get-wood"]["runs"]] == [0]


def test_collect_names_a_path_that_does_not_exist(tmp_path):
    found, problems = records.collect([tmp_path / "nowhere"])
    assert found == []
    (problem,) = problems
    assert problem.source == str(tmp_path / "nowhere") and problem.field == "(path)"


def _truncate(path, keep=0.6):
    text = path.read_text()
    path.write_text(text[: int(len(text) * keep)])


def truncated_config(run):
    _truncate(run / "config.json")
    return run / "config.json", "(file)"


def _drop(path, *keys):
    """``path``'s JSON without the field at ``keys``; returns the path and the field as RecordError names it."""
    data = json.loads(path.read_text())
    parent = data
    for key in keys[:-1]:
        parent = parent[key]
    del parent[keys[-1]]
    path.write_text(json.dumps(data))
    return path, "/".join(keys)


def config_without_seed(run):
    return _drop(run / "config.json", "seed")


def garbage_curve(run):
    (run / "curve.csv").write_text("this is,not a curve\n1,2\n")
    return run / "curve.csv", "rows"


def non_numeric_curve(run):
    path = run / "curve.csv"
    lines = path.read_text().splitlines()
    lines[1] = "many" + lines[1][lines[1].index(",") :]
    path.write_text("\n".join(lines) + "\n")
    return path, "rows"


def truncated_curve(run):  # cut in the middle of a row, as an interrupted copy leaves it
    path = run / "curve.csv"
    header, first, *_ = path.read_text().splitlines()
    path.write_text(f"{header}\n{first[: first.index(',', first.index(',') + 1) + 2]}")
    return path, "rows"


def hyperparameters_without_eval_every(run):
    return _drop(run / "config.json", "hyperparameters", "eval_every")


def metrics_without_budget(run):
    return _drop(run / "metrics.json", "budget")


def truncated_metrics(run):
    _truncate(run / "metrics.json")
    return run / "metrics.json", "(file)"


@pytest.mark.parametrize(
    "corrupt",
    [
        truncated_config,
        config_without_seed,
        garbage_curve,
        non_numeric_curve,
        truncated_metrics,
        truncated_curve,
        hyperparameters_without_eval_every,
        metrics_without_budget,
    ],
)
def test_a_malformed_run_directory_is_named_and_skipped_and_the_good_runs_returned(runs, tmp_path, corrupt):
    folder = tmp_path / "mine"
    copy_run(runs["craft/make-stick", 0], folder / "seed0")
    bad = copy_run(runs["craft/make-stick", 1], folder / "seed1")
    copy_run(runs["craft/make-stick", 2], folder / "seed2")
    path, field = corrupt(bad)
    found, problems = records.collect([folder])
    (problem,) = problems
    assert isinstance(problem, records.RecordError)
    assert problem.source == str(path) and problem.field == field and problem.reason
    assert str(path) in str(problem)
    (record,) = found
    assert [run["seed"] for run in record["runs"]] == [0, 2]


def test_a_corrupt_record_file_is_named_and_skipped(runs, tmp_path):
    folder = tmp_path / "records"
    copy_run(runs["craft/make-stick", 0], folder / "seed0")
    good = records.from_run_directory(runs["craft/make-stick", 1])
    records.write(folder / "seed1.json", good)
    text = (folder / "seed1.json").read_text()
    (folder / "seed1.json").write_text(text[: len(text) // 2])  # truncated
    wrong = copy.deepcopy(good)
    wrong["runs"][0]["seed"] = -1
    (folder / "z-negative.json").write_text(json.dumps(wrong))  # valid JSON, invalid record
    found, problems = records.collect([folder])
    assert [(p.source, p.field) for p in problems] == [
        (str(folder / "seed1.json"), "(file)"),
        (str(folder / "z-negative.json"), "runs/0/seed"),
    ]
    assert "not valid JSON" in problems[0].reason
    (record,) = found
    assert [run["seed"] for run in record["runs"]] == [0]
    with pytest.raises(records.RecordError) as error:
        records.load(folder / "seed1.json")
    assert error.value.source == str(folder / "seed1.json") and error.value.field == "(file)"
    with pytest.raises(records.RecordError, match="cannot read it"):
        records.load(folder / "missing.json")


# -- validate and write ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good(runs):
    return records.from_run_directory(runs["craft/get-wood", 0])


def without(record, key):
    record = copy.deepcopy(record)
    del record[key]
    return record


def changed(record, path, value):
    record = copy.deepcopy(record)
    *parents, last = path
    target = record
    for part in parents:
        target = target[part]
    target[last] = value
    return record


def repeated_seeds(record):
    record = copy.deepcopy(record)
    record["runs"] = [record["runs"][0], copy.deepcopy(record["runs"][0])]
    return record


def reversed_curve(record):
    record = copy.deepcopy(record)
    record["runs"][0]["curve"].reverse()
    return record


@pytest.mark.parametrize(
    ("make_bad", "field", "words"),
    [
        (lambda r: without(r, "method"), "method", "'method' is a required property"),
        (lambda r: without(r, "runs"), "runs", "'runs'"),
        (lambda r: changed(r, ["runs", 0, "seed"], "zero"), "runs/0/seed", "'zero' is not of type 'integer'"),
        (lambda r: changed(r, ["runs", 0, "auc"], "high"), "runs/0/auc", "'high'"),
        (lambda r: changed(r, ["protocol", "kind"], "vibes"), "protocol/kind", "'vibes'"),
        (lambda r: changed(r, ["runs", 0, "curve", 0, "success"], 1.5), "runs/0/curve/0/success", "1.5"),
        (lambda r: changed(r, ["runs"], []), "runs", "[]"),
        (lambda r: changed(r, ["surprise"], 1), "(the record)", "'surprise'"),
        (lambda r: changed(r, ["task"], "craft/get-nothing"), "task", "unknown task 'craft/get-nothing'"),
        (lambda r: changed(r, ["env_id"], "ot_bench/Craft-MakeStick-v0"), "env_id", "ot_bench/Craft-GetWood-v0"),
        (repeated_seeds, "runs", "seeds repeat: [0, 0]"),
        (reversed_curve, "runs/0/curve", "not in order"),
    ],
)
def test_validate_rejects_a_bad_record_naming_the_field(good, make_bad, field, words):
    bad = make_bad(good)
    with pytest.raises(records.RecordError) as error:
        records.validate(bad, "mine.json")
    assert error.value.source == "mine.json" and error.value.field == field
    assert words in error.value.reason and str(error.value).startswith(f"mine.json: {field}: ")
    records.validate(good)  # the fixture itself stays untouched and valid


def test_write_of_an_invalid_record_writes_nothing(good, tmp_path):
    path = tmp_path / "entry.json"
    with pytest.raises(records.RecordError):
        records.write(path, changed(good, ["runs", 0, "seed"], "zero"))
    assert list(tmp_path.iterdir()) == []  # no file, no temporary left behind
    records.write(path, good)
    assert records.load(path) == good
    before = path.read_text()
    with pytest.raises(records.RecordError):
        records.write(path, without(good, "env_id"))
    assert path.read_text() == before and [p.name for p in tmp_path.iterdir()] == ["entry.json"]


# -- the curve's figures --------------------------------------------------------------------------


def point(steps, episodes, success):
    return {"env_steps": steps, "episodes": episodes, "success": success, "return": success}


CURVE = [point(1000, 10, 0.2), point(3000, 25, 0.9), point(6000, 40, 0.5)]


def test_curve_metrics_steps_episodes_and_the_step_function_area():
    # 0 over [0, 1000), 0.2 over [1000, 3000), 0.9 over [3000, 6000), 0.5 from 6000 to the budget of 10000
    assert records.curve_metrics(CURVE, 0.9, 10_000) == {
        "steps_to_threshold": 3000,
        "episodes_to_threshold": 25,
        "auc": pytest.approx((0.2 * 2000 + 0.9 * 3000 + 0.5 * 4000) / 10_000),
    }
    assert records.curve_metrics(CURVE, 0.9, 10_000)["auc"] == 0.51
    # the first evaluation at or above the threshold counts, not a later or the best one
    assert records.curve_metrics(CURVE, 0.5, 10_000)["steps_to_threshold"] == 3000
    assert records.curve_metrics(CURVE, 0.1, 10_000)["episodes_to_threshold"] == 10
    never = records.curve_metrics(CURVE, 0.95, 10_000)
    assert never["steps_to_threshold"] is None and never["episodes_to_threshold"] is None
    # no budget: the area runs to the last evaluation
    assert records.curve_metrics(CURVE, 0.9, None)["auc"] == round((0.2 * 2000 + 0.9 * 3000) / 6000, 6)
    # evaluations past the budget add nothing
    assert records.curve_metrics(CURVE, 0.9, 2000)["auc"] == 0.1
    # a run solved at once and stopped keeps its success until the budget
    assert records.curve_metrics([point(0, 0, 1.0)], 0.9, 5000)["auc"] == 1.0
    assert records.curve_metrics([point(2500, 3, 1.0)], 0.9, 5000)["auc"] == 0.5
    assert records.curve_metrics([], 0.9, 5000) == {
        "steps_to_threshold": None,
        "episodes_to_threshold": None,
        "auc": 0.0,
    }
    assert records.curve_metrics([], 0.9, None)["auc"] is None


def test_finish_run_uses_the_runs_budget_and_a_policy_has_no_curve_figures():
    protocol = {"kind": "learning", "threshold": 0.9, "budget": 6000}
    run = {"seed": 0, "curve": CURVE, "budget": 10_000}
    assert records.finish_run(run, protocol)["auc"] == 0.51
    assert records.finish_run({**run, "budget": None}, protocol)["auc"] == round((400 + 2700) / 6000, 6)
    policy = records.finish_run(run, {"kind": "policy"})
    assert policy["auc"] is None and policy["steps_to_threshold"] is None and policy["episodes_to_threshold"] is None


# -- marl-eval export -----------------------------------------------------------------------------


def policy_record():
    protocol = Protocol(episodes=3, eval_every=5000, budget=300_000, threshold=0.9)
    record = records.new("craft/make-stick", "scripted", protocol, "policy", {"agent": "x:y"})
    episodes = [
        {"seed": 7, "status": "ok", "success": True, "return": 1.0, "steps": 12},
        {"seed": 8, "status": "crashed", "success": False, "return": 0.0, "steps": 3, "error": "boom"},
        {"seed": 9, "status": "ok", "success": True, "return": 0.5, "steps": 20},
    ]
    run = {
        "seed": 4, "status": "complete", "budget": None, "curve": [], "episodes": episodes,
        "final": {"success": 2 / 3, "return": 0.5, "env_steps": None, "episodes": None, "failed": 1},
        "commit": "abc", "hardware": {}, "runtime_s": 0.1, "date": "2026-01-01T00:00:00+00:00",
    }  # fmt: skip
    record["runs"] = [records.finish_run(run, record["protocol"])]
    return records.validate(record)


def test_to_marl_eval_nests_env_task_method_seed_and_steps(good):
    exported = records.to_marl_eval([good, policy_record()])
    assert sorted(exported) == ["craft"] and sorted(exported["craft"]) == ["get-wood", "make-stick"]
    seeds = exported["craft"]["get-wood"]["ours"]
    assert list(seeds) == ["seed_0"]
    curve = good["runs"][0]["curve"]
    seed = seeds["seed_0"]
    assert sorted(seed) == sorted([f"step_{i}" for i in range(len(curve))] + ["absolute_metrics"])
    for i, p in enumerate(curve):
        assert seed[f"step_{i}"] == {
            "step_count": p["env_steps"],
            "success_rate": [p["success"]],
            "return": [p["return"]],
        }
    final = good["runs"][0]["final"]
    assert seed["absolute_metrics"] == {"success_rate": [final["success"]], "return": [final["return"]]}
    # a policy's record keeps its last evaluation's episodes one by one, failed ones as 0 success
    scripted = exported["craft"]["make-stick"]["scripted"]["seed_4"]
    assert scripted == {"absolute_metrics": {"success_rate": [1.0, 0.0, 1.0], "return": [1.0, 0.0, 0.5]}}
    json.dumps(exported)  # plain JSON
