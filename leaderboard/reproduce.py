"""``ot-bench reproduce WORLD``: the paper's comparisons as sweeps, their leaderboard entries, the results page.

The comparisons and the paper's figures are data (``reproduce.toml``).  A
reproduction trains the suite's grid (tasks x learners x seeds) with
:mod:`ot_bench.sweep` (finished runs are skipped, interrupted ones resume), then
submits every (task, learner) whose runs are all finished as an entry whose
notes say where the budget was cut, then regenerates the results page from the
entries: for each of the paper's tables its figure beside ours, and the
per-level curves of the hierarchical learners (the paper's Figures 4, 6, 7).
"""

from __future__ import annotations

import datetime
import os
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ot_bench import records
from ot_bench.data import load_toml
from ot_bench.io import atomic_write
from ot_bench.registry import resolve, world
from ot_bench.sweep import Result, grid, sweep

from . import aggregate, board, tables

SUITES_FILE = Path(__file__).with_name("reproduce.toml")


@dataclass(frozen=True)
class Suite:
    """One comparison: ``learners`` on ``tasks`` of ``world``, ``seeds`` runs each of ``budget`` steps (or the
    learner's own in ``budgets``)."""

    name: str
    world: str
    tasks: tuple[str, ...]
    learners: tuple[str, ...]
    seeds: int
    budget: int
    cut: str  # where and why the budget is below the paper's
    budgets: tuple[tuple[str, int], ...] = ()  # (learner, budget) where a learner's differs from ``budget``
    task_budgets: tuple[tuple[str, str, int], ...] = ()  # (task, learner, budget): a learner's on one task
    config: str | None = None  # hyperparameters overriding the learners' defaults (a file or a shipped config)
    entries: str | None = None  # where its entries go, if not to the leaderboard's (the CI reference)
    published: str | None = None  # what others published on these tasks, for the results page
    paper_budgets: tuple[tuple[str, int], ...] = ()  # (learner, steps) where the paper ran a learner longer

    @property
    def task_ids(self) -> list[str]:
        return [f"{self.world}/{task}" for task in self.tasks]

    def budget_of(self, learner: str, task: str | None = None) -> int:
        """``learner``'s budget on ``task`` (a name of ``tasks``), or on the tasks without one of their own."""
        for name, who, budget in self.task_budgets:
            if name == task and who == learner:
                return budget
        return dict(self.budgets).get(learner, self.budget)


@dataclass(frozen=True)
class Anchors:
    """The floor and the ceiling of the normalized scores: each of ``agents`` (method, ``FILE:FACTORY``) on every
    task of ``worlds`` (or on ``tasks``, ``WORLD/TASK`` ids, where given), ``seeds`` policy runs each."""

    worlds: tuple[str, ...]
    agents: tuple[tuple[str, str], ...]
    seeds: int
    tasks: tuple[str, ...] = ()

    @property
    def task_ids(self) -> list[str]:
        if self.tasks:
            return list(self.tasks)
        return [f"{name}/{task}" for name in self.worlds for task in world(name).tasks]


ANCHORS = "anchors"  # the data file's table of them, and the suite's name on the command line
NOT_SUITES = ("figures", ANCHORS)


def anchors() -> Anchors:
    """The data file's ``[anchors]`` table."""
    table = load_toml(SUITES_FILE)[ANCHORS]
    return Anchors(
        worlds=tuple(table.get("worlds", ())), agents=tuple(table["agents"].items()), seeds=table["seeds"],
        tasks=tuple(table.get("tasks", ())),
    )  # fmt: skip


def _anchor_path(out: str | os.PathLike, task: str, method: str) -> Path:
    task_world, name = resolve(task)
    return Path(out) / ANCHORS / f"{task_world.name}-{name}" / f"{method}.json"


