"""The thread pool and instruction set the kernels run on."""

from __future__ import annotations

import os
import warnings
from typing import List

from . import _arrays, _core

__all__ = ["set_num_threads", "get_num_threads", "isa", "supported_isas"]


def set_num_threads(n: int) -> None:
    """Set how many threads the kernels use; 0 restores the default.

    The default is the environment variable ``SPHEREMAP_NUM_THREADS`` if set,
    else the number of cores. Inputs of fewer than 65536 items run on the
    calling thread, except a float32 ``sphere_texcoords`` call of 16384
    vertices or more while no other is running, which the calling thread
    shares with the pool's workers. The pool is spheremap's own and does not affect other
    libraries' thread pools.

    At most 8 threads per core are allowed (more only add start-up time:
    every thread starts when the pool is built): a larger ``n`` raises
    ``ValueError``, and a larger ``SPHEREMAP_NUM_THREADS`` is capped. When
    the threads cannot be started, ``RuntimeError`` is raised and the
    previous pool stays in use.

    A process forked from one that used the pool (``multiprocessing`` with
    the ``fork`` start method, say) starts a pool of its own at its first
    parallel call: the parent's threads do not exist in the child.

    Examples
    --------
    >>> import spheremap
    >>> spheremap.set_num_threads(1)
    >>> spheremap.get_num_threads()
    1
    >>> spheremap.set_num_threads(0)
    """
    count = _arrays.index("n", n)
    if count < 0:
        raise ValueError(f"n must be a non-negative integer, got {count}")
    if count > 1 << 31:  # the core states the exact cap; this keeps count in range
        raise ValueError(f"n must be at most 8 threads per core, got {count}")
    _core.set_num_threads(count)


def get_num_threads() -> int:
    """The number of threads the kernels use."""
    return int(_core.get_num_threads())


def isa() -> str:
    """The instruction set chosen at run time: ``"avx512"``, ``"avx2"``, ``"sse2"``, ``"neon"`` or ``"scalar"``.

    The widest one the CPU supports (on aarch64, ``"neon"``, its baseline),
    unless the environment variable ``SPHEREMAP_ISA`` names a narrower one
    (read once, at first use).
    """
    return str(_core.isa())


def supported_isas() -> List[str]:
    """Every instruction set this CPU can run, narrowest first."""
    return list(_core.supported_isas())


_ISAS = ("scalar", "neon", "sse2", "avx2", "avx512")


def _check_environment() -> None:
    """Warn (RuntimeWarning) about a SPHEREMAP_NUM_THREADS or SPHEREMAP_ISA the core will ignore.

    The core reads both once and falls back quietly on a value it cannot
    use; a user who set one means something by it, so say what was done.
    """
    threads = os.environ.get("SPHEREMAP_NUM_THREADS")
    if threads is not None and threads.strip():
        try:
            ok = int(threads.strip()) > 0
        except ValueError:
            ok = False
        if not ok:
            warnings.warn(
                f"SPHEREMAP_NUM_THREADS={threads!r} is not a positive whole number of threads; ignored, "
                f"using {os.cpu_count() or 1} (the cores)",
                RuntimeWarning,
                stacklevel=3,
            )
    name = os.environ.get("SPHEREMAP_ISA")
    if name is not None and name.strip():
        wanted = name.strip().lower()
        supported = supported_isas()
        if wanted not in _ISAS:
            warnings.warn(
                f"SPHEREMAP_ISA={name!r} is not an instruction set name; ignored, using {isa()} "
                f"(names: {', '.join(_ISAS)}; this CPU runs {', '.join(supported)})",
                RuntimeWarning,
                stacklevel=3,
            )
        elif wanted not in supported:
            warnings.warn(
                f"SPHEREMAP_ISA={name!r} cannot run on this CPU; ignored, using {isa()} "
                f"(this CPU runs {', '.join(supported)})",
                RuntimeWarning,
                stacklevel=3,
            )
