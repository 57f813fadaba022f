#!/usr/bin/env python3
"""A turntable frame against one render call of the same scene, side by side.

    python benches/bench_frames.py [--threads 1,2] [--size 512] [--frames 24] [--repeat 5]

Issue 9's target: a turntable frame, or any frame after the first with the
same map and mesh, costs no more than a ``render`` call on the same scene.
For each thread count (``spheremap.set_num_threads``) this times, frame by
frame and interleaved:

* "turntable frame": ``Scene.render`` of the built-in scene (the knot in the
  built-in sky, world-fixed, with the environment behind it and the
  command line's 2x2 supersampling), the model turned a step before each
  frame, as ``spheremap turntable`` draws it: the mesh and the sphere map
  are prepared once (``Mesh.prepared``, ``Scene.texture``) and the world
  behind is kept while the camera stays;
* "render call": ``spheremap.render`` from plain arrays with the same mesh,
  map, matrices, background picture and options, as a user who keeps
  nothing would call it.

Each figure is the median over ``--frames`` frames times ``--repeat``
rounds; the ratio is the median of the per-frame ratios (each pair back to
back). Also timed: a frame of a scene whose camera orbits (``--orbit``'s
path), where the sphere map and the world behind must be made anew.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import harness


def child(threads: int, size: int, frames: int, repeat: int) -> None:
    import numpy as np
    import spheremap
    from spheremap.builtin import default_scene
    from spheremap.scene import Transform

    spheremap.set_num_threads(threads)
    scene = default_scene()
    base = scene.transform
    cam = scene.camera
    spins = [Transform.translation(-cam.target).then(Transform.rotation(360.0 * k / frames, cam.up))
             .then(Transform.translation(cam.target)) for k in range(frames)]
    scene.render(size)  # the first frame: prepares the mesh and the map, draws the world behind
    width = height = size
    ratios, turn, call = [], [], []
    for _ in range(repeat):
        for spin in spins:
            scene.transform = base.then(spin)
            t0 = time.perf_counter()
            scene.render(size)
            t1 = time.perf_counter()
            mesh = scene.mesh
            spheremap.render(mesh.vertices, mesh.normals, mesh.triangles, scene.sphere_map(),
                             modelview=scene.modelview(), projection=cam.projection_matrix(width / height),
                             size=(width, height), background=scene.background((width, height)),
                             supersample=2)
            t2 = time.perf_counter()
            turn.append(t1 - t0)
            call.append(t2 - t1)
            ratios.append((t1 - t0) / (t2 - t1))
    orbit = []
    for k in range(min(frames, 6)):
        scene.camera = cam.orbited(360.0 * (k + 1) / frames)
        t0 = time.perf_counter()
        scene.render(size)
        orbit.append(time.perf_counter() - t0)
    scene.camera = cam
    print(f"| {threads} | {len(scene.mesh.triangles):,} | {size}x{size} | {statistics.median(turn) * 1e3:.2f} | "
          f"{statistics.median(call) * 1e3:.2f} | {statistics.median(ratios):.2f} | "
          f"{statistics.median(orbit) * 1e3:.1f} |", flush=True)
    del np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        child(a.child, a.size, a.frames, a.repeat)
        return
    print("| threads | triangles | pixels | turntable frame ms | render call ms | frame / call | orbit frame ms |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for t in [int(x) for x in a.threads.split(",")]:
        cmd = [sys.executable, __file__, "--child", str(t), "--size", str(a.size), "--frames", str(a.frames),
               "--repeat", str(a.repeat)]
        # The child's row passes through this process's stdout, where the table is kept for the result file.
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        done = subprocess.run(cmd, env=env, check=True, stdout=subprocess.PIPE, text=True)
        print(done.stdout, end="", flush=True)
    print(f"\nLoad average at the end: {os.getloadavg()[0]:.2f}.")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('frames', 'A turntable frame against a render call', main, isa=_isa))
