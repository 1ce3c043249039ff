"""What the throughput benchmarks share: each workload in a fresh process pinned to one core.

A benchmark script defines ``build(workload) -> (step, steps_per_call,
actions)`` and calls :func:`main`.  Its top level imports only the standard
library and this module, so that a peer's own virtual environment (one
without ot-bench) can run its workload too.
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
from collections.abc import Callable, Sequence
from typing import Any

SECONDS = 3.0  # per measurement
Build = Callable[[str], tuple[Callable, int, Sequence]]


def stepper(env: Any) -> Callable[[Any], None]:
    """One env step per call, resetting at each episode's end (resets count in the rate)."""
    env.reset(seed=0)

    def step(action: Any) -> None:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    return step


def measure(build: Build, workload: str) -> dict:
    """One process's figures for one workload: steps per second, peak memory."""
    import numpy  # noqa: F401  (imported before the baseline: not the env's memory)

    rss_imports = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    step, per_call, actions = build(workload)
    calls = 0
    start = time.perf_counter()
    while time.perf_counter() - start < SECONDS:
        offset = calls % len(actions)
        for action in actions[offset : offset + 256]:
            step(action)
        calls += len(actions[offset : offset + 256])
    elapsed = time.perf_counter() - start
    rss_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    tracemalloc.start()  # a separate pass: tracing slows the stepping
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


def run_child(script: str, workload: str, python: str = sys.executable) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    result = subprocess.run([python, script, "--child", workload], capture_output=True, text=True, env=env, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"{workload} failed:\n{result.stderr.strip()}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def main(
    script: str, build: Build, workloads: dict[str, str], repeats: int = 3, report: Callable[[dict], None] = print
) -> int:
    """Run every workload (name -> the Python that runs it) ``repeats`` times; print the table, then ``report``."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=repeats)
    args = parser.parse_args()
    if args.child:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        print(json.dumps(measure(build, args.child)))
        return 0

    figures = {}
    for workload, python in workloads.items():
        runs = [run_child(script, workload, python) for _ in range(args.repeats)]
        figures[workload] = {
            **max(runs, key=lambda r: r["peak_rss_mb"]),
            "steps_per_s": statistics.median(r["steps_per_s"] for r in runs),
        }
    print(f"{'workload':<16} {'steps/s':>12} {'peak RSS MB':>12} {'env RSS MB':>11} {'stepping MB':>12}")
    for workload, f in figures.items():
        print(
            f"{workload:<16} {f['steps_per_s']:>12,.0f} {f['peak_rss_mb']:>12.1f} "
            f"{f['env_rss_mb']:>11.1f} {f['traced_peak_mb']:>12.2f}"
        )
    print()
    report(figures)
    return 0
