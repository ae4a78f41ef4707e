"""Pure, numpy-vectorised path planners and controllers (no I/O, web or hardware imports)."""
