#!/usr/bin/env python3
"""What issue 14's robustness changes cost: two builds side by side, as ratios.

    python benches/bench_robustness.py --other /path/to/other/python [--repeat 7] [--threads 1,2]

Each repeat starts one child per interpreter (this one, with the spheremap
it imports, and ``--other``, with its own), alternating, so that load from
elsewhere on the machine hits both alike; each figure is the fastest repeat.
A child times, after a warm-up call:

* ``render`` of a 256k-triangle sphere at 1024^2 (mode vertex): the binning
  into grids and the merge per tile;
* the same with 4k slivers whose boxes span the frame (1024^2);
* ``sphere_texcoords`` on 2^20 and 2^22 float32 rows: calls of 2^20
  elements and more run on a worker while the caller polls for signals.

Prints a Markdown table: milliseconds for each build and the ratio.

    python benches/bench_robustness.py --latency [--other PYTHON] [--repeat 3]

measures instead how late Ctrl-C lands in each long call of issue 27
(items 6 and 19): a child starts the call, a timer thread sends it SIGINT
``--delay`` seconds later, and the child reports the seconds from the
signal to its ``KeyboardInterrupt`` (or that the call finished first).
Each case is sized to run for several seconds; the figures are the median
and range over the repeats, per build, and are written to
``benches/results/robustness_latency.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import harness

CHILD = r"""
import json, sys, time
import numpy as np
import spheremap
from spheremap import builtin

