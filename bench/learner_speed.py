"""Learner speed: each reference learner's steps/s over a whole `ot-bench train` run, beside stable-baselines3.

    python bench/learner_speed.py                             # craft, stacking, football: about 10-15 minutes
    python bench/learner_speed.py --quick                     # a smoke run, about 2 minutes (budgets x0.1)
    python bench/learner_speed.py --worlds craft --budget-scale 2 --json speed.json
    python bench/learner_speed.py --learning [--out DIR]      # long: ours' steps to 0.9 against the shipped entries

What it measures, per world (its task: craft/make-bridge, stacking/stack-3,
football/easy), for each learner with a config there (ours, ovi and flat-dqn
everywhere, hac on stacking only): the steps per second of one whole
``ot-bench train TASK --learner L --budget B --seed 0`` run, started as users
start it (the installed entry point, one torch thread: ``--torch-threads 1``
where ``ot-bench train`` has that flag, and ``OMP_NUM_THREADS=1``), read from
the run's ``metrics.json``: environment steps over the training's wall clock,
evaluations and checkpoints included (process start-up and imports are not).
A hierarchical learner's rate over a short budget is that of the levels it
learns first (ours learns top-down, ovi bottom-up), and an evaluation counts
only where one falls within the budget (the ``evals`` column; football
evaluates every 100k steps).

The peer, in the same run: unmodified stable-baselines3 on the same env and
budget as flat-dqn, its arguments those of ``baselines/configs/flat/<world>.toml``
(like for like with flat-dqn): DQN on Craft (``gymnasium.make`` of the task's
env id with the config's env arguments) and on football's one-player view, SAC
with ``HerReplayBuffer`` on stacking.  Each peer runs in its own process
(this script with ``--peer``), ``OMP_NUM_THREADS=1`` and
``torch.set_num_threads(1)``, timed over ``model.learn(budget)`` only (no
evaluations).  The ratio printed is the learner's steps/s over the peer's.

Targets: ours and ovi on Craft at least 6,000 steps/s and 3x SB3's DQN; HAC
on stacking at least 2,500 steps/s (the paper's 6.7M steps in under 45
minutes a run); ours on football at least 2,000 steps/s.

From the rates it projects the wall clock of each reference suite of
``leaderboard/reproduce.toml`` (tasks x learners x seeds at their budgets, one
process per core as ``ot-bench reproduce`` runs them; ``--jobs`` to change),
using the measured task's rate for the world's other tasks, and the time of
HAC's paper budget on stack-3.  Ours stops once its composed agent is solved,
so its share of a projection is an upper bound.

Beside its config's settings, a learner runs with those of ``VARIANTS`` on
the same budget (ours on football with one game, ``n_envs=1``, against its
config's games of one batch): the gain of batched acting.

``--learning`` (not part of the default run) trains ours with the suite's
seeds and budget on make-bridge and stack-3 at the current commit (resumable
run directories under ``--out``) and prints the median steps to 0.9 composed
success beside the shipped entries' (``leaderboard/entries``): learning per
step should not be worse for being faster.  ``--json FILE`` writes every
figure.  The machine is shared: the load average is printed at the start and
the end, and figures from a loaded machine are low.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
FLAT_CONFIGS = ROOT / "baselines" / "configs" / "flat"
ENTRIES = ROOT / "leaderboard" / "entries"
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

TASKS = {"craft": "make-bridge", "stacking": "stack-3", "football": "easy"}  # the task measured per world
LEARNERS = {  # the reference learners with a config for the world (baselines/configs/<family>/<world>.toml)
    "craft": ("ours", "ovi", "flat-dqn"),
    "stacking": ("ours", "ovi", "hac", "flat-dqn"),
    "football": ("ours", "ovi", "flat-dqn"),
}
# Environment steps per run: the hierarchical learners and hac, and flat-dqn with its SB3 peer (the same budget).
# SAC with HER learns at every step (about 40 steps/s here), DQN in football waits 10k steps before learning.
BUDGETS = {"craft": (40_000, 40_000), "stacking": (20_000, 3_000), "football": (30_000, 20_000)}
PEER_NAMES = {"dqn": "SB3 DQN", "sac": "SB3 SAC+HER"}
TARGETS = {  # (world, learner) -> (steps/s, times the SB3 peer's steps/s or None)
    ("craft", "ours"): (6_000, 3.0),
    ("craft", "ovi"): (6_000, 3.0),
    ("stacking", "hac"): (2_500, None),
    ("football", "ours"): (2_000, None),
}
# Each learner also run with these settings beside its config's, on the same budget: what batched acting gains
# (football's games of one batch, their options stepping together, against one game).
VARIANTS = {"football": {"ours": {"n_envs": 1}}}
HAC_PAPER_BUDGET = 6_700_000  # stack-3, the paper's HAC (A.3.2)
LEARNING_TASKS = ("craft/make-bridge", "stacking/stack-3")
THRESHOLD = 0.9  # composed success


# -- the peer: stable-baselines3 as it ships, in its own process ----------------------------------


def flat_config(world: str) -> dict[str, Any]:
    from ot_bench.data import load_toml

    return load_toml(FLAT_CONFIGS / f"{world}.toml")


def peer(world: str, budget: int) -> dict[str, float]:
    """SB3's own ``learn(budget)`` on the task's env, with flat-dqn's algorithm and arguments for ``world``."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN, SAC, HerReplayBuffer

    from ot_bench.registry import resolve

    torch.set_num_threads(1)
    config = flat_config(world)
    arguments = dict(config["arguments"])
    if config["hindsight"]:
        arguments |= {"replay_buffer_class": HerReplayBuffer, "replay_buffer_kwargs": config["hindsight_arguments"]}
    registered, task = resolve(f"{world}/{TASKS[world]}")
    env = gym.make(registered.env_id(task), **config["env"])
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    algorithm = {"dqn": DQN, "sac": SAC}[config["algorithm"]]
    model = algorithm(policy, env, seed=0, device="cpu", verbose=0, **arguments)
    start = time.perf_counter()
    model.learn(budget)
    elapsed = time.perf_counter() - start
    return {"steps_per_s": model.num_timesteps / elapsed, "wall_clock_s": elapsed, "env_steps": model.num_timesteps}


