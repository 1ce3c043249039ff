"""Run records: one method on one task, seed by seed, in a versioned JSON format (``record.schema.json``).

A record is what ``ot-bench evaluate`` writes, what ``ot-bench submit`` makes
of run directories, what a leaderboard entry is and what ``ot-bench regress``
compares.  It holds the task and its env id with version, the suite version,
the method with its code link and commit, the protocol it was measured under,
the method's config and, per seed, the curve (the task's evaluations along
training), the final metrics, the steps and episodes to the task's threshold,
the area under the curve, the commit, hardware, runtime and date of the run.
:func:`to_marl_eval` exports records to marl-eval's JSON.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from . import __url__, __version__
from .evaluation import Protocol
from .io import write_json
from .registry import UnknownNameError, World, resolve

FORMAT, FORMAT_VERSION = "ot-bench-record", 1
SCHEMA_FILE = Path(__file__).with_name("record.schema.json")
DERIVED = ("steps_to_threshold", "episodes_to_threshold", "auc")  # computed from a run's curve by finish_run


class RecordError(ValueError):
    """A malformed run, run directory or record: where, which field, and what is wrong with it."""

    def __init__(self, source: str | os.PathLike, field: str, reason: str) -> None:
        self.source, self.field, self.reason = str(source), field, reason
        super().__init__(f"{source}: {field}: {reason}")


@cache
def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_FILE.read_text())


@cache
def _validator() -> Any:
    import jsonschema

    return jsonschema.Draft202012Validator(schema())


def split_version(env_id: str) -> tuple[str, int]:
    """``"ot_bench/FootballTeam-Easy-v1"`` -> ``("ot_bench/FootballTeam-Easy", 1)``."""
    base, _, version = env_id.rpartition("-v")
    return base, int(version) if version.isdigit() else -1


def is_current(record: dict[str, Any]) -> bool:
    """Whether the record's runs are of the task's current env version (an older game is not comparable)."""
    world, task = resolve(record["task"])
    return record["env_id"] == world.env_id(task)


def validate(record: Any, source: str | os.PathLike = "record") -> dict[str, Any]:
    """``record`` if it follows the schema and names a known task by its env id; else :class:`RecordError`."""
    import jsonschema

    error = jsonschema.exceptions.best_match(_validator().iter_errors(record))
    if error is not None:
        path = [str(part) for part in error.absolute_path]
        if error.validator == "required":  # name the missing field itself
            path += [next(f for f in error.validator_value if f not in error.instance)]
        raise RecordError(source, "/".join(path) or "(the record)", error.message)
    try:
        world, task = resolve(record["task"])
    except UnknownNameError as unknown:
        raise RecordError(source, "task", str(unknown)) from None
    current = world.env_id(task)
    base, version = split_version(record["env_id"])
    if base != split_version(current)[0] or version > split_version(current)[1]:
        raise RecordError(source, "env_id", f"{record['task']} is {current!r} (or an earlier version), "
                                            f"not {record['env_id']!r}")  # fmt: skip
    seeds = [run["seed"] for run in record["runs"]]
    if len(set(seeds)) != len(seeds):
        raise RecordError(source, "runs", f"seeds repeat: {sorted(seeds)}")
    for index, run in enumerate(record["runs"]):
        steps = [point["env_steps"] for point in run["curve"]]
        if steps != sorted(steps):
            raise RecordError(source, f"runs/{index}/curve", "points are not in order of env_steps")
    return record


def load(path: str | os.PathLike) -> dict[str, Any]:
    """A record file, validated."""
    return validate(_read_json(Path(path)), path)


def write(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Validate ``record`` and write it atomically: a rejected record writes nothing."""
    write_json(path, validate(record, path))


