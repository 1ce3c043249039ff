"""The leaderboard across tasks: normalized scores aggregated per world and for the whole suite with rliable's
metrics (Agarwal et al. 2021).

An aggregate's tasks are the benchmark tasks of the paper's comparisons (``reproduce.toml``): a world's are
its comparison's tasks (craft: make bridge, get gold, make axe, get gem; stacking: stack 3 and 4; football:
easy, medium, hard), ``all`` is every world's.  A run's score on a task is its final metric normalized by
:func:`ot_bench.leaderboard.board.normalization` (0: the random agent's entry, 1: the scripted expert's).

A method (a name from one source: the shipped entries, or the user's runs) is aggregated only where it has
runs of the current version on every task of the aggregate; the table lists, for the others, the tasks they
lack.  The random agent and the scripted expert are the scale itself (0 and 1 by construction) and are not
aggregated.  Per method: the IQM, mean, median and optimality gap of its normalized scores
(:mod:`ot_bench.stats`), each with a 95% stratified bootstrap interval (runs resampled within each task,
:data:`REPS` resamples: rliable's count for profiles; an aggregate of the shipped entries then takes under a
second, where rliable's 50,000 for intervals would be 25 times the work); between every two methods the
probability of improvement with its interval (each method's runs resampled independently); the performance
profile (the fraction of runs scoring above each tau) with its band; and, for methods that learn, the IQM
sample-efficiency curve: the normalized score of every run along environment steps (a run's evaluation
holding until the next; before the first it has no agent: success 0, or the random agent's goal difference)
with its band.  Where the tasks' protocols give different budgets (the suite), the curve runs along the
fraction of each task's budget.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ot_bench import stats
from ot_bench.leaderboard import board, tables
from ot_bench.records import horizon, step_values
from ot_bench.registry import resolve

REPS = 2000  # bootstrap resamples per interval
SUITE = "all"
CURVE_POINTS = 100
PROFILE_POINTS = 101
Interval = tuple[float, float, float]  # the figure, the low and the high end of its 95% interval


def task_sets() -> dict[str, tuple[str, ...]]:
    """Each aggregate's tasks: per comparison of ``reproduce.toml`` (a world's, or football's multi-agent tasks),
    its tasks; ``all``, every comparison's."""
    from ot_bench.leaderboard.reproduce import suites  # reproduce writes the results page with these tables

    sets: dict[str, tuple[str, ...]] = {}
    for suite in suites().values():
        if suite.entries is None:  # the CI reference is not on the leaderboard
            sets[suite.name] = tuple(suite.task_ids)
    sets[SUITE] = tuple(task for tasks in sets.values() for task in tasks)
    return sets


def tasks_of(name: str) -> tuple[str, ...]:
    """The tasks of the aggregate ``name``; an unknown name is a ValueError listing the valid ones."""
    sets = task_sets()
    if name not in sets:
        raise ValueError(f"unknown aggregate {name!r}; valid: {', '.join(sets)}")
    return sets[name]


def names(name: str) -> list[str]:
    """The aggregates ``--aggregate NAME`` shows: a world's, or for ``all`` every world's and then the suite's."""
    tasks_of(name)
    return list(task_sets()) if name == SUITE else [name]


@dataclass
class Method:
    """One method in one aggregate: its normalized final scores per task (runs along the array), the tasks it
    lacks and why, and, where it learns on every task, its runs' curves."""

    method: str
    source: str
    scores: dict[str, np.ndarray] = field(default_factory=dict)
    lacks: dict[str, str] = field(default_factory=dict)
    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    iqm: Interval | None = None
    mean: Interval | None = None
    median: Interval | None = None
    gap: Interval | None = None
    profile: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    curve: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None  # x, IQM, low, high

    @property
    def label(self) -> str:
        return f"{self.method} (yours)" if self.yours else self.method

    @property
    def yours(self) -> bool:
        return self.source == board.YOURS

    @property
    def aggregated(self) -> bool:
        return self.iqm is not None

    @property
    def runs(self) -> int:
        return sum(len(scores) for scores in self.scores.values())


@dataclass
class Aggregate:
    """One aggregate: its tasks, its methods (the aggregated ones best first by IQM, then the others), the
    probability of improvement of every aggregated method over every other, the profiles' thresholds and what
    the curves run along."""

    name: str
    tasks: tuple[str, ...]
    methods: list[Method]
    improvement: dict[tuple[str, str], Interval]  # (label X, label Y) -> P(X > Y)
    taus: np.ndarray
    along: str  # the curves' x axis
    unscaled: dict[str, str]  # task -> why its scores cannot be normalized
    reps: int = REPS

    @property
    def aggregated(self) -> list[Method]:
        return [method for method in self.methods if method.aggregated]


Scales = dict[str, "board.Normalization | str"]  # per task, its normalization or why it has none


def _scales(found: Sequence[dict[str, Any]], tasks: Sequence[str]) -> Scales:
    scales: Scales = {}
    for task in tasks:
        try:
            scales[task] = board.normalization(found, task)
        except board.NotNormalizable as error:
            scales[task] = str(error)
    return scales


