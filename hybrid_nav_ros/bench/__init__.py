"""Benchmark suites of ``hybrid-nav bench`` (SPEC §6, §8.3): runs, metrics, report.

Benchmarks print and publish figures (docs/benchmarks.md); they are not timed tests.
"""
