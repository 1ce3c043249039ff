"""The leaderboard: the shipped entries and the user's runs, ranked per task with rliable's statistics.

Per method (one record): the runs (seeds), the budget, the steps and episodes
to the task's threshold (median over the seeds that reached it, and how many
did), the final metric (success rate; football: goal difference) and the area
under the success curve, each as the interquartile mean over seeds with a 95%
stratified bootstrap confidence interval, and the final metric's normalized
score.  Methods rank by the final metric's IQM, then by the area under the
curve; methods level on both (or on the final metric, where one has no curve)
share a rank, as in 1, 2, 2, 4.

A normalized score puts a task's final metric on one scale across tasks: 0 at
the shipped random agent's entry, 1 at the shipped scripted expert's (both
entries of the task's current version); football's goal difference is
normalized the same way.  A method can score below 0 or above 1.  The ranking's
columns are written once, in :func:`ranking`, and rendered by
:mod:`ot_bench.leaderboard.tables` as text, Markdown and HTML.
"""

from __future__ import annotations

import math
import os
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ot_bench import records
from ot_bench.evaluation import Protocol
from ot_bench.io import safe_filename
from ot_bench.leaderboard import tables
from ot_bench.registry import resolve
from ot_bench.stats import iqm, stratified_bootstrap_ci

ENTRIES = Path(__file__).with_name("entries")  # shipped with the package, one file per task and method
# The CI reference, shipped so that a user's CI can run the same check after `pip install`: the config of its
# runs (`--config ci`) and its entries (`--against ci:TASK:METHOD`), made by `ot-bench reproduce ci`.
CI = Path(__file__).with_name("ci")
REFERENCE_SETS = {"ci": CI / "entries"}
CONFIGS = {"ci": CI / "ci.toml"}
SHIPPED, YOURS = "leaderboard", "yours"
FLOOR, CEILING = "random", "scripted-expert"  # the shipped entries a normalized score is 0 and 1 at

COLUMNS = (
    "rank", "method", "source", "protocol", "seeds", "budget", "reached", "steps_to_threshold",
    "episodes_to_threshold", "final", "final_low", "final_high", "normalized", "normalized_low",
    "normalized_high", "auc", "auc_low", "auc_high",
)  # fmt: skip


def entries(paths: Iterable[str | os.PathLike] = ()) -> tuple[list[dict[str, Any]], list[records.RecordError]]:
    """The shipped entries and the records under ``paths`` (the user's: record files, run directories or folders
    of them), each with ``source`` set; and what was skipped, and why."""
    shipped, problems = records.collect([ENTRIES]) if ENTRIES.is_dir() else ([], [])
    yours, more = records.collect(paths)
    tagged = [{**record, "source": SHIPPED} for record in shipped] + [{**r, "source": YOURS} for r in yours]
    return tagged, problems + more


def config_file(value: str | os.PathLike) -> Path:
    """The hyperparameter file ``value`` names: a TOML or JSON file, or else a shipped config's name (``ci``)."""
    path = Path(value)
    if path.is_file():
        return path
    if str(value) in CONFIGS:
        return CONFIGS[str(value)]
    raise ValueError(
        f"cannot read --config {str(value)!r}: no such file, nor a shipped config; give a TOML or JSON file of "
        f"hyperparameters, or one of: {', '.join(CONFIGS)}"
    )


def reference(name: str) -> dict[str, Any]:
    """The shipped entry ``TASK:METHOD`` of the leaderboard, or ``SET:TASK:METHOD`` of a reference set (``ci``);
    a name that finds none is a ValueError listing the entries there are."""
    parts = name.split(":")
    if len(parts) == 3 and parts[0] in REFERENCE_SETS:
        where, folder = f"{parts[0]} reference", REFERENCE_SETS[parts[0]]
    elif len(parts) == 2:
        where, folder = "leaderboard entry", ENTRIES
    else:
        sets = ", ".join(f"{name}:TASK:METHOD" for name in REFERENCE_SETS)
        raise ValueError(f"invalid reference {name!r}: use TASK:METHOD (a leaderboard entry) or {sets}")
    task, method = parts[-2:]
    shipped, _ = records.collect([folder]) if folder.is_dir() else ([], [])
    found = [r for r in shipped if r["task"] == task and r["method"] == method]
    if not found:
        prefix = "" if folder == ENTRIES else f"{parts[0]}:"
        names = ", ".join(sorted(prefix + f"{r['task']}:{r['method']}" for r in shipped)) or "none"
        raise ValueError(f"no {where} {name!r}; there are: {names}")
    return found[0]


def entry_path(record: dict[str, Any], folder: str | os.PathLike = ENTRIES) -> Path:
    """Where an entry lives: ``FOLDER/WORLD/TASK/METHOD.json`` (one file per task and method)."""
    world, task = record["task"].split("/")
    return Path(folder) / world / task / f"{safe_filename(record['method'])}.json"


