"""Hypothesis settings of the property-based tests.

derandomize: the same examples on every run (CI must not flake on a new draw); database=None:
nothing written into the tree; deadline=None: the machine is shared and noisy. Example counts
are kept small (CI cost); raise max_examples locally to search harder.
"""

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

_COMMON = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
FAST = settings(max_examples=25, **_COMMON)
PLANS = settings(max_examples=20, **_COMMON)
seeds = st.integers(0, 2**31 - 1)