threads = int(sys.argv[1])
spheremap.set_num_threads(threads)
mesh = builtin.sphere_mesh(stacks=256, slices=512)
v, n, t = (np.ascontiguousarray(a) for a in (mesh.vertices, mesh.normals, mesh.triangles))
env = np.full((256, 256, 3), 180, np.uint8)
mv = np.eye(4); mv[2, 3] = -3.0
near, far = 1.0, 10.0
proj = np.array([[near, 0, 0, 0], [0, near, 0, 0],
                 [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])

count = 1 << 12
i = np.arange(count) / count - 0.5
a = np.stack([-1 + 0.01 * i, -1 - 0.01 * i, np.zeros(count)], axis=1)
b = np.stack([1 + 0.01 * i, 1 - 0.01 * i, np.zeros(count)], axis=1)
sv = np.stack([a, b, b + [[-1e-3, 1e-3, 0]]], axis=1).reshape(-1, 3).astype(np.float32)
sn = np.tile(np.float32([0, 0, 1]), (3 * count, 1))
st_ = np.arange(3 * count).reshape(count, 3)

rng = np.random.default_rng(0)
p22 = rng.standard_normal((1 << 22, 3)).astype(np.float32)
n22 = rng.standard_normal((1 << 22, 3)).astype(np.float32)
o22 = np.empty((1 << 22, 2), np.float32)
p20, n20, o20 = p22[: 1 << 20], n22[: 1 << 20], o22[: 1 << 20]

cases = {
    "render sphere 256k tris 1024^2": lambda: spheremap.render(v, n, t, env, modelview=mv, projection=proj, size=1024),
    "render 4k frame-spanning slivers 1024^2": lambda: spheremap.render(
        sv, sn, st_, env, modelview=np.eye(4), projection=np.eye(4), size=1024),
    "sphere_texcoords 2^20 rows": lambda: spheremap.sphere_texcoords(p20, n20, out=o20),
    "sphere_texcoords 2^22 rows": lambda: spheremap.sphere_texcoords(p22, n22, out=o22),
}
result = {}
for name, f in cases.items():
    f()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    result[name] = best
result["isa"] = spheremap.isa()
print(json.dumps(result))
"""


# One long call per case, interrupted by SIGINT `delay` seconds after it starts.
LATENCY_CHILD = r"""
import json, os, signal, sys, threading, time
import numpy as np
import spheremap
from spheremap import builtin

case, delay, threads = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
spheremap.set_num_threads(threads)
mv = np.eye(4); mv[2, 3] = -3.0
near, far = 1.0, 10.0
proj = np.array([[near, 0, 0, 0], [0, near, 0, 0],
                 [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
env = np.full((256, 256, 3), 180, np.uint8)
small = builtin.sphere_mesh(stacks=32, slices=64)
sv, sn, st = small.vertices, small.normals, small.triangles

def sky_directions():
    d = np.random.default_rng(0).standard_normal((30_000_000, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)

def pixel_render(**kw):
    m = builtin.sphere_mesh(stacks=128, slices=512)  # about 65k vertices
    return lambda: spheremap.render(m.vertices, m.normals, m.triangles, env, modelview=mv, projection=proj,
                                    size=8000, mode="pixel", **kw)

def make(case):
    if case == "refine(level=60)":
        return lambda: spheremap.refine(sv, sn, st, level=60)
    if case == "refine(max_edge_pixels=0.05)":
        return lambda: spheremap.refine(sv, sn, st, max_edge_pixels=0.05, modelview=mv, projection=proj, size=4096)
    if case == "render(refine=40) 1024^2":
        return lambda: spheremap.render(sv, sn, st, env, modelview=mv, projection=proj, size=1024, refine=40)
    if case == "Environment.view 8192^2":
        e = spheremap.Environment.from_sphere_map(env)
        return lambda: e.view(proj, 8192)
    if case == "render(background='environment') 8192^2":
        tiny = builtin.sphere_mesh(stacks=4, slices=8)
        return lambda: spheremap.render(tiny.vertices, tiny.normals, tiny.triangles, env, modelview=mv,
                                        projection=proj, size=8192, background="environment")
    if case == "default_sky 30M directions":
        d = sky_directions()
        return lambda: spheremap.default_sky(d)
    if case == "render 8000^2 mode pixel, 65k vertices":
        return pixel_render()
    if case == "render 8000^2 mode pixel, 65k vertices, background 'environment' (the CLI's)":
        return pixel_render(background="environment")
    raise SystemExit(f"unknown case {case}")

call = make(case)
sent = []
def interrupt():
    sent.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)
timer = threading.Timer(delay, interrupt)
start = time.perf_counter()
timer.start()
try:
    call()
    end = time.perf_counter()
    timer.cancel()
    print(json.dumps({"outcome": "finished", "seconds": end - start}))
except KeyboardInterrupt:
    end = time.perf_counter()
    print(json.dumps({"outcome": "interrupted", "latency": end - sent[0]}))
"""

LATENCY_CASES = (
    "refine(level=60)",
    "refine(max_edge_pixels=0.05)",
    "render(refine=40) 1024^2",
    "Environment.view 8192^2",
    "render(background='environment') 8192^2",
    "default_sky 30M directions",
    "render 8000^2 mode pixel, 65k vertices",
    "render 8000^2 mode pixel, 65k vertices, background 'environment' (the CLI's)",
)


def latency_run(python: str, case: str, delay: float, threads: int) -> dict:
    out = subprocess.run([python, "-c", LATENCY_CHILD, case, str(delay), str(threads)], capture_output=True,
                         text=True, timeout=600)
    lines = out.stdout.strip().splitlines()
    if not lines:
        raise RuntimeError(f"{case}: the child printed nothing (exit {out.returncode}): {out.stderr[-400:]}")
    return json.loads(lines[-1])


def latency(args: argparse.Namespace) -> None:
    import os
    import statistics

    builds = [("this build", sys.executable)] + ([("other build", args.other)] if args.other else [])
    threads = int(args.threads.split(",")[-1])
    rows = []
    for case in LATENCY_CASES:
        got: dict = {name: [] for name, _ in builds}
        for r in range(args.repeat):
            for name, python in builds:
                res = latency_run(python, case, args.delay, threads)
                got[name].append(res.get("latency", float("nan")) if res["outcome"] == "interrupted" else None)
                print(f"{case}: {name} {r + 1}/{args.repeat}: {res}", file=sys.stderr)
        row: list = [case]
        for name, _ in builds:
            ms = [1e3 * x for x in got[name] if x is not None]
            finished = sum(x is None for x in got[name])
            row += [round(statistics.median(ms), 1) if ms else None, round(min(ms), 1) if ms else None,
                    round(max(ms), 1) if ms else None, finished]
        rows.append(row)
    columns = ["call"]
    for name, _ in builds:
        columns += [f"{name}: median ms", "min ms", "max ms", "finished before the signal"]
    import spheremap

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import harness

    table = {
        "title": f"SIGINT {args.delay} s into the call, {threads} threads, {args.repeat} repeats per build",
        "columns": columns,
        "rows": rows,
        "notes": ["Each repeat is a fresh process per build, the builds alternating, so load from elsewhere "
                  "hits both alike.",
                  "A call that finished before the signal arrived has no latency; it is counted instead.",
                  "The machine was shared with other engineers' builds and tests while this ran (loaded)."],
    }
    for r in rows:
        print(" | ".join(str(x) for x in r))
    harness.write_result("robustness_latency", "Ctrl-C: milliseconds from SIGINT to KeyboardInterrupt in long calls",
                         tables=[table], isa=spheremap.isa())


def run(python: str, threads: int) -> dict:
    out = subprocess.run([python, "-c", CHILD, str(threads)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--other", help="the interpreter of the build to compare with (needed but with --latency)")
    ap.add_argument("--latency", action="store_true", help="measure Ctrl-C latency in long calls instead")
    ap.add_argument("--delay", type=float, default=1.5, help="with --latency: seconds from the call's start to SIGINT")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args()
    if args.latency:
        return latency(args)
    if not args.other:
        ap.error("--other is needed (but with --latency)")
    print("| threads | case | this build (ms) | other build (ms) | ratio this/other |")
    print("|---|---|---|---|---|")
    for threads in (int(x) for x in args.threads.split(",")):
        mine: dict = {}
        other: dict = {}
        for r in range(args.repeat):
            for python, acc in ((sys.executable, mine), (args.other, other)):
                res = run(python, threads)
                isa = res.pop("isa")
                for k, v in res.items():
                    acc[k] = min(acc.get(k, float("inf")), v)
            print(f"threads {threads}: repeat {r + 1}/{args.repeat}", file=sys.stderr)
        for k in mine:
            print(f"| {threads} | {k} | {1e3 * mine[k]:.2f} | {1e3 * other[k]:.2f} | {mine[k] / other[k]:.3f} |")
    print(f"\nISA: {isa}")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('robustness', 'Robustness changes (issue 14): their cost against the build before', main, isa=_isa))
