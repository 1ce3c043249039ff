"""The ot-bench leaderboard (imported as ``ot_bench.leaderboard``).

``entries/WORLD/TASK/METHOD.json``: the shipped entries, one run record per task
and method (``ot_bench/record.schema.json``), each written by ``ot-bench submit``
from real runs; ``board``: loading them beside the user's runs and ranking them
per task (rliable's IQM and stratified bootstrap CIs, normalized scores);
``aggregate``: across tasks, per world and for the suite (rliable's aggregate
metrics); ``tables``: the tables as text, Markdown and HTML; ``html``: the
static page.
"""