def _methods(found: Sequence[dict[str, Any]], tasks: Sequence[str], scales: Scales) -> list[Method]:
    """Every method with a record on some task of ``tasks`` (but the scale's two), with its scores."""
    methods: dict[tuple[str, str], Method] = {}
    for record in found:
        if record["task"] not in scales:
            continue
        source = record.get("source", board.YOURS)
        if source == board.SHIPPED and record["method"] in (board.FLOOR, board.CEILING):
            continue
        key = (record["method"], source)
        methods.setdefault(key, Method(*key))
    for method in methods.values():
        for task in tasks:
            own = [r for r in found if r["task"] == task and (r["method"], r.get("source", board.YOURS)) == (
                method.method, method.source)]  # fmt: skip
            world, name = resolve(task)
            current = [r for r in own if r["env_id"] == world.env_id(name)]
            if len(current) > 1:
                raise ValueError(
                    f"{method.label} has {len(current)} records on {task} (other configs or protocols): give each "
                    "its own method name (ot-bench evaluate --name, ot-bench submit --method) to aggregate one"
                )
            scale = scales[task]
            if not current:
                older = sorted({r["env_id"].rpartition("-")[2] for r in own})
                method.lacks[task] = f"runs of {', '.join(older)} only" if older else ""
            elif isinstance(scale, str):
                method.lacks[task] = "cannot be normalized"
            elif not board.final_scores(current[0]):
                method.lacks[task] = "no final score"
            else:
                method.records[task] = current[0]
                method.scores[task] = scale(np.asarray(board.final_scores(current[0])))
    return list(methods.values())


def aggregate(found: Iterable[dict[str, Any]], name: str, reps: int = REPS) -> Aggregate:
    """The aggregate ``name`` (a world's, or ``all``) of the records ``found`` (tagged with ``source`` as
    :func:`board.entries` does)."""
    found = list(found)
    tasks = tasks_of(name)
    scales = _scales(found, tasks)
    methods = _methods(found, tasks, scales)
    complete = [method for method in methods if not method.lacks]
    for method in complete:
        strata = [method.scores[task] for task in tasks]
        method.iqm = stats.bootstrap_ci([strata], stats.aggregate_iqm, reps)
        method.mean = stats.bootstrap_ci([strata], stats.aggregate_mean, reps)
        method.median = stats.bootstrap_ci([strata], stats.aggregate_median, reps)
        method.gap = stats.bootstrap_ci([strata], stats.optimality_gap, reps)
    pooled = np.concatenate([method.scores[task] for method in complete for task in tasks] or [np.zeros(1)])
    taus = np.linspace(min(0.0, pooled.min()), max(1.0, pooled.max()), PROFILE_POINTS)  # the random agent to the top
    for method in complete:
        strata = [method.scores[task] for task in tasks]
        method.profile = stats.bootstrap_ci([strata], lambda t, axis: stats.score_distribution(t, taus, axis), reps)
    along = _curves(complete, tasks, scales, reps)
    improvement: dict[tuple[str, str], Interval] = {}
    for i, x in enumerate(complete):
        for y in complete[i + 1 :]:
            p, low, high = stats.bootstrap_ci(
                [[x.scores[task] for task in tasks], [y.scores[task] for task in tasks]],
                stats.probability_of_improvement, reps,
            )  # fmt: skip
            improvement[(x.label, y.label)] = (p, low, high)
            improvement[(y.label, x.label)] = (1 - p, 1 - high, 1 - low)  # P(Y > X) = 1 - P(X > Y), ties halved
    ranked = sorted(complete, key=lambda method: (-method.iqm[0], method.label))
    ranked += sorted((method for method in methods if method.lacks), key=lambda method: method.label)
    unscaled = {task: scale for task, scale in scales.items() if isinstance(scale, str)}
    return Aggregate(name, tuple(tasks), ranked, improvement, taus, along, unscaled, reps)


def _curves(methods: Sequence[Method], tasks: Sequence[str], scales: Scales, reps: int) -> str:
    """Each learning method's IQM sample-efficiency curve (set on the method); returns what the curves run
    along: environment steps where the tasks share one budget, else the fraction of each task's budget."""
    protocols = {task: resolve(task)[0].protocol_of(resolve(task)[1]) for task in tasks}
    shared = len({protocol.budget for protocol in protocols.values()}) == 1
    scale = {task: 1 if shared else protocols[task].budget for task in tasks}
    learning = [m for m in methods if all(m.records[t]["protocol"]["kind"] == "learning" for t in tasks)]
    ends = {
        m.label: max(horizon(run, m.records[t]["protocol"]) / scale[t] for t in tasks for run in m.records[t]["runs"])
        for m in learning
    }
    grid = np.linspace(0, max(ends.values(), default=1.0), CURVE_POINTS)
    for method in learning:
        end = ends[method.label]
        x = np.append(grid[grid < end], end)  # the line ends at the method's last step
        strata = []
        for task in tasks:
            record = method.records[task]
            metric = record["protocol"]["metric"]
            normalize = scales[task]
            before = 0.0 if metric == "success" else normalize.floor  # no agent yet
            strata.append(normalize(step_values(record["runs"], x * scale[task], metric, before)))
        method.curve = (x, *stats.stratified_bootstrap_ci(strata, reps=reps))
    return "environment steps" if shared else "fraction of the task's learning budget"


