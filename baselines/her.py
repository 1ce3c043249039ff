"""her: option templates top-down with hindsight experience replay (the paper's "alongside expert help").

The learner of ``ours`` (:mod:`.ours`), each level's memory being
stable-baselines3's ``HerReplayBuffer`` (with the SMDP discounts kept): a
template transition is stored again with goals achieved later in its episode
and rewarded by the world's ``compute_reward``.  For goal-conditioned worlds
(stacking); its extra settings are ``configs/her/<world>.toml``.
"""

from __future__ import annotations

from .hierarchical import HierarchicalLearner


class OptionTemplatesHER(HierarchicalLearner):
    name = "her"
    families = ("hierarchical", "her")
    top_down = True
    hindsight = True
