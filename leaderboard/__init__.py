"""The ot-bench leaderboard (imported as ``ot_bench.leaderboard``)."""
