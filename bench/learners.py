"""The paper's learning comparisons as `ot-bench train` runs, with their speed and the paper's figures beside ours.

    python bench/learners.py craft      [--seeds 5] [--budget 300000] [--jobs 2] [--out bench-runs]
    python bench/learners.py stacking   [--tasks stack-3] [--learners ours hac]
    python bench/learners.py football   [--budget 900000] [--config ours=FILE ...]

The suites (tasks, learners, seeds, budgets) and the paper's figures are
``leaderboard/reproduce.toml``'s, the comparisons `ot-bench reproduce` runs;
this script adds the wall-clock time and steps per second, ``--beyond`` and
per-learner ``--config`` for experiments.

Each (task, learner, seed) is one run directory under ``--out`` (resumable:
a finished run is read back, an interrupted one continues), run by
``ot-bench train`` in a pool of ``--jobs`` processes (one thread each).  The
comparison learners get ``--beyond`` times the budget (ovi and
flat-dqn "on the same budget and at least 5x beyond it"; set ``--beyond 1``
to give every learner the same budget).  Printed per task and learner: the
episodes and steps at which the run first reached the threshold (median
over the seeds that did, and how many did), the final success or goal
difference (for hierarchical learners: of the composed agent, once every
level is learned), the wall-clock time and the learner's steps per second
(environment plus learning), the level seed 0 ended on with its success, and
the paper's figure for the same entry.  "Return at" is each run's return (the
composed agent's goal difference on football) at ours' budget: where a
comparison learner with a larger budget (ovi's 4.2M on football) stood when
ours' ended.  ``--report`` only summarises the runs
already finished in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ot_bench import records
from ot_bench.leaderboard import reproduce
from ot_bench.registry import resolve
from ot_bench.sweep import Cell, run_cell

# The comparisons and the paper's figures: leaderboard/reproduce.toml (what `ot-bench reproduce` runs).
SUITES = {name: suite for name, suite in reproduce.suites().items() if name in ("craft", "stacking", "football")}
PAPER_FIGURES = {(f["task"], f["method"]): f"{f['paper']} ({f['table']})" for f in reproduce.figures()}


def train(world: str, task: str, learner: str, seed: int, budget: int, out: Path, configs: dict[str, Path]) -> Path:
    """One run, as ot-bench sweep runs it (its own single-threaded process; finished runs are read back)."""
    cell = Cell(f"{world}/{task}", learner, seed, budget, out / f"{world}-{task}" / learner / f"seed{seed}",
                configs.get(learner))  # fmt: skip
    result = run_cell(cell)
    if result.status == "failed":
        raise RuntimeError(f"{' '.join(cell.command())} failed: {result.message}")
    return cell.out


def summary(run: Path, at_steps: int) -> dict:
    """A run's first point at the threshold, its figure at ``at_steps`` and its final figures (its record), its
    time and speed.  The figure at ``at_steps`` is the curve's last evaluation at or before it (1% allowed for
    the episode that crosses it): a comparison learner with a larger budget, where ours' budget ended."""
    (recorded,) = records.from_run_directory(run)["runs"]
    metrics = json.loads((run / "metrics.json").read_text())
    last = recorded.get("levels", [])[-1:]
    before = [point for point in recorded["curve"] if point["env_steps"] <= at_steps * 1.01]
    return {
        "at_budget": before[-1]["return"] if before else None,
        "last_level": f"{last[0]['task']} {last[0]['success']:.2f}" if last else "",
        "reached_episodes": recorded["episodes_to_threshold"],
        "reached_steps": recorded["steps_to_threshold"],
        "final_success": metrics["final_success"],
        "final_return": metrics["final_return"],
        "wall_clock_s": metrics["wall_clock_s"],
        "steps_per_s": metrics["steps_per_s"],
        "env_steps": metrics["env_steps"],
        "episodes": metrics["episodes"],
    }


def _median(values: list) -> str:
    values = [v for v in values if v is not None]
    return "-" if not values else f"{statistics.median(values):,.0f}"