def evaluate_anchors(anchor: Anchors, out: str | os.PathLike, say: Callable[[str], None] = lambda line: None) -> None:
    """Each agent's policy runs on each task into ``OUT/anchors/WORLD-TASK/METHOD.json`` (a finished record is
    kept, an interrupted one resumed)."""
    from ot_bench.agents import Evaluation, load_factory

    for task in anchor.task_ids:
        task_world, name = resolve(task)
        for method, agent in anchor.agents:
            path = _anchor_path(out, task, method)
            Evaluation(
                task, load_factory(agent), method, path, task_world.protocol_of(name), "policy", {"agent": agent},
                resume=path.exists(), progress=say,
            ).run(range(anchor.seeds))  # fmt: skip


def collect_anchors(anchor: Anchors, out: str | os.PathLike) -> list[dict[str, Any]]:
    """The records of :func:`evaluate_anchors` in ``out`` whose every seed is finished."""
    made = []
    for task in anchor.task_ids:
        for method, _ in anchor.agents:
            path = _anchor_path(out, task, method)
            record = records.load(path) if path.exists() else None
            finished = record is not None and len(record["runs"]) >= anchor.seeds
            if finished and all(run["status"] == "complete" for run in record["runs"]):
                made.append(record)
    return made


def submit_anchors(made: Sequence[dict[str, Any]], to: str | os.PathLike) -> list[Path]:
    """Finished anchor records (:func:`collect_anchors`) as their tasks' entries in ``to`` (all validated before the
    first is written)."""
    notes = "ot-bench reproduce anchors: the task's evaluation protocol, played as a policy."
    return [path for path, _ in board.submit(made, to, notes=notes)]


def suites() -> dict[str, Suite]:
    """Each comparison (the data file's tables other than ``figures`` and ``anchors``)."""
    data = load_toml(SUITES_FILE)
    return {
        name: Suite(
            name=name,
            world=table.get("world", name),
            tasks=tuple(table["tasks"]),
            learners=tuple(table["learners"]),
            seeds=table["seeds"],
            budget=table["budget"],
            budgets=tuple(table.get("budgets", {}).items()),
            task_budgets=tuple(
                (task, learner, budget)
                for task, own in table.get("task_budgets", {}).items()
                for learner, budget in own.items()
            ),
            cut=" ".join(table["cut"].split()),  # the data file wraps its lines
            config=table.get("config"),
            entries=table.get("entries"),
            published=" ".join(table["published"].split()) if "published" in table else None,
            paper_budgets=tuple(table.get("paper_budgets", {}).items()),
        )
        for name, table in data.items()
        if name not in NOT_SUITES
    }


def figures() -> list[dict[str, str]]:
    """The paper's figures, in the order of its tables."""
    return load_toml(SUITES_FILE)["figures"]


def train(
    suite: Suite, out: str | os.PathLike, jobs: int | None = None, backend: str = "local", address: str | None = None,
    on_result: Callable[[Result], None] = lambda result: None, torch_threads: int = 1,
) -> list[Result]:  # fmt: skip
    """Run the suite's grid into ``out`` (``OUT/SUITE/WORLD-TASK/LEARNER/seedS``), each run with ``torch_threads``
    torch threads."""
    config = board.config_file(suite.config) if suite.config is not None else None
    cells = []
    for task, task_id in zip(suite.tasks, suite.task_ids, strict=True):
        for learner in suite.learners:
            some, left_out = grid([task_id], [learner], range(suite.seeds), suite.budget_of(learner, task),
                                  Path(out) / suite.name, config, torch_threads)  # fmt: skip
            if left_out:  # the data file names learners for worlds they learn in: a mismatch is a mistake in it
                raise ValueError(f"{SUITES_FILE.name}: {'; '.join(left_out)}")
            cells += some
    cells.sort(key=lambda cell: suite.task_ids.index(cell.task))  # task by task, as the results come in
    return sweep(cells, jobs=jobs, backend=backend, address=address, on_result=on_result)


