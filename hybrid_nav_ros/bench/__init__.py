"""Benchmark suites of ``hybrid-nav bench``: runs, metrics, report (docs/benchmarks.md).

The baselines are those of docs/controller.md §6.

Benchmarks print and publish figures (docs/benchmarks.md); they are not timed tests.
"""
