"""How many examples each fuzz test runs, by hypothesis profile (see conftest.py).

A fuzz test states its count for the ``dev`` and ``ci`` profiles and asks
:func:`examples` for it; the ``long`` profile gives every fuzz test
:data:`LONG_EXAMPLES`, and ``SPHEREMAP_FUZZ_EXAMPLES=N`` overrides both.
"""

from __future__ import annotations

import math
import os

#: The fuzz tests (tests/test_fuzz_api.py: 7, tests/test_render_fuzz.py: 2), and the long run's target.
FUZZ_TESTS = 9
LONG_TARGET = 1_000_000
LONG_EXAMPLES = math.ceil(LONG_TARGET / FUZZ_TESTS)
#: The ci profile's count for hypothesis tests that state none.
CI_EXAMPLES = 100


def examples(stated: int) -> int:
    """The example count of a fuzz test that states ``stated`` for dev and ci runs."""
    override = os.environ.get("SPHEREMAP_FUZZ_EXAMPLES")
    if override:
        return int(override)
    if os.environ.get("HYPOTHESIS_PROFILE") == "long":
        return LONG_EXAMPLES
    return stated
