#!/usr/bin/env python3
"""Dask and threads benchmark: spheremap past one array and one thread.

    python benches/bench_dask.py [--vertices 1e9] [--numpy-vertices 1e8] [--quick]

Two tables, each measured side by side in one run (``--threads-only``: the first):

* **Python threads**: the same batch of ``sphere_texcoords`` calls (1e6
  vertices each) and of ``render`` calls (the built-in scene, 256^2),
  issued from one Python thread and from two, with the kernels' own pool
  set to one thread so that only the Python threads can run in parallel.
  The two are timed alternately, repeat by repeat, so that they share the
  machine's load; "cores busy" is the process's CPU time over wall time,
  which exceeds 1 only if the threads really run at once.
* **Out of core**: texture coordinates of ``--vertices`` vertices through
  ``spheremap.dask`` (dask's threaded scheduler, chunks of 2^22 vertices
  made on the fly from a fixed random block, reduced to their maximum so
  that no result is kept), against the numpy path on ``--numpy-vertices``
  vertices held in memory. The reduction is numpy's whole-array float32
  max, far cheaper than the kernel (its mean, or a max along one axis,
  are not). Each runs in its own process; peak memory is that process's
  maximum resident set (``ru_maxrss``).

Progress goes to stderr, the tables to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import spheremap
from harness import cpu_model
import harness  # noqa: E402

CHUNK = 1 << 22


def _machine() -> str:
    return f"{cpu_model() or 'unknown CPU'}, {os.cpu_count()} cores, {platform.python_version()}, ISA {spheremap.isa()}"


def _threads(repeat: int) -> list:
    spheremap.set_num_threads(1)
    rng = np.random.default_rng(0)
    p = (rng.normal(size=(1_000_000, 3)) - [0, 0, 4]).astype(np.float32)
    n = rng.normal(size=(1_000_000, 3)).astype(np.float32)
    scene = spheremap.default_scene()
    scene.envmap = scene.sphere_map()
    cams = [scene.camera.orbited(15.0 * k) for k in range(8)]

    def texcoords(_):
        spheremap.sphere_texcoords(p, n)

    def picture(k):
        spheremap.Scene(scene.mesh, cams[k % len(cams)], scene.transform, envmap=scene.envmap).render(256)

    rows = []
    for label, work, count in (("sphere_texcoords, 1e6 vertices", texcoords, 32), ("render 256^2, built-in knot", picture, 16)):
        best = {1: float("inf"), 2: float("inf")}
        busy = {1: 0.0, 2: 0.0}
        pools = {k: ThreadPoolExecutor(k) for k in (1, 2)}
        for k, pool in pools.items():
            list(pool.map(work, range(k)))  # warm
        for _ in range(repeat):
            for k, pool in pools.items():  # one thread and two, alternately: the same load on both
                cpu = os.times()
                start = time.perf_counter()
                list(pool.map(work, range(count)))
                wall = time.perf_counter() - start
                used = os.times()
                if wall < best[k]:
                    best[k] = wall
                    busy[k] = (used.user - cpu.user + used.system - cpu.system) / wall
        for pool in pools.values():
            pool.shutdown()
        for k in (1, 2):
            print(f"  {label}: {k} Python thread(s) {best[k]:.3f} s, {busy[k]:.2f} cores busy", file=sys.stderr)
        rows.append((label, count, best[1], best[2], busy[1], busy[2]))
    spheremap.set_num_threads(0)
    return rows


def _child(kind: str, vertices: int) -> None:
    """Run one out-of-core case and print its figures as JSON (a process of its own)."""
    rng = np.random.default_rng(1)
    if kind == "numpy":
        p = np.empty((vertices, 3), np.float32)
        n = np.empty((vertices, 3), np.float32)
        for start in range(0, vertices, CHUNK):  # made in float32 pieces: no float64 temporaries in the peak
            stop = min(start + CHUNK, vertices)
            p[start:stop] = rng.standard_normal((stop - start, 3), dtype=np.float32) - np.float32([0, 0, 4])
            n[start:stop] = rng.standard_normal((stop - start, 3), dtype=np.float32)
        start = time.perf_counter()
        st = spheremap.sphere_texcoords(p, n)
        top = st.max()
        seconds = time.perf_counter() - start
    else:
        import dask
        import dask.array as da

        import spheremap.dask as smd

        base_p = rng.standard_normal((CHUNK, 3), dtype=np.float32) - np.float32([0, 0, 4])
        base_n = rng.standard_normal((CHUNK, 3), dtype=np.float32)

        def positions(block_info=None):
            k = block_info[None]["chunk-location"][0]
            rows = block_info[None]["chunk-shape"][0]
            return base_p[:rows] + np.float32(1e-3 * (k % 97))

        def normals(block_info=None):
            rows = block_info[None]["chunk-shape"][0]
            return base_n[:rows]

        chunks = ((CHUNK,) * (vertices // CHUNK) + ((vertices % CHUNK,) if vertices % CHUNK else ()), (3,))
        p = da.map_blocks(positions, chunks=chunks, dtype=np.float32, meta=np.empty((0, 0), np.float32))
        n = da.map_blocks(normals, chunks=chunks, dtype=np.float32, meta=np.empty((0, 0), np.float32))
        st = smd.sphere_texcoords(p, n)
        start = time.perf_counter()
        with dask.config.set(scheduler="threads"):
            top = st.max().compute()
        seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"seconds": seconds, "peak": peak, "max": float(top)}))


def _out_of_core(dask_vertices: int, numpy_vertices: int) -> list:
    rows = []
    for kind, count in (("numpy", numpy_vertices), ("dask", dask_vertices)):
        print(f"  {kind}: {count:.0e} vertices ...", file=sys.stderr)
        done = subprocess.run([sys.executable, __file__, "--child", kind, str(count)], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{kind} run failed:\n{done.stderr}")
        figures = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append((kind, count, figures["seconds"], figures["peak"]))
        print(f"  {kind}: {figures['seconds']:.1f} s, peak {figures['peak'] / 2**30:.2f} GiB", file=sys.stderr)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vertices", type=float, default=1e9)
    ap.add_argument("--numpy-vertices", type=float, default=1e8)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="1e7 and 1e6 vertices, 2 repeats")
    ap.add_argument("--threads-only", action="store_true", help="only the Python-threads table")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child[0], int(args.child[1]))
        return
    if args.quick:
        args.vertices, args.numpy_vertices, args.repeat = 1e7, 1e6, 2
    print(f"machine: {_machine()}")
    print()
    print("Python threads (kernel pool: 1 thread; best of", args.repeat, "repeats)")
    print()
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    print()
    print("| work | calls | 1 thread | 2 threads | speed-up | cores busy (1 / 2 threads) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for label, count, one, two, busy1, busy2 in _threads(args.repeat):
        print(f"| {label} | {count} | {one:.3f} s | {two:.3f} s | {one / two:.2f}x | {busy1:.2f} / {busy2:.2f} |")
    if args.threads_only:
        return
    print()
    print(f"Out of core (dask threaded scheduler, {os.cpu_count()} threads; kernel pool {spheremap.get_num_threads()} threads)")
    print()
    print("| path | vertices | time | Mvert/s | peak memory |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for kind, count, seconds, peak in _out_of_core(int(args.vertices), int(args.numpy_vertices)):
        label = "numpy (inputs in memory)" if kind == "numpy" else "spheremap.dask (inputs made per chunk)"
        print(f"| {label} | {count:.0e} | {seconds:.1f} s | {count / seconds / 1e6:.0f} | {peak / 2**30:.2f} GiB |")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('dask', 'Past one machine: spheremap.dask and Python threads', main, isa=_isa))
