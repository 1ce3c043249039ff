"""Keep a reference rerun's finished runs in this folder, committed, so that losing a machine loses only runs in flight.

    python reference-runs/keep.py --runs ../suite/runs/reproduce --every 600   # copy and commit every 10 minutes
    python reference-runs/keep.py --runs ../suite/runs/reproduce               # once
    python reference-runs/keep.py --runs ../suite/runs/reproduce --restore     # back into a fresh checkout's runs

A run is finished once its ``metrics.json`` is written; an anchor's record once
every run in it is complete.  Only their small files are kept (no
checkpoints): ``ot-bench reproduce`` skips a finished run without one.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN_FILES = ("config.json", "curve.csv", "metrics.json", "timing.json")
OWN_FILES = ("README.md", "keep.py")


def finished(runs: Path) -> Iterator[Path]:
    """The files of every finished run and anchor record under ``runs``."""
    for metrics in runs.glob("**/metrics.json"):
        if "checkpoint" not in metrics.relative_to(runs).parts:
            yield from (metrics.parent / name for name in RUN_FILES if (metrics.parent / name).exists())
    for record in runs.glob("anchors/*/*.json"):
        try:
            made = json.loads(record.read_text())
        except ValueError:  # being written
            continue
        if made.get("runs") and all(run.get("status") == "complete" for run in made["runs"]):
            yield record


def keep(runs: Path) -> int:
    """Copies the finished files that are new or changed here and commits them; returns how many."""
    copied = 0
    for source in finished(runs):
        target = HERE / source.relative_to(runs)
        if not target.exists() or target.read_bytes() != source.read_bytes():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            copied += 1
    if copied:
        count = sum(1 for _ in HERE.glob("**/metrics.json"))
        subprocess.run(["git", "add", "."], cwd=HERE, check=True)
        message = f"reference-runs: {count} finished runs"
        subprocess.run(["git", "commit", "-q", "-m", message, "--", "."], cwd=HERE, check=True)
    return copied


def restore(runs: Path) -> int:
    """Copies every kept file into ``runs`` where it is missing; returns how many."""
    restored = 0
    for path in sorted(HERE.glob("**/*")):
        if path.is_file() and path.relative_to(HERE).as_posix() not in OWN_FILES and "__pycache__" not in path.parts:
            target = runs / path.relative_to(HERE)
            if not target.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(path, target)
                restored += 1
    return restored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True, help="the rerun's `ot-bench reproduce --out` folder")
    parser.add_argument("--every", type=float, help="keep going: seconds between copies")
    parser.add_argument("--restore", action="store_true", help="copy the kept runs back into --runs")
    args = parser.parse_args()
    if args.restore:
        print(f"{restore(args.runs)} files restored into {args.runs}")
        return
    while True:
        print(f"{time.strftime('%H:%M:%S')} {keep(args.runs)} files kept", flush=True)
        if args.every is None:
            return
        time.sleep(args.every)


if __name__ == "__main__":
    main()
