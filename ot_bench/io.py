"""Writing files so that a reader never sees half of one."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Write to a temporary file beside ``path`` and move it into place only if the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


@contextmanager
def atomic_directory(path: str | os.PathLike) -> Iterator[Path]:
    """Fill a fresh folder beside ``path``; it replaces ``path`` only if the block succeeds."""
    path = Path(path)
    staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        yield staging
        retired = _retired(path)
        restore_directory(path)  # a process killed between the two renames below left only the retired copy
        shutil.rmtree(retired, ignore_errors=True)  # one killed while removing it left it behind
        if path.exists():
            os.replace(path, retired)
        os.replace(staging, path)
        shutil.rmtree(retired, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        restore_directory(path)  # stopped between the two renames: the folder as it was
        raise


def _retired(path: Path) -> Path:
    return path.with_name(f".{path.name}.old")


def restore_directory(path: str | os.PathLike) -> None:
    """Put back the copy :func:`atomic_directory` had moved aside, if a process was killed before the new one
    took its place: the folder is then as it was before that write."""
    path = Path(path)
    if not path.exists() and _retired(path).is_dir():
        os.replace(_retired(path), path)


def remove_staging(path: str | os.PathLike) -> None:
    """Remove the half-filled folders that :func:`atomic_directory` writes of ``path`` and a killed process left
    beside it (a replay memory's checkpoint can hold hundreds of MB).  Only for the process that owns ``path``: a
    staging folder may be another writer's, still filling."""
    path = Path(path)
    for staging in path.parent.glob(f".{path.name}.*"):
        if staging != _retired(path) and staging.is_dir():
            shutil.rmtree(staging, ignore_errors=True)


def safe_filename(name: str) -> str:
    """``name`` with every character but letters, digits, ``-``, ``_`` and ``.`` replaced by ``-``."""
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in name)


def write_json(path: str | os.PathLike, data: object) -> None:
    with atomic_write(path, "w") as f:
        json.dump(data, f, indent=2, sort_keys=True)
        f.write("\n")
