"""Suite-wide settings for hypothesis.

The ``suite`` profile (the default, and CI's) has no deadline, because CI machines are
shared and busy, and is derandomized: every run draws the same examples, so a red CI run is
a regression, never the luck of the draw.  ``HYPOTHESIS_PROFILE=explore`` draws fresh random
examples (and more of them) to hunt for new counterexamples; add what it finds as an
``@example``.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "suite",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile(
    "explore",
    deadline=None,
    max_examples=1000,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))
