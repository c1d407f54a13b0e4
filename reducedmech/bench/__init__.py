"""Benchmarks: reducedmech against the peers, the charts (issue: speed against accuracy)."""
