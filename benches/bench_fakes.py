#!/usr/bin/env python3
"""The fake lookups against the exact sphere map: compiled, numpy, side by side.

    python benches/bench_fakes.py [--count 1000000] [--repeat 15] [--threads 1,2]

Times ``sphere_texcoords`` (exact), the compiled ``normal_texcoords`` and
``matcap_texcoords``, and their numpy oracles in ``spheremap.reference``,
on the same float32 eye-space inputs, interleaved call by call so that load
from elsewhere hits every contender alike. Reports M vertices/s (median
and range over the repeats) and each contender's time over exact's in the
same repeat (median and range). Writes ``benches/results/fakes.json``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import harness
import spheremap
from spheremap import reference


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    p = (rng.normal(size=(args.count, 3)) - [0, 0, 4]).astype(np.float32)
    n = rng.normal(size=(args.count, 3)).astype(np.float32)
    out = np.empty((args.count, 2), np.float32)
    contenders = {
        "sphere_texcoords (exact)": lambda: spheremap.sphere_texcoords(p, n, out=out),
        "normal_texcoords (compiled)": lambda: spheremap.normal_texcoords(p, n, out=out),
        "matcap_texcoords (compiled)": lambda: spheremap.matcap_texcoords(p, n, out=out),
        "normal_texcoords (numpy oracle)": lambda: reference.normal_texcoords(p, n),
        "matcap_texcoords (numpy oracle)": lambda: reference.matcap_texcoords(p, n),
    }
    rows = []
    for threads in (int(t) for t in args.threads.split(",")):
        spheremap.set_num_threads(threads)
        seconds: dict = {k: [] for k in contenders}
        for f in contenders.values():
            f()
        for r in range(args.repeat):
            # The slow numpy contenders every third repeat only.
            for name, f in contenders.items():
                if "numpy" in name and r % 3:
                    continue
                t0 = time.perf_counter()
                f()
                seconds[name].append(time.perf_counter() - t0)
        exact = seconds["sphere_texcoords (exact)"]
        for name, ts in seconds.items():
            rate = [args.count / t / 1e6 for t in ts]
            pair = [t / exact[i * (3 if "numpy" in name else 1)] for i, t in enumerate(ts)]
            rows.append([name, threads, round(statistics.median(rate), 1), round(min(rate), 1), round(max(rate), 1),
                         round(statistics.median(pair), 3), round(min(pair), 3), round(max(pair), 3), len(ts)])
    header = ["function", "threads", "M vert/s median", "min", "max", "time / exact's, median", "min", "max",
              "runs"]
    harness.print_text_table(header, [[str(c) for c in r] for r in rows])
    table = {
        "title": f"{args.count} float32 eye-space vertices, out= given",
        "columns": header,
        "rows": rows,
        "notes": [
            "Interleaved call by call; the ratio pairs each call with exact's call of the same repeat.",
            "The machine was shared with other builds and tests while this ran (loaded).",
        ],
    }
    harness.write_result("fakes", "The fake lookups (compiled and numpy) against the exact sphere map",
                         tables=[table], isa=spheremap.isa())


if __name__ == "__main__":
    main()
