"""Shared fixtures: every test module imports ot_bench, which registers the environments."""

import ot_bench  # noqa: F401