def run_peer(world: str, budget: int) -> dict[str, Any]:
    command = [sys.executable, __file__, "--peer", world, "--budget", str(budget)]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, **ONE_THREAD}, check=False)
    if result.returncode != 0:
        return {"error": _last_lines(result.stderr), "budget": budget}
    return {**json.loads(result.stdout.strip().splitlines()[-1]), "budget": budget}


# -- our learners: one `ot-bench train` run each ----------------------------------------------------


def ot_bench() -> str:
    """The entry point installed beside this Python (the venv's), else the one on PATH."""
    found = shutil.which("ot-bench", path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    if found is None:
        sys.exit("ot-bench is not installed: pip install -e . (from the checkout's root)")
    return found


def thread_flag(entry_point: str) -> list[str]:
    """``--torch-threads 1`` where ``ot-bench train`` has the flag (OMP_NUM_THREADS=1 is set either way)."""
    usage = subprocess.run([entry_point, "train", "--help"], capture_output=True, text=True, check=False).stdout
    return ["--torch-threads", "1"] if "--torch-threads" in usage else []


def train_command(entry_point: str, task: str, learner: str, seed: int, budget: int, out: Path, flags: list[str]):
    return [entry_point, "train", task, "--learner", learner, "--budget", str(budget), "--seed", str(seed),
            "--out", str(out), *flags]  # fmt: skip


def train(command: list[str], out: Path) -> dict[str, Any]:
    """Run ``command`` (an ``ot-bench train``) and read back its figures; a failed run gives its error."""
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, **ONE_THREAD}, check=False)
    if result.returncode != 0 or not (out / "metrics.json").exists():
        return {"error": _last_lines(result.stderr)}
    return run_figures(out)


def run_figures(out: Path) -> dict[str, Any]:
    metrics = json.loads((out / "metrics.json").read_text())
    curve = (out / "curve.csv").read_text().splitlines()[1:] if (out / "curve.csv").exists() else []
    figures = {key: metrics[key] for key in ("steps_per_s", "wall_clock_s", "env_steps", "budget")}
    return {**figures, "evals": len(curve), "solved": metrics.get("solved")}


def _last_lines(text: str, lines: int = 3) -> str:
    kept = [line for line in text.strip().splitlines() if "step/s" not in line and "it/s" not in line]  # no tqdm
    return " | ".join(kept[-lines:]) or "(no output)"


# -- the speed tables ------------------------------------------------------------------------------


