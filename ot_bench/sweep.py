"""Sweeps: a grid of (task, learner, seed) trained into run directories, here or on a Ray cluster.

Each cell is one ``ot-bench train`` process with one thread (so a pool of N
cells keeps N cores busy, no more; ``torch_threads`` lets torch use more)
writing ``OUT/WORLD-TASK/LEARNER/seedS``.
A cell whose run is finished at the asked budget is skipped; an interrupted
one, or one finished at a smaller budget, resumes from its checkpoint.  A
failed cell's whole error output is kept in its folder (``error.log``).  With
``backend="ray"`` the same cells run as Ray tasks (``pip install
ot-bench[ray]``; ``ray.init(address=...)``): the workers need ot-bench
installed and ``OUT`` on a file system they share.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from subprocess import PIPE

from .io import atomic_write
from .learners import ENVIRONMENT as LEARNERS_ENVIRONMENT
from .learners import check_task, learner_class, portable_spec
from .registry import resolve

BACKENDS = ("local", "ray")
ERROR_LOG = "error.log"  # in a failed cell's run folder: the run's whole error output


@dataclass(frozen=True)
class Cell:
    """One run of a sweep."""

    task: str
    learner: str
    seed: int
    budget: int
    out: Path
    config: Path | None = None  # hyperparameters overriding the learner's defaults (ot-bench train --config)
    torch_threads: int = 1  # torch's intra-op threads (ot-bench train --torch-threads)
    learner_spec: str | None = None  # "module:Class" of a learner registered in the sweep's process, else None

    @property
    def name(self) -> str:
        return f"{self.task} {self.learner} seed {self.seed}"

    def state(self) -> str:
        """``done`` (finished at this budget or beyond), ``resume`` (a run to continue) or ``new``."""
        metrics = self.out / "metrics.json"
        if metrics.exists():
            try:
                finished = json.loads(metrics.read_text())
                if finished["budget"] >= self.budget:
                    return "done"
            except (ValueError, KeyError, TypeError):
                pass  # unreadable metrics: the checkpoint decides, as for an interrupted run
        return "resume" if (self.out / "config.json").exists() else "new"

    def command(self) -> list[str]:
        command = [sys.executable, "-m", "ot_bench.cli", "train", self.task, "--learner", self.learner]
        command += ["--seed", str(self.seed), "--budget", str(self.budget), "--out", str(self.out)]
        command += ["--torch-threads", str(self.torch_threads)]
        if self.config is not None:
            command += ["--config", str(self.config)]
        return command + (["--resume"] if self.state() == "resume" else [])


@dataclass(frozen=True)
class Result:
    cell: Cell
    status: str  # "skipped" (already done), "trained", "failed", or "stopped" (with the sweep)
    message: str = ""  # the last line of the run's output, or of its error output (all of it in ERROR_LOG)


def grid(
    tasks: Sequence[str], learners: Sequence[str], seeds: Sequence[int], budget: int, out: str | os.PathLike,
    config: str | os.PathLike | None = None, torch_threads: int = 1,
) -> tuple[list[Cell], list[str]]:  # fmt: skip
    """The cells of the sweep, and the (task, learner) pairs left out because the learner does not apply to the
    task (its world, or its number of agents; each as a sentence); an unknown task or learner is a ValueError
    naming the valid ones.  Learners are looked up in :mod:`ot_bench.learners`; ``torch_threads`` is each run's
    ``--torch-threads``."""
    specs = {}
    for learner in learners:
        learner_class(learner)  # an unknown name lists the valid ones
        specs[learner] = portable_spec(learner)  # each cell trains in a process of its own
    cells, left_out = [], []
    for task in tasks:
        world, name = resolve(task)
        for learner in learners:
            try:
                check_task(learner, task)
            except ValueError as reason:
                left_out.append(f"{task} {learner}: {reason}")
                continue
            for seed in seeds:
                folder = Path(out) / f"{world.name}-{name}" / learner / f"seed{seed}"
                file = Path(config).resolve() if config else None
                cells.append(Cell(task, learner, seed, budget, folder, file, torch_threads, specs[learner]))
    return cells, left_out


class Processes:
    """The train processes of a sweep's cells, so that a stopped sweep stops them (they would go on training
    without it) and starts no more."""

    def __init__(self) -> None:
        self.running: set[subprocess.Popen] = set()
        self.stopped = False
        self.lock = threading.Lock()

    def run(self, command: list[str], environment: dict[str, str]) -> subprocess.CompletedProcess | None:
        """``command``'s outcome, its output captured; None if the sweep was stopped before or while it ran."""
        with self.lock:
            if self.stopped:
                return None
            process = subprocess.Popen(command, env=environment, stdout=PIPE, stderr=PIPE, text=True)
            self.running.add(process)
        try:
            stdout, stderr = process.communicate()
        finally:
            with self.lock:
                self.running.discard(process)
        return None if self.stopped else subprocess.CompletedProcess(command, process.returncode, stdout, stderr)

    def stop(self, grace: float = 30.0) -> None:
        """SIGTERM to every running cell (each cleans up what it was writing), SIGKILL to one still running after
        ``grace`` seconds."""
        with self.lock:
            self.stopped = True
            running = list(self.running)
        for process in running:
            process.terminate()
        for process in running:
            try:
                process.wait(grace)
            except subprocess.TimeoutExpired:
                process.kill()


