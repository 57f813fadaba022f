"""What the benchmarks share: the machine's description, its other load, interleaved timing, tables.

Imported by the scripts beside it (``import harness``: they run with this
folder on ``sys.path``). Nothing here knows about spheremap.

* **Machine.** :func:`machine_info` describes the CPU, its SIMD flags,
  cores, caches and the compilers, as the tables' notes quote them;
  :func:`processor` is the short name a one-line footer gives.
* **Other load.** On a shared machine a concurrent build takes a core and
  the figures collapse: :class:`OtherLoad` measures how many cores other
  processes kept busy meanwhile (from ``/proc/stat``, minus this process's
  own CPU time and its children's), so such rows are visible instead of
  plausible; :func:`wait_for_idle` waits a while for the machine to calm
  down first.
* **Timing.** :func:`interleaved` takes the contenders' samples in turn
  (A B C A B C ...), so drift on the machine hits all of them alike
  (:func:`interleaved_times` for plain calls), and :func:`median_ratio`
  compares two contenders repeat by repeat.
* **Tables.** :func:`print_text_table` and :func:`print_markdown_table`.
"""

from __future__ import annotations

import functools
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Hashable, List, Mapping, NoReturn, Optional, Sequence, Tuple, TypeVar

K = TypeVar("K", bound=Hashable)


#: The exit status of a bench script that cannot run here for want of a peer (Mesa, a compiler), after one
#: line "skipped: why" on stdout; ``spheremap bench`` reports it as a skipped table (EX_TEMPFAIL).
SKIPPED = 75


def skip(why: str) -> "NoReturn":
    """Stop the script: it cannot run here. ``why`` is one line naming what is missing."""
    print(f"skipped: {why}", flush=True)
    raise SystemExit(SKIPPED)


def log(msg: str) -> None:
    """A progress line on stderr (the tables go to stdout)."""
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- #
# Machine description
# --------------------------------------------------------------------------- #

