"""Hypothesis profiles, chosen by the HYPOTHESIS_PROFILE environment variable.

- ``dev`` (the default): random examples, the counts each test states, the
  example database in ``.hypothesis/`` (a failure found once is tried first
  next time).
- ``ci``: the same counts, derandomized (every run tries the same examples,
  so a red CI run is reproducible and a green one is not luck), no database,
  and the failing example printed as a blob to reproduce it with
  ``@reproduce_failure``. ``scripts/test.sh`` and ``.ci/run`` may set it.
- ``long``: the nightly fuzz run, random, :data:`fuzzing.LONG_EXAMPLES` examples
  per fuzz test (the nine of ``tests/test_fuzz_api.py`` and
  ``tests/test_render_fuzz.py`` make over 1e6 in all); the database is kept,
  so a crash it finds is replayed first by every later run::

      HYPOTHESIS_PROFILE=long nice .venv/bin/python -m pytest -q -p no:cacheprovider \\
          --hypothesis-show-statistics tests/test_fuzz_api.py tests/test_render_fuzz.py

  ``SPHEREMAP_FUZZ_EXAMPLES=N`` sets the count per fuzz test in any profile
  (a shorter run of the long profile, say).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

import fuzzing

_SLOW = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]

# Each profile starts from Hypothesis's own defaults: a profile registered
# without a parent inherits whatever is loaded, and Hypothesis loads its
# built-in "ci" profile (derandomized, no database) where CI is set, which
# would make the nightly run derandomized too.
_DEFAULTS = settings.get_profile("default")
settings.register_profile("dev", parent=_DEFAULTS, deadline=None)
settings.register_profile("ci", parent=_DEFAULTS, derandomize=True, database=None, deadline=None, print_blob=True,
                          max_examples=fuzzing.CI_EXAMPLES)
settings.register_profile("long", parent=_DEFAULTS, deadline=None, max_examples=fuzzing.LONG_EXAMPLES,
                          suppress_health_check=_SLOW)

_profile = os.environ.get("HYPOTHESIS_PROFILE", "dev")
if _profile not in ("dev", "ci", "long"):
    raise RuntimeError(f"HYPOTHESIS_PROFILE must be dev, ci or long, got {_profile!r}")
settings.load_profile(_profile)