def submit(suite: Suite, out: str | os.PathLike, to: str | os.PathLike) -> tuple[list[Path], list[str]]:
    """Each (task, learner) of the suite whose runs in ``out`` are all finished, as an entry in ``to`` (or the
    suite's own ``entries`` folder); and what is not submitted yet, and why."""
    written, waiting = [], []
    for task in suite.task_ids:
        world, name = resolve(task)
        for learner in suite.learners:
            folder = Path(out) / suite.name / f"{world.name}-{name}" / learner
            found, problems = records.collect([folder]) if folder.exists() else ([], [])
            if problems:
                raise problems[0]
            runs = [run for record in found for run in record["runs"]]
            budget = suite.budget_of(learner, name)
            # a run finished at a smaller budget (the suite's was raised since) is resumed by train, not submitted
            finished = sum(run["status"] == "complete" and (run.get("budget") or 0) >= budget for run in runs)
            if len(found) != 1 or finished < suite.seeds:
                waiting.append(f"{task} {learner}: {finished} of {suite.seeds} runs finished at {budget:,} steps")
                continue
            notes = f"ot-bench reproduce {suite.name}: {suite.seeds} seeds, {budget:,} steps each. {suite.cut}"
            notes += _speed(runs, budget, dict(suite.paper_budgets).get(learner))
            written += [path for path, _ in board.submit(found, suite.entries or to, notes=notes)]
    return written, waiting


def _speed(runs: Sequence[dict[str, Any]], budget: int, paper_budget: int | None) -> str:
    """The learner's speed as these runs measured it (their steps over their training time, on the machine and
    beside the runs the suite ran them with) and, where the paper ran it longer, how long the paper's budget would
    take at that speed: measured, so that no entry's notes carry a speed written by hand."""
    timed = [run for run in runs if run.get("runtime_s") and (run.get("final") or {}).get("env_steps")]
    if not timed:
        return ""
    seconds = sum(run["runtime_s"] for run in timed)
    rate = sum(run["final"]["env_steps"] for run in timed) / seconds
    text = f" Measured in these runs: {rate:,.0f} steps/s, {_duration(seconds / len(timed))} a run"
    if paper_budget is not None and paper_budget > budget:
        text += (
            f"; at that speed the paper's {paper_budget:,} steps would take {_duration(paper_budget / rate)} a run, "
            f"and these runs' {budget:,} are {100 * budget / paper_budget:.2g}% of them"
        )
    return text + "."


def _duration(seconds: float) -> str:
    """``seconds`` in the unit a reader would say it in."""
    for unit, size in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= 2 * size:
            return f"{seconds / size:,.1f} {unit}" if unit != "minutes" else f"{seconds / size:.0f} {unit}"
    return f"{seconds:.0f} seconds"


def _measured(figure: dict[str, str], entry: dict[str, Any] | None) -> str:
    """Our figure for one of the paper's."""
    if figure["measure"] == "none":
        return "not run here"
    if entry is None:
        return "no entry yet"
    # an entry of an older game stays readable until the rerun replaces it, marked: it is not comparable
    old = (
        ""
        if records.is_current(entry)
        else f"OLD VERSION {entry['env_id']} (the game has changed since; a rerun replaces it): "
    )
    return old + _figure(figure, entry)


def _figure(figure: dict[str, str], entry: dict[str, Any]) -> str:
    """What ``entry`` measures of the figure: steps or episodes to the threshold, and the final metric."""
    row = board.summary(entry)
    final = board.format_interval(row["final"], row["final_low"], row["final_high"])
    name = entry["protocol"].get("metric_name", "success")
    final += f"; {_per_seed(entry)}"
    if figure["measure"] in ("episodes", "steps"):
        column = f"{figure['measure']}_to_threshold"
        if row[column] is None:
            return f"not reached in {board.format_count(row['budget'])} steps ({row['reached']}); final {name} {final}"
        reached = f"{board.format_count(row[column])} {figure['measure']} (median, {row['reached']} seeds reached)"
        return f"{reached}; final {name} {final}"  # with some seeds short of it, the median alone flatters
    if figure["measure"] == "levels":
        return f"final {name} {final}; each level as evaluated: {_levels(entry)} (the curves: below)"
    return f"final {name} {final}"