def run_cell(cell: Cell, processes: Processes | None = None) -> Result:
    """Train one cell in its own process (one thread), unless it is done; ``processes``: the sweep's."""
    if cell.state() == "done":
        return Result(cell, "skipped", "finished already")
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}
    if cell.learner_spec is not None:  # registered in the sweep's process: the cell's must be told of it
        told = [environment.get(LEARNERS_ENVIRONMENT, ""), f"{cell.learner}={cell.learner_spec}"]
        environment[LEARNERS_ENVIRONMENT] = ",".join(filter(None, told))
    finished = (processes or Processes()).run(cell.command(), environment)
    if finished is None:
        return Result(cell, "stopped", "the sweep was stopped; the same sweep resumes it")
    log = cell.out / ERROR_LOG
    if finished.returncode == 0:
        log.unlink(missing_ok=True)  # an earlier attempt's
        lines = finished.stdout.strip().splitlines()
        return Result(cell, "trained", lines[-1] if lines else "")
    # a crash's last line is rarely all of it (a native library's abort names its source line last): keep it all
    log.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(log, "w") as f:
        f.write(finished.stderr)
    lines = finished.stderr.strip().splitlines()
    last = lines[-1] if lines else f"exit code {finished.returncode}"
    return Result(cell, "failed", f"{last} (its whole error output: {log})")


def sweep(
    cells: Sequence[Cell], jobs: int | None = None, backend: str = "local", address: str | None = None,
    on_result: Callable[[Result], None] = lambda result: None,
) -> list[Result]:  # fmt: skip
    """Run ``cells``: ``jobs`` at once here (default one per core), or as Ray tasks of one CPU each."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
    if backend == "ray":
        return _ray_sweep(cells, address, on_result)
    results, processes = [], Processes()
    with ThreadPoolExecutor(jobs or os.cpu_count() or 1) as pool:  # threads, each waiting on its train process
        try:
            for result in pool.map(partial(run_cell, processes=processes), cells):
                on_result(result)
                results.append(result)
        except BaseException:  # Ctrl-C, SIGTERM (ot-bench's handler raises), a failing on_result: the runs stop too
            pool.shutdown(wait=False, cancel_futures=True)
            processes.stop()
            raise
    return results


def _ray_sweep(cells: Sequence[Cell], address: str | None, on_result: Callable[[Result], None]) -> list[Result]:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install 'ot-bench[ray]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(run_cell)
    pending = {remote.remote(cell): cell for cell in cells}
    results = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        cell = pending.pop(ready[0])
        try:
            result = ray.get(ready[0])
        except ray.exceptions.RayError as error:  # a lost worker fails its cell, not the sweep
            result = Result(cell, "failed", f"ray: {type(error).__name__}: {error}")
        on_result(result)
        results.append(result)
    return sorted(results, key=lambda result: cells.index(result.cell))
