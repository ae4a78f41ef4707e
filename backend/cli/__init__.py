"""The ``parkour`` command-line interface."""