def _levels(entry: dict[str, Any]) -> str:
    """Each level of the task's hierarchy as the entry's runs evaluated it in its own env: on how many seeds it
    reached the protocol's threshold, when (the median step of the run, and of the level's own learning: from its
    first evaluation), the others' best, and where it never began (a bottom-up learner begins a level once those
    below it are learned, a top-down one once those above it are)."""
    world, name = resolve(entry["task"])
    threshold, runs = entry["protocol"]["threshold"], entry["runs"]
    described = []
    for number, level in enumerate(world.hierarchy(name).levels, 1):
        for node in level:
            reached, after, best = [], [], []
            for run in runs:
                evaluated = [p for p in run.get("levels") or [] if p["task"] == node.task]
                points = [p for p in evaluated if p["success"] is not None]
                first = next((p["env_steps"] for p in points if p["success"] >= threshold), None)
                if first is not None:
                    reached.append(first)
                    after.append(first - evaluated[0]["env_steps"])
                elif points:
                    best.append(max(p["success"] for p in points))
            text = f"{node.task} (level {number})"
            if not reached and not best:
                described.append(f"{text} not begun")
                continue
            text += f" {threshold:g} on {len(reached)} of {len(runs)} seeds"
            if reached:
                at, since = (board.format_count(statistics.median(steps)) for steps in (reached, after))
                text += f" (median: at step {at}, {since} steps after its first evaluation)"
            if best:
                span = f"{min(best):.2f}" if min(best) == max(best) else f"{min(best):.2f}-{max(best):.2f}"
                text += f", best {span} on {len(best)}"
            if len(reached) + len(best) < len(runs):
                text += f", not begun on {len(runs) - len(reached) - len(best)}"
            described.append(text)
    return "; ".join(described)


def _per_seed(entry: dict[str, Any]) -> str:
    """Each seed's final metric, in seed order: the figures a reader checks the interval and the notes against."""
    metric = entry["protocol"]["metric"]
    runs = sorted(entry["runs"], key=lambda run: run["seed"])
    values = ", ".join("-" if run["final"][metric] is None else f"{run['final'][metric]:.2f}" for run in runs)
    return f"seeds {', '.join(str(run['seed']) for run in runs)}: {values}"


def _across_tasks(found: Sequence[dict[str, Any]], folder: Path) -> list[str]:
    """The page's aggregates: per world and for the whole suite, the table, the probability of improvement and
    the plots."""
    from .html import plot_aggregate

    lines = [
        "", "## Across tasks", "",
        "Normalized scores: a task's final metric (football's: the goal difference) at 0 for the random agent's "
        "entry and 1 for the scripted expert's; aggregated with rliable's metrics (`ot-bench leaderboard "
        "--aggregate all`).",
    ]  # fmt: skip
    for name in aggregate.names(aggregate.SUITE):
        result = aggregate.aggregate(found, name)
        lines += ["", f"### {'The whole suite' if name == aggregate.SUITE else name}", "", aggregate.describe(result)]
        lines += ["", tables.markdown(aggregate.table(result))]
        lines += [f"\n{task}: {why}" for task, why in result.unscaled.items()]
        if len(result.aggregated) > 1:
            lines += ["", "Probability of improvement, averaged over the tasks:", ""]
            lines.append(tables.markdown(aggregate.improvement_table(result)))
        for image, alt, _ in plot_aggregate(result, folder):
            lines += ["", f"![{alt}]({image})"]
    return lines


