"""The ot-bench leaderboard (imported as ``ot_bench.leaderboard``).

``entries/WORLD/TASK/METHOD.json``: the shipped entries, one run record per task
and method (``ot_bench/record.schema.json``), each written by ``ot-bench submit``
from real runs; ``board``: loading them beside the user's runs and ranking them
(rliable's IQM and stratified bootstrap CIs); ``html``: the static page.
"""
