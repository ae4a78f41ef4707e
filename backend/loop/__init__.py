"""The closed loop, once per camera frame: frame → perception → navigator → field command → coils,
with the worker runner that drives it at camera rate and its safety paths (paper Fig. 1)."""