def _multi_agent(found: Sequence[dict[str, Any]]) -> list[str]:
    """The page's multi-agent section: for each comparison of multi-agent tasks, every method's final metric per
    task (the floor and ceiling beside the learners), and what others published on these tasks."""
    lines: list[str] = []
    for suite in suites().values():
        if suite.entries is not None or not any(world(suite.world).agents_of(t) > 1 for t in suite.tasks):
            continue
        methods = [method for method, _ in anchors().agents] + list(suite.learners)
        lines += [
            "", f"## Multi-agent tasks (`ot-bench reproduce {suite.name}`)", "",
            f"Every controlled player an agent; the final metric, IQM over seeds [95% CI]. {suite.cut}", "",
            "| task | agents | metric | " + " | ".join(methods) + " |", "|---" * (3 + len(methods)) + "|",
        ]  # fmt: skip
        for task in suite.task_ids:
            spec, name = resolve(task)
            current = {e["method"]: e for e in found if e["task"] == task and records.is_current(e)}
            cells = []
            for method in methods:
                row = board.summary(current[method]) if method in current else None
                cells.append(board.format_interval(row["final"], row["final_low"], row["final_high"]) if row else "-")
            metric = spec.protocol_of(name).metric_name
            lines.append(f"| `{task}` | {spec.agents_of(name)} | {metric} | " + " | ".join(cells) + " |")
        lines += ["", _episodes_behind(found, suite, methods)]
        if suite.published:
            lines += ["", suite.published]
    return lines


def _episodes_behind(found: Sequence[dict[str, Any]], suite: Suite, methods: Sequence[str]) -> str:
    """How many episodes each method's cells were scored on: a learner's last evaluation plays its
    ``eval_episodes``, the floor and ceiling the whole protocol."""
    counts: dict[str, set[int]] = {}
    for entry in found:
        if entry["task"] in suite.task_ids and entry["method"] in methods and records.is_current(entry):
            counts.setdefault(entry["method"], set()).add(int(entry["protocol"]["episodes"]))
    said = [f"{method} {'/'.join(str(n) for n in sorted(counts[method]))}" for method in methods if method in counts]
    return (
        "Episodes behind each method's cells (every count among its tasks): "
        + (", ".join(said) if said else "none yet")
        + ". A learner's cell is its last evaluation (its `eval_episodes` of the protocol's seeds); the floor and "
        "ceiling play the whole protocol."
    )


FOOTBALL_DEMO = ["demo", "football/hard", "--seed", "2", "--max-steps", "300", "--quiet"]  # a seed with goals


def _compute(found: Sequence[dict[str, Any]]) -> list[str]:
    """The page's compute section: per suite on the leaderboard, its entries' runs' training time and commits,
    so that what a rerun costs is measured (each run records its runtime) and its provenance is one line."""
    lines = [
        "", "## Compute", "",
        "Per suite of `ot-bench reproduce`, from its entries' runs: their training time (evaluations and "
        "checkpoints included) summed over the runs, the longest run, and the least wall clock on the machine "
        "the runs record (one run per core, as `--jobs` runs them: the core time over the cores, and at least "
        "the longest run). The commits are those the runs ran at.", "",
        "| suite | entries | runs | commits | core time | longest run | wall clock, at least | machine |",
        "|---" * 8 + "|",
    ]  # fmt: skip
    for suite in suites().values():
        if suite.entries is not None:  # not on the leaderboard
            continue
        entries = [e for e in found if e["task"] in suite.task_ids and e["method"] in suite.learners]
        runs = [run for entry in entries for run in entry["runs"]]
        timed = [run["runtime_s"] for run in runs if run.get("runtime_s")]
        if not timed:
            lines.append(f"| {suite.name} | {len(entries)} | {len(runs)} | - | - | - | - | - |")
            continue
        commits = ", ".join(sorted({run.get("commit", "")[:7] or "?" for run in runs}))
        cores = sorted({(run.get("hardware") or {}).get("cpus") for run in runs} - {None})
        core_time, longest = sum(timed), max(timed)
        wall = max(core_time / cores[0], longest) if len(cores) == 1 else None
        machine = f"{', '.join(map(str, cores))} cores" if cores else "?"
        lines.append(
            f"| {suite.name} | {len(entries)} | {len(runs)} | {commits} | {_duration(core_time)} | "
            f"{_duration(longest)} | {_duration(wall) if wall is not None else '-'} | {machine} |"
        )
    return lines


