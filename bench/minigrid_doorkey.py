"""MiniGrid DoorKey: ours (option templates, top-down) beside unmodified stable-baselines3 PPO and DQN.

    pip install minigrid stable-baselines3              # (the world itself is installed by the script where it is not)
    python bench/minigrid_doorkey.py                    # doorkey-16x16, 5 seeds of each method, 300k steps each
    python bench/minigrid_doorkey.py --methods dqn --peer-budget 200000   # one method, another budget
    python bench/minigrid_doorkey.py --task doorkey-8x8 --budget 200000
    python bench/minigrid_doorkey.py --report           # the figures of the finished runs only

On one core each run takes 7-12 minutes (16x16; ours stops once solved).

What it measures: the environment steps each method takes to reach 0.9 success
on the world's evaluation protocol (30 episodes on the first 30 of
``ot_bench.evaluation.EVALUATION_SEEDS``, MiniGrid's step limit of 10 x size^2),
per seed, and their median; how many seeds reached it; for those that did not,
the budget they spent.  Every run is one process at a time, torch on one thread
(``OMP_NUM_THREADS=1``); run directories go to ``--out`` (``runs/bench/minigrid``):
a finished run is skipped, an interrupted ``ours`` run resumes from its checkpoint
and an interrupted peer run starts again (stable-baselines3 cannot restore an
episode in progress).

* ``ours``: ``ot-bench train minigrid/TASK --learner ours`` with the world's shipped
  config (``ot_bench_minigrid/configs/hierarchical.toml``): level 1 learns the task
  over the five scripted templates, level 2 each subtask with MiniGrid's primitive
  actions, then the levels compose and refine until the composed agent, acting
  with primitive actions only, reaches 0.9 (its steps count over all levels).
  Its evaluation is epsilon-greedy with epsilon 0.05, every 5,000 steps.
* ``ppo`` and ``dqn``: stable-baselines3's ``PPO("MlpPolicy", env)`` and
  ``DQN("MlpPolicy", env)`` with their default hyperparameters, unmodified, on
  ``gymnasium.make("MiniGrid-DoorKey-NxN-v0")`` wrapped in MiniGrid's own
  ``OneHotPartialObsWrapper`` and the world's ``FlatOneHotObservation`` (the one-hot
  egocentric 7x7 view flattened, 980 values, then the agent's direction one-hot, 4):
  exactly the observation ours sees, and MiniGrid's seven actions and reward.
  Evaluated on the same 30 worlds: PPO sampling its policy, DQN epsilon-greedy
  with its final epsilon (0.05, as ours).  A failing evaluation of 16x16 plays
  30 x 2,560 steps, so a peer is evaluated at every
  5,000 steps only while at least half of its last 20 training episodes succeeded
  (its training episodes play the policy it would be evaluated with, DQN's once its
  exploration has decayed: below half, 0.9 is out of reach), and so at the end
  too (a run that ends below it reports its training episodes' success instead).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

THRESHOLD = 0.9
EPISODES = 30  # the world's protocol: evaluation episodes
EVAL_EVERY = 5000  # steps between (gated) evaluations of a peer: the protocol's, as ours'
GATE, GATE_EPISODES = 0.5, 20
METHODS = ("ours", "ppo", "dqn")
EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "ot-bench-minigrid")


def arguments(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description="ours beside SB3 PPO and DQN on MiniGrid DoorKey")
    parser.add_argument("--task", default="doorkey-16x16", choices=("doorkey-8x8", "doorkey-16x16"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--budget", type=int, default=300_000, help="environment steps for ours (300k)")
    parser.add_argument("--peer-budget", type=int, default=300_000, help="steps for PPO and DQN (300k, as ours)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/minigrid"))
    parser.add_argument("--report", action="store_true", help="print the figures of the finished runs, train none")
    parser.add_argument("--peer", choices=("ppo", "dqn"), help=argparse.SUPPRESS)  # one peer run, in its process
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def run_dir(out: Path, task: str, method: str, seed: int) -> Path:
    return out / task / method / f"seed{seed}"


# -- training, one process at a time ---------------------------------------------------------------------------


def environment(out: Path) -> dict[str, str]:
    """The runs' environment: one thread; where the world is not installed here, the example package installed
    into ``OUT/site`` as a user's ``pip install --target`` would (its entry point found through ``PYTHONPATH``)."""
    variables = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}
    if importlib.util.find_spec("ot_bench_minigrid") is None:
        site = out / "site"
        if not (site / "ot_bench_minigrid").exists():
            install = [sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(site), EXAMPLE]
            subprocess.run(install, check=True)
        variables["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site.resolve()), os.environ.get("PYTHONPATH")]))
    return variables


def train(args: argparse.Namespace, method: str, seed: int) -> None:
    folder = run_dir(args.out, args.task, method, seed)
    if finished(folder, method):
        print(f"  {method} seed {seed}: finished already", flush=True)
        return
    if method == "ours":
        command = ["ot-bench", "train", f"minigrid/{args.task}", "--learner", "ours", "--seed", str(seed)]
        command += ["--budget", str(args.budget), "--out", str(folder), "--torch-threads", "1"]
        if (folder / "checkpoint").exists():
            command.append("--resume")
        elif folder.exists():
            shutil.rmtree(folder)  # interrupted before its first checkpoint: start again
    else:
        command = [sys.executable, __file__, "--peer", method, "--seed", str(seed), "--task", args.task]
        command += ["--peer-budget", str(args.peer_budget), "--out", str(args.out)]
    started = time.perf_counter()
    done = subprocess.run(command, env=environment(args.out), capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        print(f"  {method} seed {seed}: FAILED: {' | '.join(tail)}", flush=True)
        return
    print(f"  {method} seed {seed}: {summary(folder, method)} ({time.perf_counter() - started:.0f} s)", flush=True)


def finished(folder: Path, method: str) -> bool:
    return (folder / ("metrics.json" if method == "ours" else "result.json")).exists()


# -- a peer: unmodified stable-baselines3 ------------------------------------------------------------------------


def make_peer_env(task: str) -> Any:
    """MiniGrid's own env and one-hot wrapper, flattened with the direction: the observation ours sees."""
    import gymnasium as gym
    from minigrid.wrappers import OneHotPartialObsWrapper
    from ot_bench_minigrid import FlatOneHotObservation

    size = task.removeprefix("doorkey-")
    return FlatOneHotObservation(OneHotPartialObsWrapper(gym.make(f"MiniGrid-DoorKey-{size}-v0")))


def evaluate_peer(model: Any, method: str, task: str, rng: Any) -> float:
    """Success over the protocol's 30 worlds, played at once: PPO samples its policy, DQN is epsilon-greedy."""
    import numpy as np

    from ot_bench.evaluation import EVALUATION_SEEDS

    envs = [make_peer_env(task) for _ in range(EPISODES)]
    observations = [env.reset(seed=seed)[0] for env, seed in zip(envs, EVALUATION_SEEDS[:EPISODES], strict=True)]
    running, successes = list(range(EPISODES)), 0
    while running:
        batch = np.stack([observations[i] for i in running])
        actions, _ = model.predict(batch, deterministic=method == "dqn")
        for i, action in zip(list(running), actions, strict=True):
            if method == "dqn" and rng.random() < model.exploration_rate:
                action = rng.integers(envs[i].action_space.n)
            observations[i], _, terminated, truncated, _ = envs[i].step(int(action))
            if terminated or truncated:
                successes += bool(terminated)  # DoorKey terminates only on the goal
                running.remove(i)
    return successes / EPISODES


def peer(args: argparse.Namespace) -> None:
    import numpy as np
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    folder = run_dir(args.out, args.task, args.peer, args.seed)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([args.seed, 7])
    model = (PPO if args.peer == "ppo" else DQN)("MlpPolicy", make_peer_env(args.task), seed=args.seed, device="cpu")
    curve: list[dict[str, Any]] = []
    recent: list[bool] = []
    state = {"episodes": 0, "next": EVAL_EVERY, "reached": None}

    def point(steps: int) -> None:
        success = evaluate_peer(model, args.peer, args.task, rng)
        curve.append({"env_steps": steps, "episodes": state["episodes"], "success": success,
                      "train_success": sum(recent) / max(len(recent), 1)})  # fmt: skip
        if success >= THRESHOLD and state["reached"] is None:
            state["reached"] = steps

    class Protocol(BaseCallback):
        def _on_step(self) -> bool:
            for done, reward in zip(self.locals["dones"], self.locals["rewards"], strict=True):
                if done:
                    state["episodes"] += 1
                    recent.append(bool(reward > 0))
                    del recent[:-GATE_EPISODES]
            if self.num_timesteps >= state["next"]:
                state["next"] += EVAL_EVERY
                if recent and sum(recent) / len(recent) >= GATE:
                    point(self.num_timesteps)
            return state["reached"] is None  # reached: the run is over

    started = time.perf_counter()
    model.learn(total_timesteps=args.peer_budget, callback=Protocol())
    train_success = sum(recent) / max(len(recent), 1)
    if state["reached"] is None and train_success >= GATE:
        point(model.num_timesteps)  # the final policy, where it may be near the threshold
    result = {
        "method": args.peer, "task": args.task, "seed": args.seed, "budget": args.peer_budget,
        "env_steps": int(model.num_timesteps), "episodes": state["episodes"], "steps_to_threshold": state["reached"],
        "final_success": curve[-1]["success"] if curve else None, "final_train_success": train_success,
        "wall_clock_s": round(time.perf_counter() - started, 1), "curve": curve,
    }  # fmt: skip
    (folder / "result.json").write_text(json.dumps(result, indent=1))


# -- the figures --------------------------------------------------------------------------------------------------


def result(folder: Path, method: str) -> dict[str, Any] | None:
    """One finished run's figures: steps to the threshold (None: not reached), steps spent, budget, final success."""
    if not finished(folder, method):
        return None
    if method != "ours":
        return json.loads((folder / "result.json").read_text())
    metrics = json.loads((folder / "metrics.json").read_text())
    config = json.loads((folder / "config.json").read_text())
    with open(folder / "curve.csv") as f:
        rows = list(csv.DictReader(f))
    reached = next((int(r["env_steps"]) for r in rows if r["composed_success"] and
                    float(r["composed_success"]) >= THRESHOLD), None)  # fmt: skip
    return {
        "method": "ours", "steps_to_threshold": reached, "env_steps": metrics["env_steps"],
        "budget": metrics["budget"], "final_success": metrics["final_success"], "episodes": metrics["episodes"],
        "wall_clock_s": metrics["wall_clock_s"], "seed": config["seed"], "levels": metrics["levels"],
        "levels_learned": metrics["levels_learned"],
    }  # fmt: skip


def summary(folder: Path, method: str) -> str:
    found = result(folder, method)
    if found is None:
        return "not finished"
    reached = found["steps_to_threshold"]
    where = f"0.9 at {reached:,} steps" if reached is not None else f"not reached in {found['env_steps']:,} steps"
    final = found["final_success"]
    if final is None and method == "ours":  # not every level learned: no composed agent to evaluate
        return f"{where}, {found['levels_learned']} of {found['levels']} levels learned"
    if final is None:  # a peer that ended below the gate: its last training episodes
        return f"{where}, last {GATE_EPISODES} training episodes' success {found['final_train_success']:.2f}"
    return f"{where}, final success {final:.2f}"


def report(args: argparse.Namespace) -> dict[str, Any]:
    rows = {}
    print(f"\nminigrid/{args.task}: environment steps to {THRESHOLD} success ({EPISODES} evaluation episodes)")
    print(f"{'method':<6} {'reached':>8} {'median steps':>22}  per seed (steps to 0.9, or the budget spent)")
    for method in args.methods:
        found = [r for s in args.seeds if (r := result(run_dir(args.out, args.task, method, s), method))]
        if not found:
            continue
        reached = [r["steps_to_threshold"] for r in found if r["steps_to_threshold"] is not None]
        # A seed that did not reach counts at the steps it spent, above every seed that did.
        ranked = sorted((r["steps_to_threshold"], 0) if r["steps_to_threshold"] is not None else (r["env_steps"], 1)
                        for r in found)  # fmt: skip
        middle = ranked[(len(ranked) - 1) // 2 : len(ranked) // 2 + 1]
        if any(flag for _, flag in middle):
            budget = max(r["env_steps"] for r in found if r["steps_to_threshold"] is None)
            median = f"not reached in {budget:,}"
        else:
            median = f"{statistics.median(steps for steps, _ in middle):,.0f}"
        seeds = ", ".join(f"{r['steps_to_threshold']:,}" if r["steps_to_threshold"] is not None
                          else f"not in {r['env_steps']:,}" for r in found)  # fmt: skip
        print(f"{method:<6} {len(reached)}/{len(found):<6} {median:>22}  {seeds}")
        rows[method] = {"median": median, "reached": len(reached), "seeds": len(found), "runs": found}
    load = os.getloadavg()[0]
    print(f"(load average {load:.1f} on {os.cpu_count()} cores; runs in {args.out / args.task})")
    (args.out / f"summary-{args.task}.json").write_text(json.dumps(rows, indent=1))
    return rows


def main(argv: list[str] | None = None) -> int:
    args = arguments(argv)
    if args.peer:
        peer(args)
        return 0
    if not args.report:
        shutil.rmtree(args.out / "site", ignore_errors=True)  # installed afresh: the example as it is now
        print(f"minigrid/{args.task}: {', '.join(args.methods)}, seeds {args.seeds}; ours' budget {args.budget:,}, "
              f"the peers' {args.peer_budget:,}; load average {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
        for method in args.methods:
            for seed in args.seeds:
                train(args, method, seed)
    report(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
