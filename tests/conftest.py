"""Suite-wide settings: hypothesis profiles, and the host name of Starlette's TestClient.

The ``suite`` profile (the default, and CI's) has no deadline, because CI machines are
shared and busy, and is derandomized: every run draws the same examples, so a red CI run is
a regression, never the luck of the draw.  ``HYPOTHESIS_PROFILE=explore`` draws fresh random
examples (and more of them) to hunt for new counterexamples; add what it finds as an
``@example``.
"""

from __future__ import annotations

import json
import os

from hypothesis import HealthCheck, settings

from backend.settings import LOOPBACK_HOSTS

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

# TestClient sends ``Host: testserver``; the product serves loopback names only, so the suite's
# servers (in this process and the ones it starts) also serve that one.
os.environ.setdefault(
    "PARKOUR_ALLOWED_HOSTS", json.dumps([*LOOPBACK_HOSTS, "testserver"], separators=(",", ":"))
)
