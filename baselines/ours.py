"""ours: option templates, learning a hierarchy top-down (the paper's method).

Level 1 learns the task with the option templates of its subtasks, then each
lower level with the templates of the level below, then the levels compose:
each learned policy takes the place of the template it stood in for.  Template
transitions are discounted by ``gamma ** d`` with the expected horizon ``d``
(the paper's A.2.3).  The machinery is :class:`~ot_bench.baselines.hierarchical.HierarchicalLearner`.
"""

from __future__ import annotations

from .hierarchical import HierarchicalLearner


class OptionTemplates(HierarchicalLearner):
    name = "ours"
    top_down = True
