"""Scene and plan figures (matplotlib, Agg backend) in the style of the paper's Fig. 2."""
