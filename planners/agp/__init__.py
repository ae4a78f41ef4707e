"""The Analytic Geometry-based Planner: 2D (Algorithm 3), 3D (Algorithm 4) and a refined variant."""