def measure_world(world: str, scale: float, entry_point: str, flags: list[str], tmp: Path) -> dict[str, Any]:
    """Every learner of ``world`` on its task, one run at a time, then the SB3 peer on flat-dqn's budget."""
    task = f"{world}/{TASKS[world]}"
    hierarchical, flat = (max(1_000, int(budget * scale)) for budget in BUDGETS[world])
    learners: dict[str, Any] = {}
    for learner in LEARNERS[world]:
        budget = flat if learner == "flat-dqn" else hierarchical
        out = tmp / world / learner
        learners[learner] = train(train_command(entry_point, task, learner, 0, budget, out, flags), out)
        learners[learner].setdefault("budget", budget)
        shutil.rmtree(out, ignore_errors=True)  # flat-dqn's checkpoint holds a replay buffer of up to 1M steps
        _progress(f"  {learner}: {_rate(learners[learner])} steps/s")
    variants: dict[str, Any] = {}
    for learner, settings in VARIANTS.get(world, {}).items():
        name = f"{learner} " + " ".join(f"{key}={value}" for key, value in settings.items())
        out, config = tmp / world / name.replace(" ", "_"), tmp / world / f"{name.replace(' ', '_')}.json"
        config.write_text(json.dumps(settings))
        command = [*train_command(entry_point, task, learner, 0, hierarchical, out, flags), "--config", str(config)]
        variants[name] = {**train(command, out), "learner": learner}
        variants[name].setdefault("budget", hierarchical)
        shutil.rmtree(out, ignore_errors=True)
        _progress(f"  {name}: {_rate(variants[name])} steps/s")
    algorithm = flat_config(world)["algorithm"]
    sb3 = {"name": PEER_NAMES[algorithm], **run_peer(world, flat)}
    _progress(f"  {sb3['name']}: {_rate(sb3)} steps/s")
    return {"task": task, "learners": learners, "variants": variants, "peer": sb3}


def print_world(world: str, figures: dict[str, Any]) -> None:
    sb3 = figures["peer"]
    peer_rate = sb3.get("steps_per_s")
    print(f"\n{figures['task']} (seed 0; the peer: {sb3['name']}, unmodified, on flat-dqn's budget and env)")
    print(
        f"{'learner':<18} {'budget':>8} {'steps/s':>8} {'wall s':>7} {'evals':>5} "
        f"{sb3['name'] + ' steps/s':>20} {'ratio':>6}  {'target':<32} met"
    )
    for learner, f in figures["learners"].items():
        if "error" in f:
            print(f"{learner:<18} {f['budget']:>8,} failed: {f['error']}")
            continue
        ratio = f["steps_per_s"] / peer_rate if peer_rate else None
        target, met = _target(world, learner, f["steps_per_s"], ratio)
        print(
            f"{learner:<18} {f['budget']:>8,} {f['steps_per_s']:>8,.0f} {f['wall_clock_s']:>7.1f} {f['evals']:>5} "
            f"{_rate(sb3):>20} {_ratio(ratio):>6}  {target:<32} {met}"
        )
    for name, f in figures.get("variants", {}).items():
        default = figures["learners"].get(f["learner"], {})
        if "error" in f or "steps_per_s" not in default:
            print(f"{name:<18} {f['budget']:>8,} failed: {f.get('error', 'no default run to compare')}")
            continue
        print(
            f"{name:<18} {f['budget']:>8,} {f['steps_per_s']:>8,.0f} {f['wall_clock_s']:>7.1f} {f['evals']:>5}   "
            f"{f['learner']} with its config's settings at {default['steps_per_s'] / f['steps_per_s']:.2f}x this"
        )
    if "error" in sb3:
        print(f"{sb3['name'] + ' (peer)':<18} {sb3['budget']:>8,} failed: {sb3['error']}")
    else:
        name = sb3["name"] + " (peer)"
        print(f"{name:<18} {sb3['budget']:>8,} {peer_rate:>8,.0f} {sb3['wall_clock_s']:>7.1f} {'-':>5}")


def _target(world: str, learner: str, rate: float, ratio: float | None) -> tuple[str, str]:
    if (world, learner) not in TARGETS:
        return "", ""
    least, times = TARGETS[world, learner]
    text = f">= {least:,} steps/s" + (f", >= {times:g}x the peer" if times else "")
    met = rate >= least and (times is None or (ratio is not None and ratio >= times))
    return text, "met" if met else "NOT met"


def _rate(figures: dict[str, Any]) -> str:
    return f"{figures['steps_per_s']:,.0f}" if "steps_per_s" in figures else "failed"


def _ratio(ratio: float | None) -> str:
    return f"{ratio:.2f}x" if ratio is not None else "-"


# -- the reference suites' wall clock projected ----------------------------------------------------