def _mean(values: list, digits: int = 2) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.{digits}f} +- {spread:.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("world", choices=sorted(SUITES))
    parser.add_argument("--seeds", type=int, help="seeds per learner (default: the suite's, reproduce.toml)")
    parser.add_argument("--budget", type=int, help="environment steps for ours (default: the suite's)")
    parser.add_argument("--beyond", type=float, default=1.0, help="the other learners' budget, times ours (1)")
    parser.add_argument("--tasks", nargs="+", help="a subset of the world's tasks")
    parser.add_argument("--learners", nargs="+", help="a subset of the world's learners")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at once (default: one per core)")
    parser.add_argument("--out", type=Path, default=Path("bench-runs"), help="where the run directories go")
    parser.add_argument("--report", action="store_true", help="only summarise the finished runs already in --out")
    parser.add_argument(
        "--config", action="append", default=[], metavar="LEARNER=FILE",
        help="hyperparameters overriding a learner's defaults (ot-bench train --config), repeatable",
    )  # fmt: skip
    args = parser.parse_args()
    configs = {}
    for item in args.config:
        learner, _, file = item.partition("=")
        if not file or not Path(file).is_file():
            parser.error(f"--config {item!r}: use LEARNER=FILE with an existing file")
        configs[learner] = Path(file).resolve()
    suite = SUITES[args.world]
    tasks, learners = args.tasks or suite.tasks, args.learners or suite.learners
    seeds = range(args.seeds or suite.seeds)
    budget = args.budget or suite.budget
    grid = [
        (task, learner, seed, budget if learner == "ours" else int(budget * args.beyond))
        for task in tasks
        for learner in learners
        for seed in seeds
    ]
    started = time.perf_counter()
    if args.report:
        runs = [args.out / f"{args.world}-{task}" / learner / f"seed{seed}" for task, learner, seed, _ in grid]
    else:
        with ThreadPoolExecutor(args.jobs) as pool:  # threads waiting on `ot-bench train` processes
            runs = list(pool.map(lambda cell: train(args.world, *cell, args.out, configs), grid))
    elapsed = time.perf_counter() - started
    by_cell: dict[tuple[str, str], list[dict]] = {}
    for (task, learner, _, _), run in zip(grid, runs, strict=True):
        if (run / "metrics.json").exists():
            by_cell.setdefault((task, learner), []).append(summary(run, budget))
    print(f"{args.world}: {len(seeds)} seeds, budget {budget:,} steps for ours, x{args.beyond:g} for the others")
    for learner, file in configs.items():
        print(f"{learner} with --config {file}: {file.read_text().strip()}")
    world, first = resolve(f"{args.world}/{tasks[0]}")
    threshold = world.protocol_of(first).threshold
    print(f"threshold: success >= {threshold:g} (the composed agent's, for hierarchical learners)")
    header = (
        f"{'task':<12} {'learner':<9} {'reached':>7} {'episodes':>9} {'steps':>10} "
        f"{'final success':>15} {'final return':>15} {'return at ' + f'{budget:,}':>22} {'wall s':>7} {'steps/s':>8}  "
        f"{'last level (seed 0)':<22} paper's figure"
    )
    print(header)
    for (task, learner), results in by_cell.items():
        reached = sum(r["reached_episodes"] is not None for r in results)
        episodes = _median([r["reached_episodes"] for r in results])
        steps = _median([r["reached_steps"] for r in results])
        print(
            f"{task:<12} {learner:<9} {reached:>3}/{len(results):<3} {episodes:>9} {steps:>10} "
            f"{_mean([r['final_success'] for r in results]):>15} {_mean([r['final_return'] for r in results]):>15} "
            f"{_mean([r['at_budget'] for r in results]):>22} "
            f"{statistics.fmean(r['wall_clock_s'] for r in results):>7.0f} "
            f"{statistics.fmean(r['steps_per_s'] for r in results):>8.0f}  {results[0]['last_level']:<22} "
            f"{PAPER_FIGURES.get((f'{args.world}/{task}', learner), '')}"
        )
    if not args.report:
        print(f"wall clock for the whole comparison: {elapsed:.0f} s with {args.jobs} jobs")


if __name__ == "__main__":
    main()