# -- the tables -------------------------------------------------------------------------------------


def comparison_groups(tasks: Sequence[str]) -> dict[str, list[str]]:
    """``tasks`` by the comparison each belongs to (else its world), in order."""
    comparisons = {task: name for name, its in task_sets().items() if name != SUITE for task in its}
    groups: dict[str, list[str]] = {}
    for task in tasks:
        groups.setdefault(comparisons.get(task, task.partition("/")[0]), []).append(task)
    return groups


def lacking(method: Method, groups: dict[str, list[str]]) -> str:
    """The tasks of ``groups`` (:func:`comparison_groups`) that ``method`` lacks, with why; a comparison whose every
    task it lacks for one reason as that comparison (a learner that does not apply there), so the whole suite's
    row stays short."""
    said = []
    for group, its_tasks in groups.items():
        missing = [task for task in its_tasks if task in method.lacks]
        reasons = {method.lacks[task] for task in missing}
        if len(its_tasks) > 1 and len(missing) == len(its_tasks) and len(reasons) == 1:
            why = reasons.pop()
            said.append(f"{group} (all {len(its_tasks)} tasks{', ' + why if why else ''})")
        else:
            said += [f"{task} ({method.lacks[task]})" if method.lacks[task] else task for task in missing]
    return ", ".join(said) or "-"


def table(result: Aggregate) -> tables.Table:
    """The aggregate table: per method its tasks and runs, IQM, mean, median and optimality gap [95% CI], and
    the tasks it lacks."""
    cell = board.format_interval
    ranks = board._ranks([(method.iqm[0], math.nan) for method in result.aggregated])
    groups = comparison_groups(result.tasks)  # once: it reads the comparisons' data file
    columns = (
        ("rank", lambda m, rank: str(rank) if rank else "-", True),
        ("method", lambda m, rank: m.method, False),
        ("tasks", lambda m, rank: f"{len(m.scores)}/{len(result.tasks)}", True),
        ("runs", lambda m, rank: str(m.runs), True),
        ("IQM [95% CI]", lambda m, rank: cell(*m.iqm) if m.iqm else "-", True),
        ("mean [95% CI]", lambda m, rank: cell(*m.mean) if m.mean else "-", True),
        ("median [95% CI]", lambda m, rank: cell(*m.median) if m.median else "-", True),
        ("optimality gap [95% CI]", lambda m, rank: cell(*m.gap) if m.gap else "-", True),
        ("lacks", lambda m, rank: lacking(m, groups), False),
    )
    ranked = list(zip(result.methods, [*ranks, *[None] * (len(result.methods) - len(ranks))], strict=True))
    return tables.Table(
        headers=tuple(header for header, _, _ in columns),
        rows=tuple(tuple(make(m, rank) for _, make, _ in columns) for m, rank in ranked),
        numbers=frozenset(i for i, (_, _, number) in enumerate(columns) if number),
        yours=tuple(m.yours for m in result.methods),
        method=1,
        empty="(no method has runs on any of these tasks)",
    )


def improvement_table(result: Aggregate) -> tables.Table:
    """The probability of improvement of each aggregated method (a row) over each other (a column)."""
    methods = result.aggregated
    rows = tuple(
        (x.label, *("-" if x is y else board.format_interval(*result.improvement[(x.label, y.label)]) for y in methods))
        for x in methods
    )
    return tables.Table(
        headers=("P(row > column) [95% CI]", *(m.label for m in methods)),
        rows=rows,
        numbers=frozenset(range(1, len(methods) + 1)),
        yours=tuple(m.yours for m in methods),  # the labels say "(yours)": no mark beside them
        empty="(fewer than two methods aggregated)",
    )


def describe(result: Aggregate) -> str:
    """What the aggregate is over, in one paragraph."""
    what = "the whole suite" if result.name == SUITE else result.name
    return (
        f"{what} across {len(result.tasks)} tasks ({', '.join(result.tasks)}): normalized final scores (0 at the "
        "random agent's entry, 1 at the scripted expert's), over every run of every task; 95% stratified bootstrap "
        f"CIs ({result.reps:,} resamples). Only methods with runs on every task are aggregated; the others' missing "
        "tasks are listed (lacks)."
    )


def text(result: Aggregate) -> str:
    """The aggregate as the command line prints it: what it is over, its table, the probability of improvement."""
    lines = [describe(result), tables.text(table(result))]
    lines += [f"{task}: {why}" for task, why in result.unscaled.items()]
    if len(result.aggregated) > 1:
        lines += ["probability of improvement, averaged over the tasks:", tables.text(improvement_table(result))]
    return "\n".join(lines)