def project(rates: dict[str, dict[str, float]], jobs: int) -> dict[str, Any]:
    """Each suite's runs (tasks x learners x seeds at their budgets) at the measured rates, over ``jobs`` cores."""
    from ot_bench.leaderboard import reproduce

    projections: dict[str, Any] = {}
    print(f"\nThe reference suites (leaderboard/reproduce.toml) projected from these rates, {jobs} runs at once")
    print("(ot-bench reproduce runs one process per core; a suite takes at least its longest run).")
    print("Ours stops once its composed agent is solved: its share is an upper bound.")
    for name, suite in reproduce.suites().items():
        world = suite.world
        if world not in TASKS or name != world:
            continue  # the CI reference is no learning comparison
        missing = [learner for learner in suite.learners if learner not in rates.get(world, {})]
        if world not in rates:
            print(f"{name:<9} not projected: {world} was not measured in this run (--worlds)")
            continue
        if missing:
            print(f"{name:<9} not projected: no rate measured for {', '.join(missing)} in {world}")
            continue
        per_learner = {
            learner: sum(suite.seeds * suite.budget_of(learner, task) for task in suite.tasks) / rates[world][learner]
            for learner in suite.learners
        }
        longest = max(
            suite.budget_of(learner, task) / rates[world][learner] for learner in suite.learners for task in suite.tasks
        )
        core_s = sum(per_learner.values())
        wall_s = max(core_s / jobs, longest)
        others = [task for task in suite.tasks if task != TASKS[world]]
        shares = ", ".join(f"{learner} {_hours(seconds)}" for learner, seconds in per_learner.items())
        print(
            f"{name:<9} {_hours(wall_s)} (h:mm) for {len(suite.tasks)} tasks x {len(suite.learners)} learners x "
            f"{suite.seeds} seeds; core time {_hours(core_s)} ({shares}); longest run {_hours(longest)}"
        )
        print(f"{'':<9} {TASKS[world]}'s rates used for {', '.join(others)}")
        projections[name] = {"wall_s": wall_s, "core_s": core_s, "longest_s": longest, "per_learner_s": per_learner,
                             "jobs": jobs, "rates_from": f"{world}/{TASKS[world]}"}  # fmt: skip
    if "hac" in rates.get("stacking", {}):
        seconds = HAC_PAPER_BUDGET / rates["stacking"]["hac"]
        print(
            f"HAC at the paper's {HAC_PAPER_BUDGET / 1e6:g}M steps on stack-3: {_hours(seconds)} a run "
            f"(target: under 0:45), 5 seeds {_hours(5 * seconds / min(jobs, 5))} on {min(jobs, 5)} cores"
        )
        projections["hac_paper_budget_s"] = seconds
    return projections


def _hours(seconds: float) -> str:
    minutes = round(seconds / 60)
    return f"{minutes // 60}:{minutes % 60:02d}"


# -- learning per step: ours at this commit against the shipped entries ---------------------------


def first_at_threshold(rows: list[dict[str, Any]], column: str) -> int | None:
    for row in rows:
        if row.get(column) not in (None, "") and float(row[column]) >= THRESHOLD:
            return int(row["env_steps"])
    return None


def learning(out: Path, worlds: list[str], jobs: int, entry_point: str, flags: list[str]) -> dict[str, Any]:
    """Ours with the suite's seeds and budget; steps to 0.9 composed success beside the shipped entry's."""
    import csv

    from ot_bench.leaderboard import reproduce

    suites, found = reproduce.suites(), {}
    for task in (task for task in LEARNING_TASKS if task.partition("/")[0] in worlds):
        world = task.partition("/")[0]
        suite = suites[world]
        budget, seeds = suite.budget_of("ours"), range(suite.seeds)
        runs = [out / "learning" / task.replace("/", "-") / "ours" / f"seed{seed}" for seed in seeds]

        def one(seed: int, run: Path, task: str = task, budget: int = budget) -> dict[str, Any]:
            if (run / "metrics.json").exists():
                return run_figures(run)  # finished earlier: read back
            resume = ["--resume"] if (run / "config.json").exists() else []
            figures = train(train_command(entry_point, task, "ours", seed, budget, run, flags) + resume, run)
            _progress(f"  {task} ours seed {seed}: {_rate(figures)} steps/s")
            return figures

        with ThreadPoolExecutor(jobs) as pool:  # threads, each waiting on its `ot-bench train` process
            results = list(pool.map(one, seeds, runs))
        ours = []
        for run, figures in zip(runs, results, strict=True):
            if "error" in figures:
                print(f"{run} failed: {figures['error']}")
            curve = run / "curve.csv"
            rows = list(csv.DictReader(curve.open(newline=""))) if curve.exists() else []
            ours.append(first_at_threshold(rows, "composed_success") if "error" not in figures else None)
        entry = json.loads((ENTRIES / world / task.partition("/")[2] / "ours.json").read_text())
        shipped = [first_at_threshold(r["curve"], "success") for r in entry["runs"]]
        found[task] = {"budget": budget, "ours": ours, "shipped": shipped, "runs": results,
                       "shipped_commit": entry["runs"][0]["commit"]}  # fmt: skip
    print(f"\nLearning per step: ours' steps to {THRESHOLD:g} composed success (median over the seeds that reached it)")
    print(f"{'task':<18} {'budget':>8} {'this commit':>24} {'shipped entry':>24}  steps/s now  per seed: now | shipped")
    for task, f in found.items():
        rates = [r["steps_per_s"] for r in f["runs"] if "steps_per_s" in r]
        print(
            f"{task:<18} {f['budget']:>8,} {_median_reached(f['ours']):>24} {_median_reached(f['shipped']):>24}  "
            f"{statistics.median(rates) if rates else 0:>11,.0f}  {_steps(f['ours'])} | {_steps(f['shipped'])}"
        )
    print("(shipped entries: leaderboard/entries/<world>/<task>/ours.json, trained at commit "
          + ", ".join(sorted({f["shipped_commit"][:10] for f in found.values()})) + ")")  # fmt: skip
    return found


