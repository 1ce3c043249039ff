"""The worlds of ot-bench, one folder each (imported as ``ot_bench.envs``); importing registers them."""

from . import craft, football, stacking

__all__ = ["craft", "football", "stacking"]
