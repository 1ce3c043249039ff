"""Craft throughput beside MiniGrid's, measured in the same run.

    pip install -e ".[bench]"          # MiniGrid, for the comparison only
    python bench/craft_throughput.py   # about a minute

Each workload runs in its own process pinned to one core, three times; the
median rate is printed with the process's peak resident memory, the part of
it above the process after its imports (the env, its package and the
pre-drawn actions) and the peak of the memory allocated while stepping
(tracemalloc, in a separate pass, as tracing slows the stepping).  Actions are random, drawn before the clock
starts, and resets are included.  Workloads:

* ``craft``: ``gymnasium.make("ot_bench/Craft-GetGold-v0")`` (Gymnasium's
  default wrappers included), one env;
* ``craft-vector``: :class:`CraftVectorEnv` with 1024 worlds (steps counted per world);
* ``minigrid``: ``gymnasium.make("MiniGrid-DoorKey-8x8-v0")``, one env.

Targets (issue 2): Craft at least 100k steps/s and 25x MiniGrid; the vector
env at least 2M steps/s on one core, under 100 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc

WORKLOADS = ("craft", "craft-vector", "minigrid")
SECONDS = 3.0  # per measurement
WORLDS = 1024


def build(workload: str):
    """(step function over pre-drawn actions, steps per call, the pre-drawn actions)."""
    import gymnasium as gym
    import numpy as np

    rng = np.random.default_rng(0)
    if workload == "craft-vector":
        from ot_bench.envs.craft import CraftVectorEnv

        env = CraftVectorEnv(WORLDS, "get-gold")
        env.reset(seed=0)
        actions = rng.integers(0, 5, (4096, WORLDS), dtype=np.uint8)
        return lambda a: env.step(a), WORLDS, actions

    if workload == "craft":
        import ot_bench  # noqa: F401  (registers the ids)

        env = gym.make("ot_bench/Craft-GetGold-v0")
    else:
        import minigrid  # noqa: F401  (registers the ids)

        env = gym.make("MiniGrid-DoorKey-8x8-v0")
    env.reset(seed=0)
    actions = rng.integers(0, env.action_space.n, 1 << 20).tolist()

    def step(action):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    return step, 1, actions


def measure(workload: str) -> dict:
    """One process's figures for one workload (run by the parent in a fresh, pinned process)."""
    import gymnasium  # noqa: F401  (imports before the baseline: they are not the env's memory)
    import numpy  # noqa: F401

    rss_imports = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    step, per_call, actions = build(workload)
    calls = 0
    start = time.perf_counter()
    while time.perf_counter() - start < SECONDS:
        for action in actions[calls % len(actions) : calls % len(actions) + 256]:
            step(action)
        calls += 256
    elapsed = time.perf_counter() - start
    rss_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    tracemalloc.start()
    for action in actions[:2048]:
        step(action)
    traced_peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return {
        "steps_per_s": calls * per_call / elapsed,
        "peak_rss_mb": rss_peak,
        "env_rss_mb": rss_peak - rss_imports,
        "traced_peak_mb": traced_peak,
    }


def run_child(workload: str) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, __file__, "--child", workload], capture_output=True, text=True, env=env, check=False
    )
    if result.returncode != 0:
        raise RuntimeError(f"{workload} failed:\n{result.stderr.strip()}")
    return json.loads(result.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", choices=WORKLOADS, help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.child:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        print(json.dumps(measure(args.child)))
        return 0

    try:
        import minigrid  # noqa: F401
    except ImportError:
        print("MiniGrid is not installed: pip install -e '.[bench]' (it is the named peer)", file=sys.stderr)
        return 2

    figures = {}
    for workload in WORKLOADS:
        runs = [run_child(workload) for _ in range(args.repeats)]
        rate = statistics.median(r["steps_per_s"] for r in runs)
        figures[workload] = {**max(runs, key=lambda r: r["peak_rss_mb"]), "steps_per_s": rate}

    print(f"{'workload':<14} {'steps/s':>12} {'peak RSS MB':>12} {'env RSS MB':>11} {'stepping MB':>12}")
    for workload, f in figures.items():
        print(
            f"{workload:<14} {f['steps_per_s']:>12,.0f} {f['peak_rss_mb']:>12.1f} "
            f"{f['env_rss_mb']:>11.1f} {f['traced_peak_mb']:>12.2f}"
        )
    peer = figures["minigrid"]["steps_per_s"]
    single, vector = figures["craft"]["steps_per_s"], figures["craft-vector"]["steps_per_s"]
    print(f"\nCraft single env / MiniGrid-DoorKey-8x8: {single / peer:.1f}x  (target >= 25x, >= 100k steps/s)")
    print(f"Craft vector env (1024 worlds) / MiniGrid-DoorKey-8x8: {vector / peer:.0f}x  (target >= 2M steps/s)")
    print(f"Craft vector env / Craft single env: {vector / single:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
