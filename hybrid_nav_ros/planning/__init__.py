"""Planning: exact shortest paths among the inflated obstacles (evaluation and, later, plans)."""
