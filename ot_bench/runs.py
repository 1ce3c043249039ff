"""Run directories: what one training run leaves on disk, and the only thing later tools read.

``config.json`` (task, learner, every hyperparameter, seed, suite version,
git commit, hardware), ``curve.csv`` (one row per evaluation), ``metrics.json``
(the final figures), ``checkpoint/`` (what resuming needs) and ``timing.json``
(the training time the checkpoint cost, so a resumed run's runtime covers all
of it).  Every file is replaced atomically, so an interrupted run leaves the
last complete state.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import platform
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .io import atomic_write, write_json

PROVENANCE_KEYS = ("suite_version", "git_commit", "hardware", "started")


def provenance() -> dict[str, Any]:
    """The suite version, the source's git commit (with ``-dirty`` for local changes) and the machine."""
    import numpy
    import torch

    source = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "-C", str(source), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
        commit += "-dirty" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown (not a git checkout)"
    return {
        "suite_version": __version__,
        "git_commit": commit,
        "hardware": {
            "machine": platform.machine(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": numpy.__version__,
            "torch": torch.__version__,
        },
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def timed_steps(figures: dict[str, Any]) -> int:
    """The training steps that ``figures["wall_clock_s"]`` covers (``timing.json``'s or ``metrics.json``'s);
    metrics written before ot-bench kept ``timed_steps`` give it as their rate times their time."""
    return figures.get("timed_steps", round(figures.get("steps_per_s", 0.0) * figures.get("wall_clock_s", 0.0)))


class RunDirectory:
    """One run's folder.  :meth:`create` starts one; with ``resume`` it reopens an existing one."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.checkpoint = self.path / "checkpoint"

    @classmethod
    def create(cls, path: str | os.PathLike, config: dict[str, Any], resume: bool = False) -> RunDirectory:
        run = cls(Path(path))
        config_file = run.path / "config.json"
        if config_file.exists():
            if not resume:
                raise FileExistsError(
                    f"{run.path} already holds a run: pass --resume to continue it, or choose another --out"
                )
            saved = run.config
            mismatched = sorted(k for k in config if saved.get(k) != config[k])
            if mismatched:
                raise ValueError(f"cannot resume {run.path}: its config differs in {', '.join(mismatched)}")
            return run
        if resume:
            raise FileNotFoundError(f"nothing to resume in {run.path}: it holds no config.json")
        run.path.mkdir(parents=True, exist_ok=True)
        write_json(config_file, {**config, **provenance()})
        return run

    @property
    def config(self) -> dict[str, Any]:
        return json.loads((self.path / "config.json").read_text())

    def curve(self) -> list[dict[str, str]]:
        file = self.path / "curve.csv"
        if not file.exists():
            return []
        with open(file, newline="") as f:
            return list(csv.DictReader(f))

    def write_curve(self, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        with atomic_write(self.path / "curve.csv", "w") as f:
            f.write(text.getvalue())

    def write_metrics(self, metrics: dict[str, Any]) -> None:
        write_json(self.path / "metrics.json", metrics)

    def timing(self) -> dict[str, float]:
        """The training time kept so far: ``wall_clock_s`` and the ``timed_steps`` it covers.

        Runs that ot-bench 0.1.0 trained before it kept ``timing.json`` carry their
        last segment's time in ``metrics.json`` only; a resume counts from there,
        and the steps before it stay untimed.
        """
        for name in ("timing.json", "metrics.json"):
            file = self.path / name
            if file.exists():
                kept = json.loads(file.read_text())
                return {"wall_clock_s": kept.get("wall_clock_s", 0.0), "timed_steps": timed_steps(kept)}
        return {"wall_clock_s": 0.0, "timed_steps": 0}

    def write_timing(self, wall_clock_s: float, timed_steps: int) -> None:
        write_json(self.path / "timing.json", {"wall_clock_s": round(wall_clock_s, 1), "timed_steps": timed_steps})
