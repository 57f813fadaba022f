#!/usr/bin/env python3
"""Scene benchmark: what caching texture coordinates between passes saves.

    python benches/bench_scene.py [--passes N] [--sizes 1e5,1e6] [--repeat K] [--quick]

A multipass renderer draws the same mesh from the same camera several times
a frame (a base pass, a reflection pass, a highlight pass, ...), changing
only the material or the environment between passes, as the seed's
renderer does. Three ways to get each pass's sphere-map coordinates:

* ``recompute``: ``sphere_texcoords(vertices, normals, modelview)`` every
  pass, what a renderer without a cache does;
* ``cached``: ``Scene.texcoords()``, which recomputes only when the mesh,
  its transform or the camera changed (here: on the first pass only);
* ``cached, moving``: the same, with the camera moved before every pass, so
  every pass is a miss: what the cache's bookkeeping costs when it never
  helps.

Times are for all N passes of one frame (median of the repeats, min-max
alongside), on the built-in trefoil knot tessellated to the given vertex
count. Progress goes to stderr, the table to stdout.
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np

import spheremap
from harness import timed
import harness  # noqa: E402
from spheremap import Camera, Scene, knot_mesh, sphere_texcoords


def frame_recompute(scene: Scene, passes: int) -> None:
    mv = scene.modelview()
    for _ in range(passes):
        sphere_texcoords(scene.mesh.vertices, scene.mesh.normals, mv)


def frame_cached(scene: Scene, passes: int) -> None:
    scene.camera.eye = scene.camera.eye  # a new frame: the camera moved once
    for _ in range(passes):
        scene.texcoords()


def frame_moving(scene: Scene, passes: int) -> None:
    for _ in range(passes):
        scene.camera.eye = scene.camera.eye
        scene.texcoords()


def measure(fn, scene: Scene, passes: int, repeat: int) -> list:
    fn(scene, passes)  # warm up: page in the arrays, start the thread pool
    return [timed(lambda: fn(scene, passes)) for _ in range(repeat)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=8, help="passes per frame (default 8)")
    ap.add_argument("--sizes", default="1e5,1e6", help="comma list of vertex counts (default 1e5,1e6)")
    ap.add_argument("--repeat", type=int, default=7, help="frames timed per contender (default 7)")
    ap.add_argument("--quick", action="store_true", help="one small size, 3 repeats")
    args = ap.parse_args(argv)
    sizes = [1e5] if args.quick else [float(s) for s in args.sizes.split(",")]
    repeat = 3 if args.quick else args.repeat
    if args.passes < 1 or repeat < 1:
        ap.error("--passes and --repeat must be at least 1")

    print(f"spheremap {spheremap.__version__}, instruction set {spheremap.isa()}, "
          f"{spheremap.get_num_threads()} thread(s), {args.passes} passes a frame")
    print()
    print(f"| vertices | contender | ms per frame (median) | min-max | texcoord computations per frame |")
    print(f"|---:|---|---:|---:|---:|")
    for size in sizes:
        sides = 32
        segments = max(8, int(round(size / sides)))
        mesh = knot_mesh(segments=segments, sides=sides)
        scene = Scene(mesh, Camera.look_at([0.0, 0.9, 3.6]), envmap=np.zeros((4, 4, 3), np.uint8))
        rows = {}
        for label, fn in [("recompute", frame_recompute), ("cached", frame_cached), ("cached, moving", frame_moving)]:
            print(f"  {len(mesh):,} vertices: {label} ...", file=sys.stderr, flush=True)
            before = scene.stats["texcoords"]
            times = measure(fn, scene, args.passes, repeat)
            computed = (scene.stats["texcoords"] - before) / (repeat + 1)
            if fn is frame_recompute:
                computed = float(args.passes)
            rows[label] = statistics.median(times)
            print(f"| {len(mesh):,} | {label} | {1e3 * rows[label]:.2f} | "
                  f"{1e3 * min(times):.2f}-{1e3 * max(times):.2f} | {computed:g} |")
        saving = 1.0 - rows["cached"] / rows["recompute"]
        print(f"| {len(mesh):,} | saving of the cache | {saving:.0%} "
              f"({rows['recompute'] / rows['cached']:.1f}x faster) | | |")
    return 0


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('scene', 'Scenes: what caching texture coordinates between passes saves', main, isa=_isa))
