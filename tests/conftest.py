"""Test-suite settings: property-based tests draw the same examples on every run.

Hypothesis is derandomised so that CI is reproducible (a failure seen once is seen again);
set ``HYPOTHESIS_PROFILE=explore`` to search with fresh random examples locally.
"""

import os

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
