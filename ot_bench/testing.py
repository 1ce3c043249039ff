"""Helpers for users' test suites: the reward-curve regression check as an assertion, and made-up records.

    from ot_bench.testing import assert_no_regression

    def test_my_learner_still_learns(tmp_path):
        ...  # train a few seeds into tmp_path (ot-bench sweep, or your own runs as records)
        assert_no_regression(tmp_path, against="tests/reference/my-learner.json")

The check is :func:`ot_bench.regression.compare`: the bootstrap (or Welch) test
on the final metric and the area under the curve, with a tolerance.
:func:`learning_record` and :func:`policy_record` make valid records from a few
numbers, to test what reads records (tables, aggregates, checks) without runs.
"""

from __future__ import annotations

import os
from typing import Any

from . import records
from .registry import resolve
from .regression import Report, compare, one_record

Runs = str | os.PathLike | dict[str, Any] | list[str | os.PathLike]


def _record(runs: Runs, side: str) -> dict[str, Any]:
    if isinstance(runs, dict):
        return runs
    return one_record([runs] if isinstance(runs, (str, os.PathLike)) else list(runs), side)


def assert_no_regression(new: Runs, against: Runs, test: str = "bootstrap", tolerance: float = 0.1) -> Report:
    """Fail (AssertionError with the report) when ``new`` regressed against ``against``; return the report.

    Either side is a record, a record file, a run directory, a folder of them, a
    list of those, ``TASK:METHOD`` naming a shipped leaderboard entry, or ``ci:TASK:METHOD`` the shipped CI
    reference.
    """
    report = compare(_record(new, "new"), _record(against, "reference"), test=test, tolerance=tolerance)
    if report.regressed:
        raise AssertionError(report.text())
    return report


def _point(task: str, value: float) -> dict[str, float]:
    """The success and return of a score ``value`` of the task's metric (football's goal difference: a win is
    a success)."""
    world, name = resolve(task)
    if world.protocol_of(name).metric == "success":
        return {"success": value, "return": value}
    return {"success": float(value > 0), "return": value}


def _tagged(record: dict[str, Any], source: str | None) -> dict[str, Any]:
    record = records.validate(record)
    return record if source is None else {**record, "source": source}


def learning_record(
    task: str, method: str, curves: list[list[tuple[int, float]]], budget: int = 10_000, source: str | None = None,
    **fields: Any,
) -> dict[str, Any]:  # fmt: skip
    """A learning record of ``method`` on ``task``: one run per curve, each a list of (env_steps, score) pairs
    (the score: the task's metric), the last the run's final score (a run with no points has no agent: success
    0).  ``source`` tags it as :func:`ot_bench.leaderboard.board.entries` does; ``fields`` go to
    :func:`ot_bench.records.new` (code, description, notes)."""
    record = records.new(task, method, resolve(task)[0].protocol, "learning", {"lr": 0.001}, **fields)
    record["protocol"]["budget"] = budget
    record["runs"] = [
        records.finish_run(
            {
                "seed": seed,
                "status": "complete",
                "budget": budget,
                "curve": [{"env_steps": steps, "episodes": steps // 100, **_point(task, v)} for steps, v in curve],
                "final": {
                    **(_point(task, curve[-1][1]) if curve else {"success": 0.0, "return": None}),
                    "env_steps": budget,
                    "episodes": budget // 100,
                },
                "commit": "abc123",
                "hardware": {"cpus": 2},
                "runtime_s": 12.5,
                "date": "2026-01-01T00:00:00+00:00",
            },
            record["protocol"],
        )
        for seed, curve in enumerate(curves)
    ]
    return _tagged(record, source)


def policy_record(task: str, method: str, scores: list[float], source: str | None = None) -> dict[str, Any]:
    """A policy record of ``method`` on ``task``: one run per score of the task's metric."""
    record = records.new(task, method, resolve(task)[0].protocol, "policy", {"agent": method})
    record["runs"] = [
        records.finish_run(
            {
                "seed": seed,
                "status": "complete",
                "curve": [],
                "final": {**_point(task, score), "env_steps": None, "episodes": None},
                "commit": "",
                "hardware": {},
                "runtime_s": None,
                "date": "2026-01-01T00:00:00+00:00",
            },
            record["protocol"],
        )
        for seed, score in enumerate(scores)
    ]
    return _tagged(record, source)
