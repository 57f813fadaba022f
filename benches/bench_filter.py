#!/usr/bin/env python3
"""Texture filters: PSNR against a box-filtered truth, time, and turntable flicker (issue 22).

    python benches/bench_filter.py [--quick] [--threads 1,2] [--scenes sphere,knot,...] [--repeat 7]

For each closed-form scene of ``filter_truth.SCENES`` (the truths are made
there, and cached), each ``filter=`` value ``spheremap.render`` accepts
(found by trying the known names, so new ones join when they land), each
mode (vertex, pixel), and 2x2 and 4x4 supersampled bilinear as the brute
force contenders, at each thread count: PSNR against the truth over the
pixels the surface covers wholly, and time per render (median of
interleaved repeats, with its range), with each contender's time as a
multiple of bilinear's in the same mode, measured side by side. Mesa's
llvmpipe draws the same scene per vertex with GL_LINEAR, with mipmaps
(GL_LINEAR_MIPMAP_LINEAR) and with mipmaps and 16x anisotropy; spheremap's
vertex-mode rows also give their PSNR against Mesa's image with the
matching filter (bilinear against GL_LINEAR, trilinear against mipmaps,
anisotropic against mipmaps + 16x).

Each thread count runs in a subprocess of its own, because llvmpipe reads
LP_NUM_THREADS once, when its context is made. spheremap renders from a
``PreparedMesh`` and a ``Texture`` made once (as an animation's frames
do); Mesa keeps its texture and mip levels from call to call
(``keep_texture=True``), its times include the PyOpenGL state calls, the
client-memory draw and glReadPixels.

``knot``: the 36-frame turntable of the built-in scene (the CLI's cameras,
the world-fixed sky's map, a finer knot mesh so that facets are not the
error), against the analytic tube's truth (``filter_truth.knot_cast``):
the frame-to-frame flicker of the error, mean |(render - truth)[f+1] -
(render - truth)[f]| over the pixels both frames cover wholly (0..255
units), per filter and mode, and as a multiple of bilinear's.

Writes ``benches/results/filter.json`` and a dated copy (``--out DIR``: there
instead), with ``harness.write_result``, and prints the tables.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

import filter_truth as ft  # noqa: E402
from harness import OtherLoad, interleaved_times, log, print_markdown_table, write_result  # noqa: E402

#: Names ``filter=`` may take; those ``render`` refuses today are left out.
KNOWN_FILTERS = ("nearest", "bilinear", "trilinear", "anisotropic")
MODES = ("vertex", "pixel")
#: Mesa's contenders: label -> render_sphere_mapped options.
MESA = {
    "bilinear": dict(filter="bilinear"),
    "trilinear": dict(filter="trilinear"),
    "trilinear + 16x aniso": dict(filter="trilinear", max_anisotropy=16.0),
}
#: Which Mesa image a spheremap vertex-mode filter is held to.
MESA_MATCH = {"bilinear": "bilinear", "trilinear": "trilinear", "anisotropic": "trilinear + 16x aniso"}
QUICK_DIVISOR = 4


def discover_filters() -> list:
    """The names of ``KNOWN_FILTERS`` that ``spheremap.render`` accepts (tried on a 4x4 picture)."""
    import spheremap

    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    n = np.tile(np.float32([0, 0, 1]), (3, 1))
    t = np.array([[0, 1, 2]])
    env = np.full((8, 8, 3), 128, np.uint8)
    mv = np.eye(4)
    mv[2, 3] = -3
    accepted = []
    for name in KNOWN_FILTERS:
        try:
            spheremap.render(v, n, t, env, modelview=mv, projection=ft.an.perspective(40, 1, 0.5, 10), size=4,
                             filter=name)
        except ValueError:
            continue
        accepted.append(name)
    return accepted


def contenders(filters) -> list:
    """(label, renderer, mode, filter, options) of every contender."""
    out = []
    for mode in MODES:
        for f in filters:
            out.append((f"spheremap {mode} {f}", "spheremap", mode, f, dict(mode=mode, filter=f)))
        for k in (2, 4):
            out.append((f"spheremap {mode} bilinear ss{k}", "spheremap", mode, f"bilinear, supersample={k}",
                        dict(mode=mode, filter="bilinear", supersample=k)))
    for label, options in MESA.items():
        out.append((f"Mesa {label}", "Mesa", "vertex", label, options))
    return out


def scene_list(args) -> list:
    names = [s for s in args.scenes.split(",") if s]
    for s in names:
        if s != "knot" and s not in ft.SCENES:
            raise SystemExit(f"unknown scene {s!r}; known: {', '.join(ft.SCENES)}, knot")
    return names


def sized(name: str, quick: bool) -> "ft.Scene":
    scene = ft.SCENES[name]
    return scene.scaled(scene.size // QUICK_DIVISOR) if quick else scene


# ---------------------------------------------------------------------------
# One thread count, in its own process


def worker(threads: int, names: list, quick: bool, repeat: int, k: int, out_path: str) -> None:
    os.environ["LP_NUM_THREADS"] = str(threads)  # before the Mesa context exists
    import mesa_gl
    import spheremap

    spheremap.set_num_threads(threads)
    filters = discover_filters()
    ok, why = mesa_gl.available()
    env = ft.sky_map()
    texture = spheremap.Texture(env)
    rows = []
    meter = OtherLoad()
    for name in names:
        scene = sized(name, quick)
        want, mask = ft.truth(scene, env, k)
        v, n, t = scene.mesh()
        mesh = spheremap.PreparedMesh(v, n, t)
        kw = dict(modelview=scene.modelview, projection=scene.projection, size=scene.size)
        runs, meta = {}, {}
        for label, renderer, mode, filt, options in contenders(filters):
            if renderer == "spheremap":
                runs[label] = lambda o=options: spheremap.render(mesh, texture, **kw, **o)
            elif ok:
                runs[label] = lambda o=options: mesa_gl.render_sphere_mapped(
                    v, n, t, env, scene.modelview, scene.projection, scene.size, keep_texture=True,
                    texture_key="sky", **o)
            else:
                continue
            meta[label] = (renderer, mode, filt)
        images = {label: f() for label, f in runs.items()}  # warm-up, and the picture to score
        times = interleaved_times(runs, repeat)
        for label in runs:
            renderer, mode, filt = meta[label]
            base = f"spheremap {mode} bilinear" if renderer == "spheremap" else "Mesa bilinear"
            ratio = statistics.median(a / b for a, b in zip(times[label], times[base]))
            vs_mesa = None
            if renderer == "spheremap" and mode == "vertex" and filt in MESA_MATCH and ok:
                vs_mesa = ft.an.psnr_against(images[label], images[f"Mesa {MESA_MATCH[filt]}"].astype(np.float64),
                                             mask)
            rows.append(dict(scene=f"{name} {scene.size}²", renderer=renderer, mode=mode, filter=filt,
                             threads=threads, psnr_db=ft.an.psnr_against(images[label], want, mask),
                             ms=1e3 * statistics.median(times[label]), ms_min=1e3 * min(times[label]),
                             ms_max=1e3 * max(times[label]), ratio=ratio, vs_mesa_db=vs_mesa,
                             pixels=int(mask.sum())))
            log(f"[{threads}T] {name}: {label}: {rows[-1]['psnr_db']:.2f} dB, {rows[-1]['ms']:.1f} ms, "
                f"x{ratio:.2f}")
    doc = dict(rows=rows, filters=filters, mesa=(mesa_gl.context().describe() if ok else why),
               mesa_max_anisotropy=(mesa_gl.max_anisotropy_limit() if ok else None),
               other_load=meter.cores(), isa=spheremap.isa())
    Path(out_path).write_text(json.dumps(doc))


# ---------------------------------------------------------------------------
# The knot's turntable


def knot(quick: bool, threads: int) -> dict:
    import spheremap

    spheremap.set_num_threads(threads)
    tt = ft.Turntable(size=64, frames=12, k=5, segments=768, sides=64) if quick else ft.Turntable()
    log(f"knot: truth of {tt.frames} frames at {tt.size}², {tt.k}x{tt.k} samples (cached after the first run)")
    truths, masks = tt.truth(progress=lambda f: log(f"  knot truth frame {f + 1}/{tt.frames}"))
    env = tt.sphere_map()
    texture = spheremap.Texture(env)
    mesh = spheremap.PreparedMesh(*tt.mesh())
    views = tt.views()
    rows = []
    for label, renderer, mode, filt, options in contenders(discover_filters()):
        if renderer != "spheremap":
            continue
        frames = [spheremap.render(mesh, texture, modelview=mv, projection=pr, size=tt.size, **options)
                  for mv, pr in views]
        psnr = [ft.an.psnr_against(f, t, m) for f, t, m in zip(frames, truths, masks)]
        rows.append(dict(mode=mode, filter=filt, flicker=ft.flicker(frames, truths, masks),
                         psnr_db=float(np.mean(psnr)), psnr_min=float(np.min(psnr))))
        log(f"knot: {label}: flicker {rows[-1]['flicker']:.3f}, mean PSNR {rows[-1]['psnr_db']:.2f} dB")
    for r in rows:
        base = next(b for b in rows if b["mode"] == r["mode"] and b["filter"] == "bilinear")
        r["ratio"] = r["flicker"] / base["flicker"]
    return dict(rows=rows, frames=tt.frames, size=tt.size, k=tt.k, mesh=f"knot_mesh(segments={tt.segments}, "
                f"sides={tt.sides})", pixels=int(masks.sum(axis=(1, 2)).mean()))


# ---------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, few repeats (a test run)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--scenes", default=",".join(list(ft.SCENES) + ["knot"]))
    ap.add_argument("--repeat", type=int, default=None, help="interleaved repeats (default 7, quick 3)")
    ap.add_argument("--k", type=int, default=None, help=f"truth samples per pixel side (default {ft.K}, quick 5)")
    ap.add_argument("--out", default=None, help="a folder for filter.json instead of benches/results "
                                                "(quick runs write nothing unless given)")
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker-out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    names = scene_list(args)
    closed = [s for s in names if s != "knot"]
    repeat = args.repeat or (3 if args.quick else 7)
    k = args.k or (5 if args.quick else ft.K)
    if k % 2 == 0 or k < 3:
        raise SystemExit("--k must be odd and at least 3")
    if args.worker is not None:
        worker(args.worker, closed, args.quick, repeat, k, args.worker_out)
        return 0
    threads = [int(x) for x in args.threads.split(",") if x]

    env = ft.sky_map()
    for name in closed:
        scene = sized(name, args.quick)
        log(f"truth: {name} {scene.size}², {k}x{k} samples (cached after the first run)")
        ft.truth(scene, env, k)

    rows, docs = [], {}
    for n_threads in threads:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "rows.json"
            cmd = [sys.executable, __file__, "--worker", str(n_threads), "--worker-out", str(out),
                   "--scenes", ",".join(closed), "--repeat", str(repeat), "--k", str(k)]
            if args.quick:
                cmd.append("--quick")
            if closed:
                subprocess.run(cmd, check=True)
                docs[n_threads] = json.loads(out.read_text())
                rows += docs[n_threads]["rows"]
    knot_doc = knot(args.quick, threads[0]) if "knot" in names else None

    import spheremap

    first = docs[threads[0]] if docs else {}
    tables = []
    if rows:
        body = []
        for r in rows:
            body.append([r["scene"], r["renderer"], r["mode"], r["filter"], r["threads"], round(r["psnr_db"], 2),
                         round(r["ms"], 2), f"{r['ms_min']:.2f}-{r['ms_max']:.2f}", round(r["ratio"], 2),
                         None if r["vs_mesa_db"] is None else round(r["vs_mesa_db"], 2)])
        notes = [
            f"Truth: {k}x{k} rays per pixel at the centres of a regular grid of strata, float64 closed-form "
            "surfaces with exact normals, GL_SPHERE_MAP, GL_LINEAR in the same 8-bit map (benches/filter_truth.py).",
            "PSNR over the pixels all of whose truth samples hit the surface; meshes are fine (about 150k "
            "triangles) so geometry is not the error.",
            f"The map is the built-in sky, {ft.MAP_SIZE}² (its checker floor aliases), attached to the eye.",
            "ms: median of interleaved repeats (range after it); x bilinear: median over repeats of the time "
            "over bilinear's in the same mode and run (Mesa's over Mesa bilinear).",
            "spheremap renders from a PreparedMesh and a Texture made once; Mesa keeps its texture (and mip "
            "levels) from call to call, but is handed the mesh's arrays each time (glDrawElements from client "
            "memory) and its times include the PyOpenGL calls and glReadPixels.",
            "dB vs Mesa: a spheremap vertex-mode image against Mesa's with the matching filter, same pixels.",
            f"Mesa: {first.get('mesa')}; GL_MAX_TEXTURE_MAX_ANISOTROPY {first.get('mesa_max_anisotropy')}.",
            "Other load during each thread count's run (cores busy with other work): "
            + ", ".join(f"{t} threads {d['other_load']:.2f}" for t, d in docs.items()) + ".",
            f"Filters render() accepts: {', '.join(first.get('filters', []))}.",
        ]
        tables.append(dict(title="Texture filters against a box-filtered truth",
                           columns=["scene", "renderer", "mode", "filter", "threads", "PSNR dB", "ms", "ms range",
                                    "x bilinear", "dB vs Mesa"],
                           rows=body, notes=notes))
    if knot_doc:
        body = [[r["mode"], r["filter"], round(r["flicker"], 3), round(r["ratio"], 2), round(r["psnr_db"], 2),
                 round(r["psnr_min"], 2)] for r in knot_doc["rows"]]
        tables.append(dict(
            title=f"Turntable flicker: the built-in knot, {knot_doc['frames']} frames at {knot_doc['size']}²",
            columns=["mode", "filter", "flicker", "x bilinear", "mean PSNR dB", "worst frame dB"], rows=body,
            notes=[
                "flicker: mean |(render - truth)[f+1] - (render - truth)[f]| over consecutive frames (0..255 units), "
                "over the pixels both frames cover wholly.",
                f"Truth: the analytic tube around the knot's centre curve, {knot_doc['k']}x{knot_doc['k']} rays per "
                "pixel, exact normals (filter_truth.knot_cast); the CLI's turntable cameras and the world-fixed sky.",
                f"Rendered: {knot_doc['mesh']}, black background; about {knot_doc['pixels']} pixels a frame measured.",
            ]))
    for table in tables:
        print(f"\n### {table['title']}\n")
        print_markdown_table(table["columns"], table["rows"], title=table["title"], notes=table["notes"])
        for note in table["notes"]:
            print(f"- {note}")
    if tables and (args.out or not args.quick):
        folder = Path(args.out) if args.out else None
        path = write_result("filter", "Texture filters: PSNR against a box-filtered truth, time and flicker",
                            isa=first.get("isa", spheremap.isa()), folder=folder, dated=args.out is None)
        log(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
