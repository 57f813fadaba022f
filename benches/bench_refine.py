#!/usr/bin/env python3
"""Curved refinement: accuracy against analytic surfaces, and what it costs.

    python benches/bench_refine.py [--repeat 7] [--threads 2] [--only accuracy,schemes,targets,time]

* accuracy: issue 10's table. PSNR at 512x512 over the pixels the analytic
  surface covers (``tests/analytic_scenes.py``: ray-cast float64 truth,
  exact normals, GL_LINEAR in the same sphere map), for GL's per-vertex
  picture of the coarse mesh (``render(mode="vertex")``, which agrees with
  Mesa), pixel mode, and ``refine="auto"`` in both modes.
* schemes: the same scenes, pixel mode, each scheme at the auto levels:
  PN positions with the unnormalised middle normal (the one shipped), PN
  triangles as published (normalised middle normal), Phong tessellation
  with the same normals as the first.
* targets: ``max_edge_pixels`` of 2, 4 (the default) and 8: PSNR, triangles made.
* linear: refine alone at uniform levels 2 to 32, time per triangle made.
* time: per scene, render without refinement, ``refine="auto"`` and
  refine alone, interleaved repeat by repeat (the fastest repeat counts);
  and a 1M-triangle sphere (finer than the pixels), with and without "auto".

Prints markdown tables to stdout.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

import analytic_scenes as an  # noqa: E402
import spheremap  # noqa: E402
from spheremap import _core  # noqa: E402
from spheremap.refinement import AUTO_EDGE_PIXELS  # noqa: E402
import harness  # noqa: E402


def refined_with(case, scheme, target=AUTO_EDGE_PIXELS, size=an.SIZE):
    v, n, t = case.mesh()
    v, n, t = (np.ascontiguousarray(a, d) for a, d in ((v, np.float32), (n, np.float32), (t, np.int64)))
    out = _core.refine(v, n, t, max_edge_pixels=target, modelview=case.modelview,
                       projection=case.projection(size), width=size, height=size, scheme=scheme)
    return (v, n, t) if out is None else out


def draw(case, mesh, mode, size=an.SIZE):
    v, n, t = mesh
    return spheremap.render(v, n, t, an.envmap(size), modelview=case.modelview, projection=case.projection(size),
                            size=size, mode=mode)


def accuracy():
    print("| mesh | GL per-vertex dB | pixel dB | auto, vertex dB | auto, pixel dB | gain, vertex | gain, pixel | triangles in | triangles drawn |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, case in an.CASES.items():
        base_mesh = case.mesh()
        auto_mesh = refined_with(case, "pn")
        gl = an.psnr(draw(case, base_mesh, "vertex"), name)
        px = an.psnr(draw(case, base_mesh, "pixel"), name)
        av = an.psnr(an.render(name, "vertex", refine="auto"), name)
        ap = an.psnr(an.render(name, "pixel", refine="auto"), name)
        print(f"| {name} | {gl:.1f} | {px:.1f} | {av:.1f} | {ap:.1f} | {av - gl:+.1f} | {ap - gl:+.1f} | "
              f"{len(base_mesh[2]):,} | {len(auto_mesh[2]):,} |", flush=True)


def schemes():
    names = ["pn", "pn-published", "phong"]
    print("| mesh | " + " | ".join(f"{s} dB" for s in names) + " |")
    print("|---|" + "---:|" * len(names))
    for name, case in an.CASES.items():
        row = [an.psnr(draw(case, refined_with(case, s), "pixel"), name) for s in names]
        print(f"| {name} | " + " | ".join(f"{x:.1f}" for x in row) + " |", flush=True)


def targets():
    print("| mesh | target px | vertex dB | pixel dB | triangles |")
    print("|---|---:|---:|---:|---:|")
    for name, case in an.CASES.items():
        for target in (2.0, 4.0, 8.0):
            mesh = refined_with(case, "pn", target)
            print(f"| {name} | {target:g} | {an.psnr(draw(case, mesh, 'vertex'), name):.1f} | "
                  f"{an.psnr(draw(case, mesh, 'pixel'), name):.1f} | {len(mesh[2]):,} |", flush=True)


def timing(repeat):
    scenes = {name: (case, case.mesh()) for name, case in an.CASES.items()}
    fine = spheremap.sphere_mesh(stacks=500, slices=1000)
    scenes["sphere 1000x500 (1M, finer than the pixels)"] = (an.CASES["sphere 24x12"], (fine.vertices, fine.normals, fine.triangles))
    print("| mesh | mode | no refine ms | auto ms | auto / none | refine alone ms | triangles drawn |")
    print("|---|---|---:|---:|---:|---:|---:|")
    env = an.envmap()
    for name, (case, (v, n, t)) in scenes.items():
        kw = dict(modelview=case.modelview, projection=case.projection(), size=an.SIZE)
        for mode in ("vertex", "pixel"):
            best = {"none": np.inf, "auto": np.inf, "refine": np.inf}
            for _ in range(repeat):
                for what in best:
                    start = time.perf_counter()
                    if what == "refine":
                        out = spheremap.refine(v, n, t, **kw)
                    else:
                        spheremap.render(v, n, t, env, mode=mode, refine=None if what == "none" else "auto", **kw)
                    best[what] = min(best[what], time.perf_counter() - start)
            print(f"| {name} | {mode} | {1e3 * best['none']:.1f} | {1e3 * best['auto']:.1f} | "
                  f"{best['auto'] / best['none']:.2f} | {1e3 * best['refine']:.1f} | {len(out[2]):,} |", flush=True)


def linear(repeat):
    m = spheremap.torus_mesh(1.0, 0.4, segments=64, sides=32)
    print("| torus 64x32, uniform level | triangles made | refine ms | ns per triangle made |")
    print("|---:|---:|---:|---:|")
    for level in (2, 4, 8, 16, 32):
        best = np.inf
        for _ in range(repeat):
            start = time.perf_counter()
            out = spheremap.refine(m.vertices, m.normals, m.triangles, level=level)
            best = min(best, time.perf_counter() - start)
        print(f"| {level} | {len(out[2]):,} | {1e3 * best:.2f} | {1e9 * best / len(out[2]):.1f} |", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--threads", type=int, default=0, help="spheremap threads (default: its default)")
    p.add_argument("--only", default="accuracy,schemes,targets,time,linear")
    args = p.parse_args()
    if args.threads:
        spheremap.set_num_threads(args.threads)
    print(f"Machine: {platform.machine()}, ISA {spheremap.isa()}, {spheremap.get_num_threads()} spheremap threads, "
          f"Python {platform.python_version()}.\n")
    parts = {"accuracy": accuracy, "schemes": schemes, "targets": targets, "time": lambda: timing(args.repeat),
             "linear": lambda: linear(args.repeat)}
    for part in args.only.split(","):
        print(f"### {part}\n")
        parts[part]()
        print()


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('refine', 'Curved refinement: refine="auto" against analytic surfaces', main, isa=_isa))