def submit(
    found: Iterable[dict[str, Any]], folder: str | os.PathLike, method: str | None = None, description: str = "",
    notes: str = "",
) -> list[tuple[Path, dict[str, Any]]]:  # fmt: skip
    """Write ``found`` records as entries under ``folder``, each merged with the entry already there (seeds of a
    later submission replace the same seeds); ``method``, ``description`` and ``notes`` replace the records'
    own where given.  Every entry is validated before the first is written: a refusal writes nothing."""
    texts = {key: text for key, text in (("description", description), ("notes", notes)) if text}
    planned: list[tuple[Path, dict[str, Any]]] = []
    for record in found:
        record = {**record, "method": method or record["method"], **texts}
        path = entry_path(record, folder)
        if any(path == planned_path for planned_path, _ in planned):
            raise ValueError(f"the runs hold {records.label(record)} with two configs, both for {path}; "
                             "submit them apart, each with its own --method")  # fmt: skip
        entry = records.load(path) if path.exists() else None
        if entry is not None and entry["env_id"] != record["env_id"]:
            if not records.is_current(record):
                raise ValueError(f"{path} holds runs of {entry['env_id']}; these are of the older "
                                 f"{record['env_id']}, which the leaderboard no longer takes")  # fmt: skip
            # runs of the current version replace an entry of an earlier one: the two games are not comparable
        elif entry is not None:
            if entry["protocol"]["kind"] != record["protocol"]["kind"] or entry["config"] != record["config"]:
                raise ValueError(f"{path} holds {records.label(entry)} with another protocol or config; "
                                 "pass --method to name this one apart")  # fmt: skip
            record = {**records.merge([entry, record])[0], **texts}
        planned.append((path, records.validate(record, path)))
    for path, record in planned:
        path.parent.mkdir(parents=True, exist_ok=True)
        records.write(path, record)
    return planned


def final_scores(record: dict[str, Any]) -> list[float]:
    """Each run's final value of the task's metric; a run without one scores 0 success (it has no agent yet) or
    is left out (no return measured)."""
    metric = record["protocol"]["metric"]
    values = [run["final"][metric] for run in record["runs"]]
    return [float(v) for v in values if v is not None] if metric == "return" else [float(v or 0.0) for v in values]


def _interval(values: Sequence[float]) -> tuple[float, float, float]:
    return stratified_bootstrap_ci([values]) if values else (math.nan, math.nan, math.nan)


def summary(record: dict[str, Any]) -> dict[str, Any]:
    """A record's row of the table (numbers; :func:`format_table` writes them out)."""
    runs = record["runs"]
    reached = [run for run in runs if run["steps_to_threshold"] is not None]
    final, final_low, final_high = _interval(final_scores(record))
    aucs = [run["auc"] for run in runs if run["auc"] is not None]
    auc, auc_low, auc_high = _interval(aucs)
    incomplete = sum(run["status"] != "complete" for run in runs)
    budgets = [run.get("budget") or record["protocol"]["budget"] for run in runs]
    return {
        "method": record["method"],
        "source": record.get("source", YOURS),
        "protocol": record["protocol"]["kind"],
        "seeds": f"{len(runs)}" + (f" ({incomplete} unfinished)" if incomplete else ""),
        "budget": max((b for b in budgets if b), default=None),
        "reached": f"{len(reached)}/{len(runs)}" if record["protocol"]["kind"] == "learning" else "",
        "steps_to_threshold": statistics.median(r["steps_to_threshold"] for r in reached) if reached else None,
        "episodes_to_threshold": statistics.median(r["episodes_to_threshold"] for r in reached) if reached else None,
        "final": final, "final_low": final_low, "final_high": final_high,
        "auc": auc, "auc_low": auc_low, "auc_high": auc_high,
    }  # fmt: skip


class NotNormalizable(ValueError):
    """A task whose scores cannot be normalized: what is missing."""


@dataclass(frozen=True)
class Normalization:
    """A task's scale: its final metric at the random agent's entry (``floor``, 0) and the scripted expert's
    (``ceiling``, 1)."""

    task: str
    floor: float
    ceiling: float

    def __call__(self, score: Any) -> Any:
        return (score - self.floor) / (self.ceiling - self.floor)


def normalization(all_records: Iterable[dict[str, Any]], task: str) -> Normalization:
    """``task``'s normalization from the shipped random and scripted-expert entries of its current version (each
    the IQM of its runs' final metric); :class:`NotNormalizable` where one is missing or the expert does not score
    above the random agent."""
    world, name = resolve(task)
    current = world.env_id(name)
    anchors = {}
    for method in (FLOOR, CEILING):
        found = [
            r
            for r in all_records
            if r["task"] == task and r["method"] == method and r.get("source") == SHIPPED and r["env_id"] == current
        ]
        scores = final_scores(found[0]) if found else []
        if not scores:
            raise NotNormalizable(f"{task} has no {method} entry at {current} to normalize with")
        anchors[method] = float(iqm(scores))
    if anchors[CEILING] <= anchors[FLOOR]:
        raise NotNormalizable(
            f"{task}: the scripted expert ({anchors[CEILING]:g}) does not score above the random agent "
            f"({anchors[FLOOR]:g}), so no scale runs from one to the other"
        )
    return Normalization(task, anchors[FLOOR], anchors[CEILING])


