"""Plugins: what installed packages offer ot-bench through entry points, worlds and learners alike.

A package offers ot-bench a world or a learner by declaring an entry point in
its own packaging, in the group of what it offers:

* ``ot_bench.worlds``: ``NAME = package.module:WORLD``, an
  :class:`ot_bench.registry.World` (or a function of no arguments that
  returns one) whose ``name`` is ``NAME``;
* ``ot_bench.learners``: ``NAME = package.module:Class``, a learner class
  (see :mod:`ot_bench.learners`).

In a ``pyproject.toml``::

    [project.entry-points."ot_bench.worlds"]
    minigrid = "ot_bench_minigrid.world:WORLD"

    [project.entry-points."ot_bench.learners"]
    my-learner = "my_package.learners:MyLearner"

(``[options.entry_points]`` in a ``setup.cfg``).  ot-bench offers its own
worlds and learners the same way.  This module is the one place that reads
the groups: :func:`offers` lists a group's entry points (importing nothing),
:func:`load` imports one.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Any

WORLDS = "ot_bench.worlds"
LEARNERS = "ot_bench.learners"


@dataclass(frozen=True)
class Offer:
    """One entry point: its name, what it points at (``module:attribute``) and the distribution declaring it."""

    name: str
    value: str
    distribution: str  # "ot-bench-minigrid 0.1.0"

    @property
    def module(self) -> str:
        return self.value.partition(":")[0].strip()


def offers(group: str) -> dict[str, Offer]:
    """Every entry point of ``group`` by name, nothing imported.

    Every distribution on the path is read, not only the first of each name (as
    ``entry_points()`` reads them): a stale ``ot_bench.egg-info`` left in a source
    checkout must not hide what the installed packages offer.  Of two entry
    points with one name, the first on the path wins.
    """
    found: dict[str, Offer] = {}
    for distribution in metadata.distributions():
        entries = distribution.entry_points.select(group=group)
        if not entries:
            continue
        source = f"{distribution.metadata['Name']} {distribution.version}"
        for entry in entries:
            found.setdefault(entry.name, Offer(entry.name, entry.value, source))
    return found


def load(spec: str) -> Any:
    """What ``"module:attribute.path"`` names, its module imported."""
    module, _, attributes = spec.partition(":")
    found: Any = importlib.import_module(module.strip())
    for attribute in filter(None, attributes.strip().split(".")):
        found = getattr(found, attribute)
    return found


def importing(module: str) -> bool:
    """Whether ``module`` or a package above it is being imported right now (its code still running).

    A plugin whose package imports ot-bench at its top is looked up while its own
    package is half imported: loading it then is retried later, not reported.
    """
    parts = module.split(".")
    for end in range(1, len(parts) + 1):
        found = sys.modules.get(".".join(parts[:end]))
        if found is not None and getattr(getattr(found, "__spec__", None), "_initializing", False):
            return True
    return False


def one_line(error: BaseException) -> str:
    """``Type: message`` on one line, for reporting a plugin that failed."""
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


__all__ = ["LEARNERS", "WORLDS", "Offer", "importing", "load", "offers", "one_line"]
