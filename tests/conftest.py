"""Test-wide settings.

Hypothesis: no per-example deadline (the first example of a test may pay for a numba compilation,
and tests never assert wall-clock times) and derandomized, so every CI run draws the same examples.
"""

from hypothesis import settings

settings.register_profile("project", deadline=None, derandomize=True, max_examples=100)
settings.load_profile("project")
