"""The one counter that every Mesh, Camera and Transform takes its version from.

A Scene keys its caches on the versions of the objects it holds
(``scene.py``'s notes); drawing them from one process-wide counter makes a
version name one state of one object, whatever its kind.
"""

from __future__ import annotations

import itertools

_counter = itertools.count(1)


def new_version() -> int:
    """A version no object of this process has had before."""
    return next(_counter)
