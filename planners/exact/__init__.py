"""Exact references: the tangent visibility graph, the optimal 2D planner and the taut string."""
