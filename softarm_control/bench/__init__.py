"""Benchmarks for the results report."""
