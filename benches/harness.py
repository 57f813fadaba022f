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
* **Tables.** :func:`print_text_table` and :func:`print_markdown_table`,
  which also keep each table they print for :func:`write_result`.
* **Results.** :func:`run_recorded` runs a bench's ``main`` keeping every
  table it prints, and :func:`write_result` writes them as
  ``benches/results/<bench>.json`` (and a dated copy), the files
  ``benches/report.py`` turns into BENCHMARKS.md.
"""

from __future__ import annotations

import datetime
import functools
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, Hashable, List, Mapping, NoReturn, Optional, Sequence, Tuple, TypeVar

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

#: The tables printed so far in this process, as :func:`write_result` stores them.
_TABLES: List[Dict[str, Any]] = []


def _cell(value: object) -> object:
    """A table cell for JSON: a number as a number, and a printed string that
    is exactly how Python prints a number (``"45"``, ``"0.5"``) as that
    number; any other text (``"12.30"``, ``"+16.3"``, ``"8,192"``) as it is,
    so that BENCHMARKS.md shows what the bench printed."""
    if value is None:
        return None
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, float)):
        return value if math.isfinite(value) else str(value)
    text = str(value).strip()
    for kind in (int, float):
        try:
            number = kind(text)
        except ValueError:
            continue
        if math.isfinite(number) and repr(number) == text:
            return number
    return text


def record_table(
    header: Sequence[str], body: Sequence[Sequence[object]], *, title: str = "", notes: Sequence[str] = ()
) -> None:
    """Keep a table for :func:`write_result` (the print functions call this)."""
    _TABLES.append({
        "title": title or f"Table {len(_TABLES) + 1}",
        "columns": [str(h) for h in header],
        "rows": [[_cell(v) for v in row] for row in body],
        "notes": [str(n) for n in notes],
    })


def _markdown_cells(line: str) -> List[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


class _MarkdownTee:
    """stdout that also keeps every Markdown table printed through it (:func:`recording`).

    A table is a header line, a ``|---|`` rule and rows, all starting with
    ``|``; its title is the last other line printed before it. Tables that
    :func:`print_markdown_table` prints are kept by it, with their titles,
    and skipped here.
    """

    def __init__(self, stream: Any) -> None:
        self.stream, self.partial, self.last_text = stream, "", ""
        self.block: List[str] = []
        self.quiet = False

    def write(self, text: str) -> int:
        self.stream.write(text)
        if not self.quiet:
            self.partial += text
            *lines, self.partial = self.partial.split("\n")
            for line in lines:
                self._line(line)
        return len(text)

    def _line(self, line: str) -> None:
        if line.lstrip().startswith("|"):
            self.block.append(line)
            return
        self.close()
        if line.strip():
            self.last_text = line.strip()

    def close(self) -> None:
        block, self.block = self.block, []
        if len(block) >= 2 and set(block[1].replace("|", "").replace(":", "").strip()) <= {"-", " "}:
            header = _markdown_cells(block[0])
            rows = [_markdown_cells(b) for b in block[2:]]
            rows = [r + [""] * (len(header) - len(r)) if len(r) < len(header) else r[: len(header)] for r in rows]
            record_table(header, rows, title=self.last_text.rstrip(":")[:300])

    def flush(self) -> None:
        self.stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


class recording:
    """``with harness.recording(bench, title, isa=...):`` around a bench's
    main work keeps every table it prints to stdout (Markdown tables as they
    are printed, by any code, and those of the print functions) and, if the
    block ends without an exception, writes them with :func:`write_result`.
    A child process's tables count if its output is passed on through
    ``sys.stdout`` (``print(subprocess.run(..., capture_output=True).stdout)``).
    """

    def __init__(self, bench: str, title: str, *, enabled: bool = True, **options: Any) -> None:
        self.bench, self.title, self.options, self.enabled = bench, title, options, enabled

    def __enter__(self) -> "recording":
        _TABLES.clear()
        self.saved = sys.stdout
        self.tee = _MarkdownTee(sys.stdout)
        sys.stdout = self.tee  # type: ignore[assignment]
        return self

    def __exit__(self, kind: Any, value: Any, traceback: Any) -> None:
        if self.tee.partial:
            self.tee._line(self.tee.partial)
        self.tee.close()
        sys.stdout = self.saved
        if kind is None and _TABLES and self.enabled:
            options = dict(self.options)
            if callable(options.get("isa")):
                options["isa"] = options["isa"]()
            write_result(self.bench, self.title, **options)


def run_recorded(bench: str, title: str, main: Callable[[], Optional[int]], **options: Any) -> int:
    """Run a bench's ``main`` under :func:`recording` and return its exit status.

    A child process of the bench (``--child`` among its arguments) writes no
    result, nor does a ``--quick`` run (its figures are not the bench's).
    ``isa`` may be a callable, asked when the result is written.
    """
    if any(a.startswith("--child") for a in sys.argv[1:]):
        return main() or 0
    with recording(bench, title, enabled="--quick" not in sys.argv[1:], **options):
        status = main() or 0
    return status


def print_text_table(
    header: Sequence[str],
    body: Sequence[Sequence[str]],
    *,
    right: bool = False,
    rule: bool = True,
    gap_on_first_column: bool = False,
    title: str = "",
    notes: Sequence[str] = (),
) -> None:
    """Columns padded to their widest cell, left- or ``right``-aligned.

    ``rule`` puts a line of dashes under the header; ``gap_on_first_column``
    a blank line wherever the first column's value changes. The table is
    kept for :func:`write_result` under ``title`` with ``notes``.
    """
    record_table(header, body, title=title, notes=notes)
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


def print_markdown_table(
    header: Sequence[str],
    body: Sequence[Sequence[object]],
    align: Optional[str] = None,
    *,
    title: str = "",
    notes: Sequence[str] = (),
) -> None:
    """A Markdown table; ``align`` has one letter a column, ``l`` or ``r`` (default: no alignment marks).

    The table is kept for :func:`write_result` under ``title`` with ``notes``.
    """
    record_table(header, body, title=title, notes=notes)
    text = [[str(v) for v in b] for b in body]
    tee = sys.stdout if isinstance(sys.stdout, _MarkdownTee) else None
    if tee is not None:
        tee.close()
        tee.quiet = True
    try:
        print("| " + " | ".join(header) + " |")
        marks = ["---"] * len(header) if align is None else ["---:" if a == "r" else "---" for a in align]
        print("|" + "|".join(marks) + "|")
        for row in text:
            print("| " + " | ".join(row) + " |")
    finally:
        if tee is not None:
            tee.quiet = False


# --------------------------------------------------------------------------- #
# Results as JSON
# --------------------------------------------------------------------------- #

#: Where the results go: ``<bench>.json`` is the newest run of a benchmark,
#: ``<bench>-YYYYMMDDTHHMM.json`` a dated copy (``benches/report.py``'s docstring
#: gives the schema).
RESULTS = Path(__file__).resolve().parent / "results"


def machine_summary(isa: Optional[str] = None) -> Dict[str, Any]:
    """The machine as a result records it: CPU model, logical cores, the
    instruction set the code ran on (the caller knows it), Python."""
    machine: Dict[str, Any] = {"cpu": cpu_model() or processor(), "cores": os.cpu_count() or 1}
    if isa:
        machine["isa"] = isa
    machine["python"] = platform.python_version()
    return machine


def write_result(
    bench: str,
    title: str,
    *,
    command: Optional[str] = None,
    tables: Optional[Sequence[Dict[str, Any]]] = None,
    notes: Sequence[str] = (),
    isa: Optional[str] = None,
    machine: Optional[Dict[str, Any]] = None,
    folder: Optional[Path] = None,
    dated: bool = True,
) -> Path:
    """Write this run as ``<folder>/<bench>.json`` (default ``benches/results``), and a dated copy.

    ``tables`` defaults to every table printed so far (:func:`record_table`);
    ``command`` to this process's command line; ``machine`` to
    :func:`machine_summary` with ``isa``. Returns the newest-run file's path.
    Another load on the machine belongs in a table's notes, with the figure.
    """
    now = datetime.datetime.now(datetime.timezone.utc)
    if command is None:
        script = Path(sys.argv[0])
        try:
            script = script.resolve().relative_to(Path(__file__).resolve().parent.parent)
        except ValueError:
            pass
        command = " ".join(["python", str(script), *sys.argv[1:]])
    result = {
        "bench": bench,
        "title": title,
        "command": command,
        "date": now.strftime("%Y-%m-%dT%H:%MZ"),
        "machine": machine if machine is not None else machine_summary(isa),
        "tables": [dict(t) for t in (_TABLES if tables is None else tables)],
    }
    if notes:
        result["notes"] = [str(n) for n in notes]
    folder = RESULTS if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=1, ensure_ascii=False) + "\n"
    path = folder / f"{bench}.json"
    path.write_text(text)
    if dated:
        (folder / f"{bench}-{now.strftime('%Y%m%dT%H%M')}.json").write_text(text)
    log(f"results written to {path}")
    return path
