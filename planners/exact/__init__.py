"""Exact references: the tangent visibility graph and the optimal 2D planner."""