def _median_reached(steps: list[int | None]) -> str:
    reached = [s for s in steps if s is not None]
    median = f"{statistics.median(reached):,.0f}" if reached else "-"
    return f"{median} ({len(reached)}/{len(steps)} seeds)"


def _steps(steps: list[int | None]) -> str:
    return " ".join("-" if s is None else f"{s / 1000:.0f}k" for s in steps)


# -- the whole run ---------------------------------------------------------------------------------


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def commit() -> str:
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False).stdout.strip()

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    return head + (" (with uncommitted changes)" if git("status", "--porcelain", "--untracked-files=no") else "")


def write_json(path: Path, figures: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
        json.dump(figures, f, indent=2)
    os.replace(f.name, path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", choices=list(TASKS), default=list(TASKS))
    parser.add_argument("--budget-scale", type=float, default=1.0, help="every budget times this (default 1)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: --budget-scale 0.1")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at once (default: one per core)")
    parser.add_argument("--learning", action="store_true", help="ours' learning per step against the shipped entries")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/learner_speed"), help="--learning's runs")
    parser.add_argument("--json", type=Path, help="write every figure to this file")
    parser.add_argument("--peer", choices=list(TASKS), help=argparse.SUPPRESS)
    parser.add_argument("--budget", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.peer:
        print(json.dumps(peer(args.peer, args.budget)))
        return 0

    entry_point = ot_bench()
    flags = thread_flag(entry_point)
    scale = 0.1 if args.quick else args.budget_scale
    command = " ".join(["ot-bench train TASK --learner L --budget B --seed S", *flags])
    figures: dict[str, Any] = {
        "commit": commit(), "cores": os.cpu_count(), "load_start": os.getloadavg()[0], "command": command,
    }  # fmt: skip
    print(f"learner speed at {figures['commit']}, {figures['cores']} cores, load average {figures['load_start']:.2f}")
    print(f"each run: `{command}` with OMP_NUM_THREADS=1", end="")
    print(f" (--learning: the suite's seeds, {args.jobs} at once)" if args.learning else ", seed 0, one at a time")
    if args.learning:
        figures["learning"] = learning(args.out, args.worlds, args.jobs, entry_point, flags)
    else:
        if scale != 1.0:
            print(f"budgets x{scale:g}" + (": a smoke run, its figures are not the bench's" if args.quick else ""))
        started = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="learner_speed-") as tmp:
            for world in args.worlds:
                _progress(f"{world}:")
                figures[world] = measure_world(world, scale, entry_point, flags, Path(tmp))
                print_world(world, figures[world])
        rates = {
            world: {learner: f["steps_per_s"] for learner, f in figures[world]["learners"].items() if "error" not in f}
            for world in args.worlds
        }
        figures["projection"] = project(rates, args.jobs)
        figures["bench_wall_s"] = time.perf_counter() - started
        print(f"\nthe bench took {figures['bench_wall_s'] / 60:.1f} minutes")
    figures["load_end"] = os.getloadavg()[0]
    print(f"load average at the end {figures['load_end']:.2f}")
    if args.json:
        write_json(args.json, figures)
        print(f"figures -> {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