def _run(cmd: List[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return ""


def processor() -> str:
    """The processor as ``platform`` names it (often only the architecture on Linux)."""
    return platform.processor() or platform.machine()


def cpu_model() -> Optional[str]:
    """The CPU's model name from ``/proc/cpuinfo``, or None where there is none."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def machine_info() -> Dict[str, str]:
    """CPU, SIMD flags, cores, caches, gcc (and its -march=native), Python and numpy, by name."""
    import numpy as np

    info: Dict[str, str] = {}
    cpuinfo = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    fields: Dict[str, str] = {}
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    flags = set(fields.get("flags", "").split())
    info["cpu"] = fields.get("model name", platform.processor() or "unknown")
    info["simd flags"] = ", ".join(
        f"{f}={'yes' if f in flags else 'no'}" for f in ("avx2", "fma", "avx512f", "avx512vl")
    )
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    info["cores"] = f"{os.cpu_count()} logical, {usable} usable by this process"

    caches = []
    for index in sorted(Path("/sys/devices/system/cpu/cpu0/cache").glob("index*")):
        try:
            level = (index / "level").read_text().strip()
            kind = (index / "type").read_text().strip()
            size = (index / "size").read_text().strip()
        except OSError:
            continue
        if kind != "Instruction":
            caches.append(f"L{level} {size}")
    if caches:
        info["caches (as the OS reports them)"] = ", ".join(caches)

    march = ""
    for line in _run(["gcc", "-march=native", "-Q", "--help=target"]).splitlines():
        if line.strip().startswith("-march="):
            march = line.split()[-1]
    gcc = _run(["gcc", "--version"]).splitlines()
    info["gcc"] = (gcc[0] if gcc else "not found") + (f" (-march=native = {march})" if march else "")
    info["python"] = platform.python_version()
    info["numpy"] = np.__version__
    return info


def load_average() -> Tuple[float, float, float]:
    """The 1, 5 and 15 minute load averages, NaN where the system keeps none."""
    return os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3


# --------------------------------------------------------------------------- #
# Other load
# --------------------------------------------------------------------------- #

class OtherLoad:
    """CPU time other processes (and the hypervisor, as steal) took while we measured.

    On a shared 2-core machine a concurrent build takes a core, and a 2-thread
    run then waits at every barrier for a time slice: the figure collapses by
    orders of magnitude. This makes such rows visible instead of plausible.
    This process's own CPU time and that of its children that ended
    meanwhile (a benchmark run in a subprocess) are not other load.
    """

    TICK_S = 1.0 / os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 0.01

    def __init__(self) -> None:
        self.start = self._sample()

    @classmethod
    def _sample(cls) -> Optional[Tuple[float, float, float]]:
        try:
            ticks = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        except (OSError, ValueError):
            return None
        idle = ticks[3] + ticks[4]  # idle + iowait
        busy = sum(ticks[:8]) - idle  # user..steal; guest time is already inside user
        t = os.times()
        return time.perf_counter(), busy * cls.TICK_S, t.user + t.system + t.children_user + t.children_system

    def cores(self) -> float:
        """Average number of cores busy with other work since construction."""
        end = self._sample()
        if self.start is None or end is None or end[0] <= self.start[0]:
            return math.nan
        wall, busy, own = (e - s for e, s in zip(end, self.start))
        return max(0.0, (busy - own) / wall)


def wait_for_idle(limit_s: float, threshold: float = 0.25, sample_s: float = 0.5) -> float:
    """Wait up to ``limit_s`` for other processes to leave the cores; returns their load.

    The load is sampled over ``sample_s`` at a time until it is at most
    ``threshold`` cores or the time is up (each busy sample is logged).
    """
    deadline = time.perf_counter() + limit_s
    while True:
        meter = OtherLoad()
        time.sleep(sample_s)
        load = meter.cores()
        if not load > threshold or time.perf_counter() >= deadline:
            return load
        log(f"  waiting for the machine to go idle (other load {load:.2f} cores)")


# --------------------------------------------------------------------------- #
# Timing
# --------------------------------------------------------------------------- #

def timed(fn: Callable[[], object], calls: int = 1) -> float:
    """Seconds a call of ``fn`` took, on average over ``calls`` calls in a row."""
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls


def interleaved_times(calls: Mapping[K, Callable[[], object]], repeat: int, *, per_sample: int = 1) -> Dict[K, List[float]]:
    """Seconds per call of each of ``calls``, ``repeat`` samples each, interleaved (:func:`interleaved`).

    Warm the calls up first: first-use costs (pools, JIT, buffers) are not
    what a repeat should measure. ``per_sample`` calls make one sample.
    """
    return interleaved({key: functools.partial(timed, fn, per_sample) for key, fn in calls.items()}, repeat)


def interleaved(
    samplers: Mapping[K, Callable[[], float]],
    repeat: int,
    *,
    settle_s: float = 0.0,
    progress: Optional[Callable[[int], None]] = None,
) -> Dict[K, List[float]]:
    """``repeat`` samples of each sampler, taken in turn: A B C, A B C, ...

    A sampler returns one measurement (:func:`timed` of a call, or a rate it
    computes itself). Interleaving makes drift on a shared machine (another
    process starting, the clock changing) hit every contender alike, so
    ratios taken repeat by repeat (:func:`median_ratio`) stay meaningful.
    ``settle_s`` pauses before each sample, so that the previous
    contender's worker threads (OpenMP, rayon and numba all spin for a while
    before they sleep) do not steal a core from the next. ``progress`` is
    called after each repeat with the number of repeats done.
    """
    samples: Dict[K, List[float]] = {key: [] for key in samplers}
    for r in range(repeat):
        for key, sample in samplers.items():
            if settle_s:
                time.sleep(settle_s)
            samples[key].append(sample())
        if progress is not None:
            progress(r + 1)
    return samples


def median_ratio(a: Sequence[float], b: Sequence[float]) -> float:
    """Median over repeats of ``a[i] / b[i]``: each pair was measured side by side."""
    return statistics.median(x / y for x, y in zip(a, b))


# --------------------------------------------------------------------------- #
# Tables
# --------------------------------------------------------------------------- #

def print_text_table(
    header: Sequence[str],
    body: Sequence[Sequence[str]],
    *,
    right: bool = False,
    rule: bool = True,
    gap_on_first_column: bool = False,
) -> None:
    """Columns padded to their widest cell, left- or ``right``-aligned.

    ``rule`` puts a line of dashes under the header; ``gap_on_first_column``
    a blank line wherever the first column's value changes.
    """
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(header)]
    pad = str.rjust if right else str.ljust
    print("  ".join(pad(h, w) for h, w in zip(header, widths)))
    if rule:
        print("  ".join("-" * w for w in widths))
    last = None
    for b in body:
        if gap_on_first_column and last is not None and b[0] != last:
            print()
        last = b[0]
        print("  ".join(pad(v, w) for v, w in zip(b, widths)))


def print_markdown_table(header: Sequence[str], body: Sequence[Sequence[str]], align: Optional[str] = None) -> None:
    """A Markdown table; ``align`` has one letter a column, ``l`` or ``r`` (default: no alignment marks)."""
    print("| " + " | ".join(header) + " |")
    marks = ["---"] * len(header) if align is None else ["---:" if a == "r" else "---" for a in align]
    print("|" + "|".join(marks) + "|")
    for b in body:
        print("| " + " | ".join(b) + " |")
