"""Reference learners of ot-bench (imported as ``ot_bench.baselines``)."""