def new(
    task: str,
    method: str,
    protocol: Protocol,
    kind: str,
    config: dict[str, Any],
    code: dict[str, str] | None = None,
    description: str = "",
    notes: str = "",
) -> dict[str, Any]:
    """A record with no runs yet."""
    world, name = resolve(task)
    record = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "task": task,
        "env_id": world.env_id(name),
        "suite_version": __version__,
        "method": method,
        "code": code or {"url": "", "commit": ""},
        "protocol": {"kind": kind, **protocol.to_dict()},
        "config": config,
        "runs": [],
    }
    if kind == "policy":
        record["protocol"].update(eval_every=None, budget=None)
    record.update({key: text for key, text in (("description", description), ("notes", notes)) if text})
    return record


def curve_metrics(curve: Sequence[dict[str, Any]], threshold: float, budget: int | None) -> dict[str, Any]:
    """The steps and episodes at the first evaluation at or above ``threshold``, and the area under the curve:
    success averaged over ``budget`` steps, each evaluation holding until the next, 0 before the first, the last
    until the budget (a run that stops once solved keeps its success)."""
    reached = next((point for point in curve if point["success"] >= threshold), None)
    horizon = budget or (curve[-1]["env_steps"] if curve else 0)
    area = 0.0
    ends = [point["env_steps"] for point in curve[1:]] + [horizon] if curve else []
    for point, end in zip(curve, ends, strict=True):
        area += point["success"] * max(0, min(end, horizon) - point["env_steps"])
    return {
        "steps_to_threshold": None if reached is None else reached["env_steps"],
        "episodes_to_threshold": None if reached is None else reached["episodes"],
        "auc": round(area / horizon, 6) if horizon else None,
    }


def horizon(run: dict[str, Any], protocol: dict[str, Any]) -> int:
    """Where a run's curve ends: its budget, or its last evaluation where that came later (a learner finishes the
    episode or rollout it is in, so its final evaluation can fall a little past the budget)."""
    last = run["curve"][-1]["env_steps"] if run["curve"] else 0
    return max(int(run.get("budget") or protocol.get("budget") or 0), last)


def step_values(runs: Sequence[dict[str, Any]], steps: Any, metric: str = "success", before: float = 0.0) -> np.ndarray:
    """Each run's ``metric`` at each of ``steps``, shape (runs, steps), as :func:`curve_metrics` reads a curve:
    an evaluation holds until the next, the last until the end, ``before`` (0) before the first."""
    steps = np.asarray(steps, dtype=float)
    out = np.full((len(runs), len(steps)), float(before))
    for i, run in enumerate(runs):
        if not run["curve"]:
            continue
        at = np.array([point["env_steps"] for point in run["curve"]], dtype=float)
        values = np.array([point[metric] for point in run["curve"]], dtype=float)
        last = np.searchsorted(at, steps, side="right") - 1
        out[i] = np.where(last >= 0, values[np.maximum(last, 0)], before)
    return out


def finish_run(run: dict[str, Any], protocol: dict[str, Any]) -> dict[str, Any]:
    """``run`` with its curve's threshold and area figures (a policy's run has none)."""
    if protocol["kind"] == "policy":
        return {**run, "steps_to_threshold": None, "episodes_to_threshold": None, "auc": None}
    return {**run, **curve_metrics(run["curve"], protocol["threshold"], run.get("budget") or protocol["budget"])}


