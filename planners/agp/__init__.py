"""The Analytic Geometry-based Planner: 2D (Algorithm 3) and 3D (Algorithm 4)."""