def versions(all_records: Iterable[dict[str, Any]], task: str) -> list[str]:
    """The env ids (with their versions) of ``task``'s records: the current one first, then the older ones, newest
    first.  Runs of two versions are never ranked in one table."""
    world, name = resolve(task)
    found = {record["env_id"] for record in all_records if record["task"] == task} | {world.env_id(name)}
    return sorted(found, key=lambda env_id: -records.split_version(env_id)[1])


def table(all_records: Iterable[dict[str, Any]], task: str, env_id: str | None = None) -> pd.DataFrame:
    """The ranked table of ``task`` at ``env_id`` (default: the task's current version): one row per record, best
    first (its ``record`` column holds the record)."""
    all_records = list(all_records)
    world, name = resolve(task)  # an unknown task lists the valid ones
    env_id = env_id or world.env_id(name)
    try:  # an older version's scores are not on the current version's scale
        scale = normalization(all_records, task) if env_id == world.env_id(name) else None
    except NotNormalizable:
        scale = None
    rows = []
    for record in all_records:
        if record["task"] == task and record["env_id"] == env_id:
            row = summary(record)
            for key in ("", "_low", "_high"):
                row[f"normalized{key}"] = scale(row[f"final{key}"]) if scale else math.nan
            rows.append({**row, "record": record})
    frame = pd.DataFrame(rows, columns=[*(c for c in COLUMNS if c != "rank"), "record"])
    frame = frame.sort_values(["final", "auc"], ascending=False, na_position="last", kind="stable")
    frame.insert(0, "rank", _ranks(list(zip(frame["final"], frame["auc"], strict=True))))
    return frame.reset_index(drop=True)


def _ranks(scores: Sequence[tuple[float, float]]) -> list[int]:
    """Competition ranks of (final, AUC) pairs sorted best first: a pair level with the one above it shares
    its rank; an AUC that is missing (a policy has no learning curve) does not tell two methods apart."""
    ranks: list[int] = []
    for position, (final, auc) in enumerate(scores):
        if position:
            above_final, above_auc = scores[position - 1]
            level_final = final == above_final or (missing(final) and missing(above_final))
            if level_final and (auc == above_auc or missing(auc) or missing(above_auc)):
                ranks.append(ranks[-1])
                continue
        ranks.append(position + 1)
    return ranks


def missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def format_count(value: Any) -> str:
    return "-" if missing(value) else f"{value:,.0f}"


def format_interval(value: float, low: float, high: float, digits: int = 2) -> str:
    """``IQM [low, high]``, or ``-`` where nothing was measured."""
    return "-" if missing(value) else f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def ranking(frame: pd.DataFrame, protocol: Protocol, links: Sequence[str | None] = ()) -> tables.Table:
    """The ranked table of :func:`table` as cells: the one list of its columns, for every rendering."""
    cell, count = format_interval, format_count
    columns = (  # (header, the cell of a row, a column of figures)
        ("rank", lambda r: str(r.rank), True),
        ("method", lambda r: str(r.method), False),
        ("protocol", lambda r: str(r.protocol), False),
        ("seeds", lambda r: str(r.seeds), False),
        ("budget", lambda r: count(r.budget), True),
        (f"reached {protocol.threshold:g}", lambda r: str(r.reached), False),
        ("steps to threshold", lambda r: count(r.steps_to_threshold), True),
        ("episodes to threshold", lambda r: count(r.episodes_to_threshold), True),
        (f"final {protocol.metric_name} IQM [95% CI]", lambda r: cell(r.final, r.final_low, r.final_high), True),
        ("normalized IQM [95% CI]", lambda r: cell(r.normalized, r.normalized_low, r.normalized_high), True),
        ("AUC IQM [95% CI]", lambda r: cell(r.auc, r.auc_low, r.auc_high), True),
    )
    rows = list(frame.itertuples(index=False))
    return tables.Table(
        headers=tuple(header for header, _, _ in columns),
        rows=tuple(tuple(make(row) for _, make, _ in columns) for row in rows),
        numbers=frozenset(i for i, (_, _, number) in enumerate(columns) if number),
        yours=tuple(row.source == YOURS for row in rows),
        method=1,
        links=tuple(links),
    )


def format_table(frame: pd.DataFrame, protocol: Protocol) -> str:
    """The table as text: IQM [95% CI] cells, the user's rows marked."""
    return tables.text(ranking(frame, protocol))