def add_runs(record: dict[str, Any], runs: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """``record`` with ``runs`` added; a run replaces the record's run of the same seed."""
    by_seed = {run["seed"]: run for run in record["runs"]}
    by_seed.update({run["seed"]: run for run in runs})
    return {**record, "runs": [by_seed[seed] for seed in sorted(by_seed)]}


# -- run directories (ot-bench train) ------------------------------------------------------------


def from_run_directory(path: str | os.PathLike) -> dict[str, Any]:
    """The record of one ``ot-bench train`` run directory (one run)."""
    from .runs import RunDirectory, timed_steps

    run_dir = RunDirectory(Path(path))
    config = _read_json(run_dir.path / "config.json", CONFIG_FIELDS)
    settings = config["hyperparameters"]
    _require(settings, ("eval_episodes", "eval_every"), run_dir.path / "config.json", "hyperparameters/")
    metrics_file = run_dir.path / "metrics.json"
    metrics = _read_json(metrics_file, METRICS_FIELDS) if metrics_file.exists() else None
    try:
        world, name = resolve(config["task"])
    except UnknownNameError as error:
        raise RecordError(run_dir.path / "config.json", "task", str(error)) from None
    try:
        rows = run_dir.curve()
    except (OSError, ValueError) as error:
        raise RecordError(run_dir.path / "curve.csv", "(file)", f"cannot read it: {error}") from None
    protocol = Protocol(
        **{
            **world.protocol_of(name).to_dict(),
            "episodes": settings["eval_episodes"],
            "eval_every": settings["eval_every"],
        }
    )
    budget = metrics["budget"] if metrics else None
    commit = config["git_commit"]
    record = new(
        config["task"],
        config["learner"],
        protocol,
        "learning",
        {"learner": config["learner"], "hyperparameters": settings},
        code={"url": f"{__url__}/tree/{commit.removesuffix('-dirty')}/baselines", "commit": commit},
    )
    record["protocol"].update(budget=budget, eval_epsilon=settings.get("eval_epsilon", 0.0))
    try:
        curve, levels = _curves(rows, world, name)
    except (KeyError, TypeError, ValueError) as error:  # a row cut short reads as None fields
        raise RecordError(run_dir.path / "curve.csv", "rows", f"malformed (truncated?): {error!r}") from None
    last = curve[-1] if curve else {"success": 0.0, "return": None}
    run = {
        "seed": config["seed"],
        "status": "complete" if metrics else "incomplete",  # train writes metrics.json once learn returns
        "budget": budget,
        "curve": curve,
        "final": {
            "success": last["success"],
            "return": last["return"],
            "env_steps": metrics["env_steps"] if metrics else (int(rows[-1]["env_steps"]) if rows else 0),
            "episodes": metrics["episodes"] if metrics else (int(rows[-1]["episodes"]) if rows else 0),
        },
        "commit": config["git_commit"],
        "hardware": config["hardware"],
        "runtime_s": metrics.get("wall_clock_s") if metrics else None,
        "date": config["started"],
    }
    if levels:
        run["levels"] = levels
    # Older runs give the timed steps as their rate times their time, both rounded: within 1% is all of them.
    if metrics and timed_steps(metrics) < 0.99 * metrics["env_steps"]:
        run["runtime_steps"] = timed_steps(metrics)
    record["runs"] = [finish_run(run, record["protocol"])]
    return validate(record, run_dir.path)


def _curves(rows: list[dict[str, str]], world: World, task: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The task's curve and, for a hierarchical learner, the level curve, from ``curve.csv``'s rows.

    A hierarchical learner has an agent for the task once every level is learned
    or at the budget's end (its composed evaluations), or where it learns the
    root task with primitive actions only (a one-level hierarchy: the level's
    evaluation is the task's).
    """
    hierarchical = bool(rows) and "composed_success" in rows[0]
    root = world.hierarchy(task).node(task)
    primitive_root = not root.subtasks

    def task_columns(row: dict[str, str]) -> tuple[str, str] | None:
        if not hierarchical:
            return "success", "mean_return"
        if row["composed_success"] != "":
            return "composed_success", "composed_return"
        return ("success", "mean_return") if primitive_root and row["task"] == task else None

    curve = [
        {
            "env_steps": int(row["env_steps"]),
            "episodes": int(row["episodes"]),
            "success": float(row[columns[0]]),
            "return": float(row[columns[1]]),
        }
        for row in rows
        if (columns := task_columns(row)) is not None
    ]
    levels = [
        {
            "env_steps": int(row["env_steps"]),
            "episodes": int(row["episodes"]),
            "level": int(row["level"]),
            "task": row["task"],
            "success": float(row["success"]),
            "train_success": float(row["train_success"]) if row.get("train_success") not in ("", None) else None,
        }
        for row in rows
        if hierarchical
    ]
    return curve, levels


CONFIG_FIELDS = ("task", "learner", "seed", "hyperparameters", "git_commit", "hardware", "started")
METRICS_FIELDS = ("budget", "env_steps", "episodes")


def _require(data: Any, fields: Sequence[str], path: Path, prefix: str = "") -> None:
    if not isinstance(data, dict):
        raise RecordError(path, prefix.rstrip("/") or "(file)", "not a JSON object")
    for field in fields:
        if field not in data:
            raise RecordError(path, prefix + field, "missing")


def _read_json(path: Path, fields: Sequence[str] = ()) -> dict[str, Any]:
    """``path``'s JSON object, which must have ``fields``."""
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise RecordError(path, "(file)", f"cannot read it: {error.strerror or error}") from None
    except ValueError as error:
        raise RecordError(path, "(file)", f"not valid JSON (truncated or corrupt?): {error}") from None
    _require(data, fields, path)
    return data


# -- finding and grouping ------------------------------------------------------------------------


def collect(paths: Iterable[str | os.PathLike]) -> tuple[list[dict[str, Any]], list[RecordError]]:
    """The records under ``paths`` (record files, run directories, folders of either, searched recursively),
    runs of one task, method, protocol kind and config merged into one record; and what was skipped, and why."""
    found: list[dict[str, Any]] = []
    problems: list[RecordError] = []
    for path in map(Path, paths):
        if not path.exists():
            problems.append(RecordError(path, "(path)", "does not exist"))
            continue
        for source, read in _sources(path):
            try:
                found.append(read(source))
            except RecordError as problem:
                problems.append(problem)
    return merge(found), problems


def _sources(path: Path) -> Iterable[tuple[Path, Any]]:
    if path.is_file():
        yield path, load
        return
    if (path / "config.json").exists():
        yield path, from_run_directory
        return
    for folder, subfolders, files in os.walk(path):
        subfolders[:] = sorted(s for s in subfolders if not s.startswith("."))  # atomic writes' staging folders
        here = Path(folder)
        if "config.json" in files:
            subfolders.clear()  # a run directory: its other JSON files are its own
            yield here, from_run_directory
            continue
        for name in sorted(files):
            if name.endswith(".json"):
                yield here / name, load


def merge(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records of one task, method, protocol kind and config as one record, runs by seed (later ones win)."""
    merged: dict[tuple[str, ...], dict[str, Any]] = {}
    for record in records:
        key = (
            record["task"],
            record["method"],
            record["protocol"]["kind"],
            json.dumps(record["config"], sort_keys=True),
        )
        if key in merged:
            combined = add_runs(merged[key], record["runs"])
            budgets = [b for b in (combined["protocol"]["budget"], record["protocol"]["budget"]) if b]
            combined["protocol"] = {**combined["protocol"], "budget": max(budgets, default=None)}
            merged[key] = combined
        else:
            merged[key] = record
    return list(merged.values())


def label(record: dict[str, Any]) -> str:
    """``task:method``: how a record is named on the command line."""
    return f"{record['task']}:{record['method']}"


# -- export ---------------------------------------------------------------------------------------


def to_marl_eval(records: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """marl-eval's JSON: env -> task -> algorithm -> ``seed_S`` -> ``step_i`` with ``step_count`` and per-episode
    metric lists, and ``absolute_metrics``.  Curves from ``ot-bench train`` hold the evaluation means, so
    their lists have one value; ``ot-bench evaluate`` keeps the last evaluation's episodes one by one."""
    out: dict[str, Any] = {}
    for record in records:
        world, task = record["task"].split("/")
        algorithm = out.setdefault(world, {}).setdefault(task, {}).setdefault(record["method"], {})
        for run in record["runs"]:
            seed: dict[str, Any] = {
                f"step_{i}": {"step_count": p["env_steps"], "success_rate": [p["success"]], "return": [p["return"]]}
                for i, p in enumerate(run["curve"])
            }
            episodes = run.get("episodes")
            seed["absolute_metrics"] = {
                "success_rate": [float(e["success"]) for e in episodes] if episodes else [run["final"]["success"]],
                "return": [e["return"] for e in episodes] if episodes else [run["final"]["return"]],
            }
            algorithm[f"seed_{run['seed']}"] = seed
    return out
