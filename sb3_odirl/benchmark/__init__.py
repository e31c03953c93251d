"""Benchmarks: scripts that measure and write results with their provenance (never timed tests)."""
