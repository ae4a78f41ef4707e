"""The paper's baseline global planners: weighted A*, PSO (Algorithm 1) and RRT (Fig. 3)."""
