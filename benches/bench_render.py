#!/usr/bin/env python3
"""Rendering benchmark: spheremap.render against Mesa's llvmpipe, side by side.

    python benches/bench_render.py [--threads 1,2] [--sizes 512,1024]
                                   [--meshes 8k,64k,256k,1m] [--repeat 7] [--markdown]
                                   [--wait-idle SECONDS] [--quick]

``--quick`` (what ``spheremap bench --quick`` passes): one thread, 512
pixels, the 8k and 256k meshes, two repeats, no waiting for an idle machine.

For each thread count a child process is started with ``LP_NUM_THREADS``
(llvmpipe reads it once, when its context is made) and
``spheremap.set_num_threads`` set to that count, and ``OPENBLAS_NUM_THREADS=1``
so that numpy's BLAS threads do not spin beside the renderers. In the child,
every scene is drawn by spheremap (mode "vertex" and mode "pixel") and by
Mesa (``tests/mesa_gl.render_sphere_mapped``: per-vertex GL_SPHERE_MAP,
GL_LINEAR, depth test), the three interleaved repeat by repeat so that load
from elsewhere on the machine hits them alike; each figure is the fastest
repeat (wall clock).

What is timed is one call each, from numpy arrays in to an image out:
for Mesa that includes uploading the vertex arrays and the map, drawing,
glFinish and glReadPixels; for spheremap, returning the image. Scenes are
UV spheres (mirror balls filling most of the image) and a torus knot (many
silhouettes), tessellated to the triangle counts asked for.

Progress goes to stderr, the table to stdout (``--markdown > table.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"

# Triangle counts by name, and the tessellations that give them.
MESHES = {
    "8k": ("sphere", (64, 64)),
    "64k": ("sphere", (128, 256)),
    "256k": ("knot", (2048, 64)),
    "1m": ("sphere", (500, 1000)),
}


def build_scene(name: str, size: int):
    sys.path.insert(0, str(TESTS))
    import numpy as np
    import render_scenes as rs

    kind, (a, b) = MESHES[name]
    if kind == "sphere":
        v, n, t = rs.uv_sphere(a, b)
        mv = rs.look_at((0.3, 0.4, 2.6), (0, 0, 0))
    else:
        v, n, t = rs.knot(2, 3, a, b)
        mv = rs.look_at((0.0, 0.3, 2.4), (0, 0, 0))
    pr = rs.perspective(45, 1.0, 0.5, 20)
    env = rs.sphere_map(256)
    return dict(vertices=v, normals=n, triangles=t, envmap=env, modelview=mv, projection=pr,
                size=(size, size), label=f"{kind} {len(t) / 1000:.0f}k", triangle_count=int(len(t)),
                np=np)


def child(threads: int, sizes, meshes, repeat: int) -> None:
    """Runs in the child process: time every scene, print JSON lines."""
    sys.path.insert(0, str(TESTS))
    import mesa_gl
    import spheremap

    spheremap.set_num_threads(threads)
    ok, why = mesa_gl.available()
    if not ok:
        raise SystemExit(f"Mesa unavailable: {why}")
    for mesh in meshes:
        for size in sizes:
            s = build_scene(mesh, size)
            args = (s["vertices"], s["normals"], s["triangles"], s["envmap"])
            kw = dict(modelview=s["modelview"], projection=s["projection"], size=s["size"])
            runs = {
                "vertex": lambda: spheremap.render(*args, mode="vertex", **kw),
                "pixel": lambda: spheremap.render(*args, mode="pixel", **kw),
                "mesa": lambda: mesa_gl.render_sphere_mapped(*args, s["modelview"], s["projection"], s["size"]),
            }
            best = {k: float("inf") for k in runs}
            for f in runs.values():  # warm up: first-use costs (pools, JIT, buffers) are not timed
                f()
            for _ in range(repeat):
                for k, f in runs.items():
                    t0 = time.perf_counter()
                    f()
                    best[k] = min(best[k], time.perf_counter() - t0)
            print(json.dumps(dict(threads=threads, mesh=mesh, label=s["label"], triangles=s["triangle_count"],
                                  size=size, **{k: v * 1e3 for k, v in best.items()})), flush=True)
            print(f"  threads {threads} {s['label']} {size}px: vertex {best['vertex'] * 1e3:.1f} ms, "
                  f"pixel {best['pixel'] * 1e3:.1f} ms, llvmpipe {best['mesa'] * 1e3:.1f} ms",
                  file=sys.stderr, flush=True)


def cpu_busy_seconds() -> float:
    """Busy CPU time of the whole machine so far (all cores), from /proc/stat."""
    try:
        fields = [int(x) for x in open("/proc/stat").readline().split()[1:]]
    except OSError:
        return float("nan")
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def wait_idle(limit: float) -> None:
    """Waits (up to `limit` seconds) until the machine is nearly idle for a second."""
    if limit <= 0:
        return
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        b0, t0 = cpu_busy_seconds(), time.monotonic()
        time.sleep(1.0)
        if (cpu_busy_seconds() - b0) / (time.monotonic() - t0) < 0.15:
            return
    print("  (machine still busy; measuring anyway)", file=sys.stderr)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--sizes", default="512,1024")
    ap.add_argument("--meshes", default=",".join(MESHES))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--wait-idle", type=float, default=30.0,
                    help="before each thread count, wait up to this many seconds for an idle machine")
    ap.add_argument("--quick", action="store_true", help="a small run, for a quick look")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.quick:
        a.threads, a.sizes, a.meshes, a.repeat, a.wait_idle = "1", "512", "8k,256k", 2, 0.0
    sizes = [int(x) for x in a.sizes.split(",")]
    meshes = [m.strip().lower() for m in a.meshes.split(",")]
    if a.child is not None:
        child(a.child, sizes, meshes, a.repeat)
        return
    rows = []
    for t in [int(x) for x in a.threads.split(",")]:
        env = dict(os.environ, LP_NUM_THREADS=str(t), OPENBLAS_NUM_THREADS="1",
                   PYOPENGL_PLATFORM="egl", EGL_PLATFORM="surfaceless", LIBGL_ALWAYS_SOFTWARE="1")
        print(f"threads {t}:", file=sys.stderr, flush=True)
        cmd = [sys.executable, __file__, "--child", str(t), "--sizes", a.sizes, "--meshes", ",".join(meshes),
               "--repeat", str(a.repeat)]
        wait_idle(a.wait_idle)
        busy0, ours0, wall0 = cpu_busy_seconds(), os.times(), time.monotonic()
        out = subprocess.run(cmd, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
        busy1, ours1, wall1 = cpu_busy_seconds(), os.times(), time.monotonic()
        ours = (ours1.children_user + ours1.children_system) - (ours0.children_user + ours0.children_system)
        other = max(0.0, (busy1 - busy0) - ours) / (wall1 - wall0)
        print(f"  other load on the machine meanwhile: {other:.2f} cores", file=sys.stderr, flush=True)
        new = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        for r in new:
            r["other_load"] = other
        rows += new
    print_table(rows, a.markdown)


def print_table(rows, markdown: bool) -> None:
    head = ["threads", "scene", "triangles", "pixels", "llvmpipe ms", "vertex ms", "pixel ms",
            "vertex / llvmpipe", "pixel / llvmpipe"]
    body = [[str(r["threads"]), r["label"].split()[0], f"{r['triangles']:,}", f"{r['size']}x{r['size']}",
             f"{r['mesa']:.1f}", f"{r['vertex']:.1f}", f"{r['pixel']:.1f}",
             f"{r['vertex'] / r['mesa']:.2f}", f"{r['pixel'] / r['mesa']:.2f}"] for r in rows]
    if markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join("---:" if i != 1 else "---" for i in range(len(head))) + "|")
        for b in body:
            print("| " + " | ".join(b) + " |")
        worst_v = max(r["vertex"] / r["mesa"] for r in rows)
        worst_p = max(r["pixel"] / r["mesa"] for r in rows)
        print(f"\nWorst ratios: vertex {worst_v:.2f}, pixel {worst_p:.2f} (of llvmpipe's per-vertex time).")
        loads = sorted({(r["threads"], round(r["other_load"], 2)) for r in rows})
        print("\nOther load on the machine during the runs (cores busy with other work): "
              + ", ".join(f"{lo:.2f} at {t} thread{'s' if t > 1 else ''}" for t, lo in loads) + ".")
        print(f"\nMachine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs; "
              f"Python {platform.python_version()}.")
    else:
        widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
        print("  ".join(h.rjust(w) for h, w in zip(head, widths)))
        for b in body:
            print("  ".join(c.rjust(w) for c, w in zip(b, widths)))


if __name__ == "__main__":
    main()
