"""Local escape controllers (paper Fig. 4, 5): the shared interface and the rule."""
