"""Optional test dependencies: a missing one skips a test module, except in CI (``CI`` set), where it fails.

The test extra installs them all, so in CI a missing one is a broken
environment, not a reason to pass by skipping.
"""

from __future__ import annotations

import importlib
import os

import pytest


def need(module: str):
    """Import ``module``; outside CI a missing one skips the calling test module, in CI the ImportError stands."""
    if os.environ.get("CI"):
        return importlib.import_module(module)
    return pytest.importorskip(module)
