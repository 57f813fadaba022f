#!/usr/bin/env python3
"""Rendering benchmark: spheremap.render against Mesa's llvmpipe, side by side.

    python benches/bench_render.py [--threads 1,2] [--scenes NAME,...] [--repeat 9]
                                   [--markdown] [--wait-idle SECONDS] [--quick]

``--quick`` (what ``spheremap bench --quick`` passes): one thread, the
8k-triangle sphere at 512 and 256 pixels, three repeats, no waiting for an
idle machine.

For each thread count a child process is started with ``LP_NUM_THREADS``
(llvmpipe reads it once, when its context is made) and
``spheremap.set_num_threads`` set to that count, and ``OPENBLAS_NUM_THREADS=1``
so that numpy's BLAS threads do not spin beside the renderers. In the child,
every scene is drawn by spheremap (mode "vertex" and mode "pixel" from plain
numpy arrays, and mode "vertex" again from a prepared ``spheremap.Texture``
and ``spheremap.PreparedMesh``, as every frame after the first of an
animation is drawn) and by Mesa (``tests/mesa_gl.render_sphere_mapped``:
per-vertex GL_SPHERE_MAP, GL_LINEAR, depth test), interleaved repeat by
repeat so that load from elsewhere on the machine hits them alike. The
figures are the median over repeats of each contender's time, and the
ratios the median over repeats of the ratio within each repeat (each pair
measured back to back). Two threads over one is given twice: from those
interleaved times, and from each renderer timed alone, its calls back to
back as a batch of frames draws them (the interleaving leaves caches cold
between calls, which costs a two-thread call relatively more).

What is timed is one call each, from numpy arrays in to an image out:
for Mesa that includes uploading the vertex arrays and the map, drawing,
glFinish and glReadPixels; for spheremap, returning the image.

The scenes (``SCENES``): the five of issue 9 (a 65k-triangle torus at
1024^2, an 8k-triangle sphere at 512^2, a squashed torus at 768^2, a torus
crossing the near plane at 512^2, a 1M-triangle torus at 1024^2), and four
more that stress one thing each: a small frame (the sphere at 256^2), many
sub-pixel triangles (the 1M torus at 512^2), a few large triangles (a floor
seen from above, 1024^2) and clipping (a floor running from under the
camera to the horizon, crossing the near plane and the guard band).

Progress goes to stderr, the table to stdout (``--markdown > table.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
import sys
from pathlib import Path

from harness import (
    OtherLoad,
    interleaved_times,
    log,
    median_ratio,
    print_markdown_table,
    print_text_table,
    processor,
    skip,
    wait_for_idle,
)
import harness  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"


def _scene(kind: str, size: int):
    """(vertices, normals, triangles, modelview, projection, size) of one bench scene."""
    sys.path.insert(0, str(TESTS))
    import numpy as np
    import render_scenes as rs

    pr = rs.perspective(45, 1.0, 0.5, 20)
    if kind == "sphere":
        v, n, t = rs.uv_sphere(64, 64)
        mv = rs.look_at((0.3, 0.4, 2.6), (0, 0, 0))
    elif kind in ("torus", "squashed"):
        v, n, t = rs.torus(1.0, 0.4, 256, 128)
        mv = rs.look_at((0.0, 1.6, 2.6), (0, 0, 0))
        if kind == "squashed":  # a non-uniform scale: normals through the inverse transpose
            mv = mv @ np.diag([1.25, 0.45, 1.0, 1.0])
    elif kind == "near":  # the near part of the ring lies partly in front of the near plane
        v, n, t = rs.torus(1.0, 0.4, 256, 128)
        mv = rs.look_at((0.0, 0.55, 1.05), (0.0, 0.0, -0.6))
    elif kind == "torus1m":
        v, n, t = rs.torus(1.0, 0.4, 1024, 512)
        mv = rs.look_at((0.0, 1.6, 2.6), (0, 0, 0))
    elif kind == "floor":  # 128 large triangles filling most of the frame
        v, n, t = rs.grid(8, 8, 2.0, y=-1.0)
        mv = rs.look_at((0.0, 2.2, 2.4), (0, -1.0, 0))
    elif kind == "horizon":  # from under the camera to far away: near-plane and guard-band clipping
        v, n, t = rs.grid(16, 16, 60.0, y=-1.0)
        mv = rs.look_at((0.0, 0.0, 0.0), (0.0, -0.3, -1.0))
    else:
        raise KeyError(kind)
    return v, n, t, mv, pr, size


#: name: (scene kind, image side). The first five are issue 9's.
SCENES = {
    "torus-65k-1024": ("torus", 1024),
    "sphere-8k-512": ("sphere", 512),
    "squashed-65k-768": ("squashed", 768),
    "near-plane-65k-512": ("near", 512),
    "torus-1m-1024": ("torus1m", 1024),
    "sphere-8k-256": ("sphere", 256),
    "torus-1m-512": ("torus1m", 512),
    "floor-128-1024": ("floor", 1024),
    "horizon-512-512": ("horizon", 512),
}


def build_scene(name: str):
    import numpy as np

    sys.path.insert(0, str(TESTS))
    import render_scenes as rs

    kind, side = SCENES[name]
    v, n, t, mv, pr, size = _scene(kind, side)
    return dict(vertices=v, normals=n, triangles=t, envmap=rs.sphere_map(256), modelview=mv, projection=pr,
                size=(size, size), label=name, triangle_count=int(len(t)), np=np)


def child(threads: int, names, repeat: int) -> None:
    """Runs in the child process: time every scene, print JSON lines."""
    sys.path.insert(0, str(TESTS))
    import mesa_gl
    import spheremap

    spheremap.set_num_threads(threads)
    ok, why = mesa_gl.available()
    if not ok:
        raise SystemExit(f"Mesa unavailable: {why}")
    prepared = hasattr(spheremap, "Texture")
    for name in names:
        s = build_scene(name)
        args = (s["vertices"], s["normals"], s["triangles"], s["envmap"])
        kw = dict(modelview=s["modelview"], projection=s["projection"], size=s["size"])
        runs = {
            "vertex": lambda: spheremap.render(*args, mode="vertex", **kw),
            "pixel": lambda: spheremap.render(*args, mode="pixel", **kw),
            "mesa": lambda: mesa_gl.render_sphere_mapped(*args, s["modelview"], s["projection"], s["size"]),
        }
        if prepared:
            tex = spheremap.Texture(s["envmap"])
            mesh = spheremap.PreparedMesh(*args[:3])
            runs["prepared"] = lambda: spheremap.render(mesh, tex, mode="vertex", **kw)
        for f in runs.values():  # warm up: first-use costs (pools, JIT, buffers) are not timed
            f()
        times = interleaved_times(runs, repeat)
        row = dict(threads=threads, mesh=name, label=name, triangles=s["triangle_count"], size=s["size"][0])
        for k, ts in times.items():
            row[k] = statistics.median(ts) * 1e3
            if k != "mesa":
                row[k + "_ratio"] = median_ratio(ts, times["mesa"])
        # Each renderer alone, frames back to back as a batch or a turntable
        # draws them: the other renderer's work between two calls leaves
        # cold caches that cost a two-thread call relatively more.
        for k in ("vertex", "pixel", "mesa"):
            f = runs[k]
            f()
            alone = []
            for _ in range(repeat):
                start = time.perf_counter()
                f()
                alone.append(time.perf_counter() - start)
            row[k + "_alone"] = statistics.median(alone) * 1e3
        print(json.dumps(row), flush=True)
        print(f"  threads {threads} {name}: " + ", ".join(f"{k} {row[k]:.2f} ms" for k in runs),
              file=sys.stderr, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma list of names from SCENES (default all)")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--wait-idle", type=float, default=30.0,
                    help="before each thread count, wait up to this many seconds for an idle machine")
    ap.add_argument("--quick", action="store_true", help="a small run, for a quick look")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--probe", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.quick:
        a.threads, a.scenes, a.repeat, a.wait_idle = "1", "sphere-8k-512,sphere-8k-256", 3, 0.0
    names = [m.strip() for m in a.scenes.split(",") if m.strip()]
    unknown = [m for m in names if m not in SCENES]
    if unknown:
        ap.error(f"unknown scenes {unknown}; known: {', '.join(SCENES)}")
    if a.probe:
        sys.path.insert(0, str(TESTS))
        import mesa_gl

        ok, why = mesa_gl.available()
        print((why.strip().splitlines() or [""])[0])
        raise SystemExit(0 if ok else 1)
    if a.child is not None:
        child(a.child, names, a.repeat)
        return
    gl_env = dict(os.environ, PYOPENGL_PLATFORM="egl", EGL_PLATFORM="surfaceless", LIBGL_ALWAYS_SOFTWARE="1")
    probe = subprocess.run([sys.executable, __file__, "--probe"], env=gl_env, capture_output=True, text=True)
    if probe.returncode != 0:
        skip(f"needs a Mesa OpenGL context: {probe.stdout.strip() or probe.stderr.strip()[-200:]}")
    rows = []
    for t in [int(x) for x in a.threads.split(",")]:
        env = dict(os.environ, LP_NUM_THREADS=str(t), OPENBLAS_NUM_THREADS="1",
                   PYOPENGL_PLATFORM="egl", EGL_PLATFORM="surfaceless", LIBGL_ALWAYS_SOFTWARE="1")
        print(f"threads {t}:", file=sys.stderr, flush=True)
        cmd = [sys.executable, __file__, "--child", str(t), "--scenes", ",".join(names), "--repeat", str(a.repeat)]
        if a.wait_idle > 0 and wait_for_idle(a.wait_idle, threshold=0.15, sample_s=1.0) >= 0.15:
            log("  (machine still busy; measuring anyway)")
        meter = OtherLoad()
        out = subprocess.run(cmd, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
        other = meter.cores()
        log(f"  other load on the machine meanwhile: {other:.2f} cores")
        new = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        for r in new:
            r["other_load"] = other
        rows += new
    print_table(rows, a.markdown)


def print_table(rows, markdown: bool) -> None:
    prepared = all("prepared" in r for r in rows)
    head = ["threads", "scene", "triangles", "llvmpipe ms", "vertex ms", "pixel ms"]
    head += ["prepared vertex ms"] if prepared else []
    head += ["vertex / llvmpipe", "pixel / llvmpipe"] + (["prepared / llvmpipe"] if prepared else [])
    body = []
    for r in rows:
        b = [str(r["threads"]), r["label"], f"{r['triangles']:,}", f"{r['mesa']:.2f}", f"{r['vertex']:.2f}",
             f"{r['pixel']:.2f}"]
        b += [f"{r['prepared']:.2f}"] if prepared else []
        b += [f"{r['vertex_ratio']:.2f}", f"{r['pixel_ratio']:.2f}"]
        b += [f"{r['prepared_ratio']:.2f}"] if prepared else []
        body.append(b)
    # Two threads against one, per contender, where both were run.
    by = {(r["threads"], r["label"]): r for r in rows}

    def two_over_one(suffix):
        return [(label, {k: by[(1, label)][k + suffix] / by[(2, label)][k + suffix] for k in ("vertex", "pixel", "mesa")})
                for (t, label) in by if t == 2 and (1, label) in by and "vertex" + suffix in by[(1, label)]]

    scaling, alone = two_over_one(""), two_over_one("_alone")
    if markdown:
        print_markdown_table(head, body, "rl" + "r" * (len(head) - 2))
        worst_v = max(r["vertex_ratio"] for r in rows)
        worst_p = max(r["pixel_ratio"] for r in rows)
        print(f"\nWorst ratios: vertex {worst_v:.2f}, pixel {worst_p:.2f} (of llvmpipe's per-vertex time)"
              + (f", prepared vertex {max(r['prepared_ratio'] for r in rows):.2f}." if prepared else "."))
        for title, table in (("from the interleaved times above", scaling),
                             ("each renderer alone (calls back to back, median)", alone)):
            if table:
                print(f"\nTwo threads over one, {title}:\n")
                print("| scene | spheremap vertex, 2 threads / 1 | spheremap pixel | llvmpipe |")
                print("|---|---:|---:|---:|")
                for label, s in table:
                    print(f"| {label} | {s['vertex']:.2f}x | {s['pixel']:.2f}x | {s['mesa']:.2f}x |")
        loads = sorted({(r["threads"], round(r["other_load"], 2)) for r in rows})
        print("\nOther load on the machine during the runs (cores busy with other work): "
              + ", ".join(f"{lo:.2f} at {t} thread{'s' if t > 1 else ''}" for t, lo in loads)
              + f"; load average at the end {os.getloadavg()[0]:.2f}.")
        print(f"\nMachine: {processor()}, {os.cpu_count()} logical CPUs; "
              f"Python {platform.python_version()}.")
    else:
        print_text_table(head, body, right=True, rule=False)
        for how, table in (("", scaling), (" alone", alone)):
            for label, s in table:
                print(f"2 threads / 1{how}, {label}: vertex {s['vertex']:.2f}x, pixel {s['pixel']:.2f}x, "
                      f"llvmpipe {s['mesa']:.2f}x")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('render', "Rendering: spheremap.render against Mesa's llvmpipe", main, isa=_isa))
