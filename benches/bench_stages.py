#!/usr/bin/env python3
"""Where a render call's time goes, stage by stage.

    python benches/bench_stages.py [--threads 1,2] [--scenes NAME,...] [--repeat 15]
                                   [--mode vertex] [--prepared] [--markdown]

The scenes are ``bench_render.py``'s. Each is rendered ``--repeat`` times
(after one warm-up call) with the rasterizer's stage clocks on
(``spheremap._core._profile_render``, ``rust/src/raster/profile.rs``); each
column is the median over the repeats, in milliseconds:

* python: ``spheremap.render``'s own work before and after the compiled
  call (argument checks, conversions, ``precision="auto"``): the call's
  wall time minus the compiled call's;
* binding: the compiled call minus the rasterizer (numpy arrays to slices,
  releasing the GIL, the hand-off to a pool worker and back, the frame
  returned as a numpy array without a copy);
* check: options and every triangle index; texture: the map to 8-bit
  texels with the disk mask; vertex; bin (clipping included); tiles (wall
  clock; and, summed over threads, the CPU time spent in setup and
  rasterizing, and in shading and copying tiles out); resolve (tiles into
  the frame);
* total: the whole call as the user sees it.

With ``--prepared`` the map and mesh are a ``spheremap.Texture`` and a
``spheremap.PreparedMesh`` made once, as an animation's frames draw them.
Each thread count runs in a child process (``spheremap.set_num_threads``
before anything else), as ``bench_render.py`` does.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_render  # noqa: E402
from harness import print_markdown_table, print_text_table  # noqa: E402
import harness  # noqa: E402

COLUMNS = ["python", "binding", "check", "texture", "vertex", "bin", "tiles", "raster_cpu", "shade_cpu",
           "resolve", "total"]


def child(threads: int, names, repeat: int, mode: str, prepared: bool) -> None:
    import spheremap
    from spheremap import _core

    spheremap.set_num_threads(threads)
    _core._profile_render(True)
    for name in names:
        s = bench_render.build_scene(name)
        kw = dict(modelview=s["modelview"], projection=s["projection"], size=s["size"], mode=mode)
        if prepared:
            tex = spheremap.Texture(s["envmap"])
            mesh = spheremap.PreparedMesh(s["vertices"], s["normals"], s["triangles"])
            args: tuple = (mesh, tex)
        else:
            args = (s["vertices"], s["normals"], s["triangles"], s["envmap"])
        real = _core.render
        inner = []

        def timed_core(*a, **k):  # the compiled call's wall time
            t0 = time.perf_counter()
            out = real(*a, **k)
            inner.append(time.perf_counter() - t0)
            return out

        _core.render = timed_core
        try:
            spheremap.render(*args, **kw)
            rows = []
            for _ in range(repeat):
                inner.clear()
                t0 = time.perf_counter()
                spheremap.render(*args, **kw)
                total = time.perf_counter() - t0
                st = _core._render_stages()
                row = {k: st[k] for k in COLUMNS[2:-1]}
                row["python"] = total - sum(inner)
                row["binding"] = sum(inner) - st["total"]
                row["total"] = total
                rows.append(row)
        finally:
            _core.render = real
        med = {k: statistics.median(r[k] for r in rows) * 1e3 for k in COLUMNS}
        print(json.dumps(dict(threads=threads, scene=name, **med)), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--scenes", default=",".join(bench_render.SCENES))
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--mode", default="vertex", choices=("vertex", "pixel"))
    ap.add_argument("--prepared", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    names = [n.strip() for n in a.scenes.split(",") if n.strip()]
    if a.child is not None:
        child(a.child, names, a.repeat, a.mode, a.prepared)
        return
    rows = []
    for t in [int(x) for x in a.threads.split(",")]:
        cmd = [sys.executable, __file__, "--child", str(t), "--scenes", ",".join(names), "--repeat", str(a.repeat),
               "--mode", a.mode] + (["--prepared"] if a.prepared else [])
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        out = subprocess.run(cmd, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
        rows += [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    head = ["threads", "scene"] + COLUMNS
    body = [[str(r["threads"]), r["scene"]] + [f"{r[k]:.3f}" for k in COLUMNS] for r in rows]
    if a.markdown:
        print_markdown_table([h.replace("_", " ") for h in head], body, "rl" + "r" * (len(head) - 2))
        print(f"\nmode {a.mode}{', prepared Texture and PreparedMesh' if a.prepared else ', plain arrays'}; "
              f"load average {os.getloadavg()[0]:.2f} at the end.")
    else:
        print_text_table(head, body, right=True, rule=False)

def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('stages', "Where a render's time goes, stage by stage", main, isa=_isa))
