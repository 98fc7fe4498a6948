"""Offline tools beside the nodes (CLI verbs, plots), built on the same core."""
