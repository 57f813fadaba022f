"""BENCHMARKS.md from the benchmarks' JSON results: ``python benches/report.py``.

Every benchmark writes its newest run as ``benches/results/<bench>.json``
(``harness.write_result``); dated copies beside it,
``<bench>-YYYYMMDDTHHMM.json``, are the history and are not shown. This
script validates each newest-run file and writes BENCHMARKS.md: a header
saying how it is made, then per benchmark its title, command, machine,
date and tables with their notes. A benchmark it does not know is shown
too, after the known ones, in the order of its name.

``--check`` writes nothing and exits 1 if BENCHMARKS.md differs from what
it would write (the test suite runs the same comparison).

Schema of a result (one JSON object; keys not listed are refused, so a
misspelt one does not vanish silently):

* ``bench`` (str): the file's name without ``.json``; letters, digits, ``_``;
* ``title`` (str), ``command`` (str: how to rerun it);
* ``date`` (str): ``YYYY-MM-DD`` or ``YYYY-MM-DDTHH:MMZ`` (UTC);
* ``machine`` (object): ``cpu`` (str), ``cores`` (int), ``isa`` (str) and
  optionally ``python`` (str) and other strings or numbers;
* ``tables`` (non-empty list of objects): ``title`` (str), ``columns``
  (non-empty list of str), ``rows`` (list of lists, each as long as
  ``columns``; a cell is a str, an int, a finite float or null, shown as
  ``-``), optionally ``notes`` (list of str, one sentence or so each);
* optionally ``notes`` (list of str) about the run as a whole.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
OUTPUT = HERE.parent / "BENCHMARKS.md"

#: The order of the benchmarks known today; others follow by name.
ORDER = [
    "texcoords", "texcoords_exact", "kernel_ab", "fakes", "criterion", "pareto",
    "render", "filter", "frames", "scene", "refine",
    "envmap", "orbit", "dask", "robustness", "robustness_latency", "fuzz",
]

_TOP = {"bench": str, "title": str, "command": str, "date": str, "machine": dict, "tables": list, "notes": list}
_REQUIRED = ("bench", "title", "command", "date", "machine", "tables")
_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}(T\d{2}:\d{2}Z)?$")
_NAME = re.compile(r"^[A-Za-z0-9_]+$")
_DATED = re.compile(r"-\d{8}T\d{4}$")


def _strings(value: object) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def validate(result: object, name: Optional[str] = None) -> List[str]:
    """What is wrong with ``result`` against the schema (module notes); empty if nothing."""
    if not isinstance(result, dict):
        return [f"a result must be a JSON object, got {type(result).__name__}"]
    problems = [f"unknown key {k!r}" for k in result if k not in _TOP]
    problems += [f"missing key {k!r}" for k in _REQUIRED if k not in result]
    problems += [
        f"{k!r} must be a {t.__name__}" for k, t in _TOP.items() if k in result and not isinstance(result[k], t)
    ]
    if problems:
        return problems
    if not _NAME.match(result["bench"]):
        problems.append(f"bench {result['bench']!r} must be letters, digits and _")
    if name is not None and result["bench"] != name:
        problems.append(f"bench {result['bench']!r} is not the file's name {name!r}")
    if not _DATE.match(result["date"]):
        problems.append(f"date {result['date']!r} must be YYYY-MM-DD or YYYY-MM-DDTHH:MMZ")
    if "notes" in result and not _strings(result["notes"]):
        problems.append("notes must be a list of strings")
    machine = result["machine"]
    for key, kind in (("cpu", str), ("cores", int), ("isa", str)):
        if not isinstance(machine.get(key), kind) or isinstance(machine.get(key), bool):
            problems.append(f"machine.{key} must be a {kind.__name__}")
    if "python" in machine and not isinstance(machine["python"], str):
        problems.append("machine.python must be a str")
    for key, value in machine.items():
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            problems.append(f"machine.{key} must be a string or a number")
    if not result["tables"]:
        problems.append("tables must not be empty")
    for i, table in enumerate(result["tables"]):
        where = f"tables[{i}]"
        if not isinstance(table, dict):
            problems.append(f"{where} must be an object")
            continue
        problems += [f"{where}: unknown key {k!r}" for k in table if k not in ("title", "columns", "rows", "notes")]
        if not isinstance(table.get("title"), str):
            problems.append(f"{where}.title must be a str")
        columns = table.get("columns")
        if not (_strings(columns) and columns):
            problems.append(f"{where}.columns must be a non-empty list of str")
            continue
        if "notes" in table and not _strings(table["notes"]):
            problems.append(f"{where}.notes must be a list of str")
        rows = table.get("rows")
        if not isinstance(rows, list):
            problems.append(f"{where}.rows must be a list")
            continue
        for j, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != len(columns):
                problems.append(f"{where}.rows[{j}] must be a list of {len(columns)} cells")
                continue
            for cell in row:
                ok = cell is None or isinstance(cell, str) or (
                    isinstance(cell, (int, float)) and not isinstance(cell, bool) and math.isfinite(cell)
                )
                if not ok:
                    problems.append(f"{where}.rows[{j}] has a cell {cell!r}: str, int, finite float or null")
    return problems


def load(folder: Path = RESULTS) -> List[Dict[str, Any]]:
    """The newest-run results in ``folder``, validated, in report order.

    Raises ValueError naming the file and every problem found.
    """
    results = []
    problems = []
    for path in sorted(folder.glob("*.json")):
        if _DATED.search(path.stem):
            continue
        try:
            result = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            problems.append(f"{path.name}: not JSON: {exc}")
            continue
        found = validate(result, path.stem)
        problems += [f"{path.name}: {p}" for p in found]
        if not found:
            results.append(result)
    if problems:
        raise ValueError("invalid benchmark results:\n  " + "\n  ".join(problems))
    rank = {name: i for i, name in enumerate(ORDER)}
    return sorted(results, key=lambda r: (rank.get(r["bench"], len(ORDER)), r["bench"]))


def _text(cell: object) -> str:
    if cell is None:
        return "-"
    if isinstance(cell, float):
        return repr(cell)
    return str(cell).replace("|", "\\|").replace("\n", " ")


def _numeric(cell: object) -> bool:
    if isinstance(cell, (int, float)):
        return True
    if not isinstance(cell, str):
        return cell is None
    # "1,035", "**1.19**", "1.9x", "82%", "0.93-0.94", "6.4 s", "49.12 ms": numbers, in a unit or a range.
    text = cell.replace(",", "").replace("**", "").strip().split(" ")[0].rstrip("x%")
    return cell.strip() in ("-", "") or re.fullmatch(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?(-\d+(\.\d+)?)?", text) is not None


def _anchor(title: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[^\w\- ]", "", title.lower())
    return text.replace(" ", "-")


def table_markdown(table: Dict[str, Any]) -> List[str]:
    columns, rows = table["columns"], table["rows"]
    # A column of numbers is right-aligned.
    right = [bool(rows) and all(_numeric(r[k]) for r in rows) for k in range(len(columns))]
    lines = ["| " + " | ".join(_text(c) for c in columns) + " |"]
    lines.append("|" + "|".join("---:" if r else "---" for r in right) + "|")
    lines += ["| " + " | ".join(_text(c) for c in row) + " |" for row in rows]
    return lines


def render(results: Sequence[Dict[str, Any]]) -> str:
    """BENCHMARKS.md for ``results`` (as :func:`load` gives them)."""
    out = [
        "# Benchmarks",
        "",
        "Generated by `python benches/report.py` from `benches/results/<bench>.json`, the newest",
        "run of each benchmark; do not edit it by hand. A benchmark writes its JSON",
        "(`harness.write_result`; dated copies `<bench>-YYYYMMDDTHHMM.json` beside it are the",
        "history), then the command above regenerates this file, and `tests/test_benchmarks_report.py`",
        "checks that the two agree. What the figures decided is in ARCHITECTURE.md; how",
        "each benchmark works is in its script's docstring. Figures are this machine's and",
        "this build's: compare ratios measured side by side in one run, not absolute times",
        "across runs.",
        "",
    ]
    for r in results:
        out.append(f"- [{r['title']}](#{_anchor(r['title'])})")
    for r in results:
        machine = r["machine"]
        described = [f"{machine['cpu']}, {machine['cores']} cores, isa {machine['isa']}"]
        described += [f"{k}: {v}" for k, v in machine.items() if k not in ("cpu", "cores", "isa")]
        out += ["", f"## {r['title']}", "", f"`{r['command']}`", ""]
        out.append(f"Run {r['date']} on {'; '.join(described)}.")
        for note in r.get("notes", []):
            out += ["", note]
        for table in r["tables"]:
            out += ["", f"### {table['title']}", ""]
            out += table_markdown(table)
            if table.get("notes"):
                out.append("")
                out += [f"- {n}" for n in table["notes"]]
    return "\n".join(out) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=RESULTS, help="folder of the JSON results")
    ap.add_argument("--output", type=Path, default=OUTPUT, help="the Markdown file to write")
    ap.add_argument("--check", action="store_true", help="compare with the file instead of writing it")
    args = ap.parse_args(argv)
    text = render(load(args.results))
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is not what `python benches/report.py` makes from {args.results}", file=sys.stderr)
            return 1
        return 0
    args.output.write_text(text)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