def _football_as_it_plays(folder: Path) -> list[str]:
    """The page's football GIF, made by the demo command it names: 30 s of the scripted team against the hard AI."""
    from ot_bench.cli import main

    image = Path("plots") / "football-hard.gif"
    main([*FOOTBALL_DEMO, "--gif", str(folder / image)])
    command = " ".join(["ot-bench", *FOOTBALL_DEMO, "--gif", "game.gif"])
    return [
        "", "## Football, as it plays", "",
        f"30 s (300 steps) of the scripted team (the attack and defend templates) against the hard AI: `{command}`.",
        "", f"![30 s of football against the hard AI]({image.as_posix()})",
    ]  # fmt: skip


def results_page(found: Sequence[dict[str, Any]], folder: str | os.PathLike, name: str = "RESULTS.md") -> Path:
    """The results page (Markdown) and its plots (``folder/plots/``): every figure of the paper beside ours, the
    aggregates across tasks and the per-task rankings, from the entries ``found`` (the leaderboard's)."""
    from .html import plot_levels

    folder = Path(folder)
    (folder / "plots").mkdir(parents=True, exist_ok=True)
    found = [{**entry, "source": board.SHIPPED} for entry in found]  # the leaderboard's entries
    by_label = {records.label(entry): entry for entry in found}
    lines = [
        "# The paper's results on ot-bench",
        "",
        f"Generated by `ot-bench reproduce` on {datetime.date.today().isoformat()} from the leaderboard's entries "
        "(`leaderboard/entries/`); every number of ours comes from an entry, every entry from real runs "
        "(their seeds, config, commit, hardware and runtime are in the entry files). Cells: IQM over seeds "
        "[95% stratified bootstrap CI]; steps and episodes: median over the seeds that reached the threshold.",
        "",
    ]
    table = None
    for figure in figures():
        if figure["table"] != table:
            table = figure["table"]
            header = "| task | method | the paper | ours | seeds | budget | where ours differs, why |"
            lines += ["", f"## {table}", "", header, "|---" * 7 + "|"]
        entry = by_label.get(f"{figure['task']}:{figure['method']}")
        seeds = str(len(entry["runs"])) if entry else "-"
        budget = board.format_count(board.summary(entry)["budget"]) if entry else "-"
        notes = " ".join(figure.get("why", "").split()) or (entry.get("notes", "") if entry else "")
        lines.append(
            f"| `{figure['task']}` | {figure['method']} | {figure['paper']} | {_measured(figure, entry)} | {seeds} "
            f"| {budget} | {notes} |"
        )
    lines += _across_tasks(found, folder)
    lines += _multi_agent(found)
    lines += ["", "## Every comparison, as the leaderboard ranks it", ""]
    lines.append(
        "Per task of the comparisons, every entry (the learners' and the floor and ceiling: a random agent and the "
        "scripted expert), best first."
    )
    for suite in suites().values():
        if suite.entries is not None:  # not on the leaderboard
            continue
        for task in suite.task_ids:
            protocol = resolve(task)[0].protocol_of(resolve(task)[1])
            lines += ["", f"### `{task}`", "", tables.markdown(board.ranking(board.table(found, task), protocol))]
    level_tasks = sorted({e["task"] for e in found if any(run.get("levels") for run in e["runs"])})
    if level_tasks:
        lines += ["", "## Level curves (the paper's Figures 4, 6 and 7)", ""]
        lines.append(
            'Per level, the success of its last 100 training episodes (the paper\'s "average reward") along the '
            "episodes of the whole run, IQM over seeds with a 95% bootstrap band."
        )
    for task in level_tasks:
        image = Path("plots") / f"levels-{task.replace('/', '-')}.png"
        plot_levels([e for e in found if e["task"] == task], task, folder / image)
        lines += ["", f"### `{task}`", "", f"![level curves of {task}]({image.as_posix()})"]
    lines += _compute(found)
    lines += _football_as_it_plays(folder)
    page = folder / name
    with atomic_write(page, "w") as f:
        f.write("\n".join(lines) + "\n")
    return page
