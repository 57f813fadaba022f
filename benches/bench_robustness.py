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


def run(python: str, threads: int) -> dict:
    out = subprocess.run([python, "-c", CHILD, str(threads)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--other", required=True, help="the interpreter of the build to compare with")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args()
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
