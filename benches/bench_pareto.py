#!/usr/bin/env python3
"""Speed against error, in one picture: the precision ladder and the renderers.

    python benches/bench_pareto.py [--out pareto] [--quick]
    python benches/bench_pareto.py --out docs/images/pareto   # the repository's picture

Left panel, texture coordinates (log-log): throughput at 1e6 float32 vertices,
1 and 2 threads, against the worst error in (s, t) over the hard cases
(silhouettes, the rim down to 1e-7 rad, normals of length 1e-3..1e3,
distances 1e-3..1e4). Every contender of ``bench_texcoords.py`` is a point:
spheremap's three precision modes, its two fakes (normal-only and matcap,
whose error is the texture-coordinate error the fake costs), the C
GL_NORMALIZE and unit-normal loops, numba and numpy. Mesa's texgen has no
fair time here (its feedback-mode read-back is not a texgen kernel), so it
is an error-only line. Lower right is better.

Right panel, rendering: milliseconds per 512x512 frame against PSNR to an
analytic box-filtered truth (``tests/analytic_scenes.box_truth``: a ray-cast
sphere and torus, float64, exact normals, GL_LINEAR lookups in the same
map, ``TRUTH_K`` x ``TRUTH_K`` rays a pixel averaged: what a pixel should
show; cached as ``benches/filter_truth`` caches its truths), for spheremap
per vertex, per pixel, with each texture filter (bilinear, trilinear,
anisotropic), supersampled, with curved refinement, the two fakes, and
Mesa's llvmpipe at the same thread count. Lower right is better (less
time, more dB).

Each panel marks its Pareto front: the points no other point beats on both
axes. The machine, instruction set, thread counts and versions are printed
on the plot; PNG, SVG and the JSON of every figure are written side by side
(``OUT.png``, ``OUT.svg``, ``OUT.json``), so that two machines can be
compared.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
TESTS = ROOT / "tests"
sys.path.insert(0, str(BENCH_DIR))
sys.path.insert(0, str(TESTS))

from harness import interleaved_times, log  # noqa: E402
import harness  # noqa: E402


def pareto_front(points, better_x, better_y):
    """Indices of the points not dominated: no other is at least as good on both
    axes and better on one. ``better_x(a, b)`` is True when a beats b on x."""
    front = []
    for i, (x, y) in enumerate(points):
        dominated = any(
            (not better_x(x, x2) and not better_y(y, y2)) and (better_x(x2, x) or better_y(y2, y))
            for j, (x2, y2) in enumerate(points) if j != i
        )
        if not dominated:
            front.append(i)
    return front


# --------------------------------------------------------------------------- #
# Texture coordinates
# --------------------------------------------------------------------------- #

def kernel_points(quick: bool, threads: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "kernels.json"
        cmd = [sys.executable, str(BENCH_DIR / "bench_texcoords.py"), "--sizes", "1000000",
               "--threads", threads, "--json", str(out)]
        if quick:
            cmd += ["--repeat", "3", "--min-time", "0.05"]
        log("kernels: " + " ".join(cmd[1:]))
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        doc = json.loads(out.read_text())
    points = []
    for row in doc["rows"]:
        hard = doc["hard_errors"].get(row["key"])
        if hard is None:  # the roofline computes nothing
            continue
        worst = max(v for k, v in hard.items() if k != "label")
        points.append(dict(label=row["label"], key=row["key"], threads=row["threads"],
                           mvert_per_s=row["mvert_per_s"], worst_error=worst, other_load=row["other_load"]))
    return dict(machine=doc["machine"], points=points, notes=doc["notes"])


def mesa_texgen_error() -> dict:
    """Mesa's texgen error on the same hard cases, against the same reference."""
    import bench_texcoords as bt
    import mesa_gl
    import spheremap

    ok, why = mesa_gl.available()
    if not ok:
        return dict(error=None, why=why)
    hard = bt.make_hard_cases(bt.HARD_CASES_PER_CATEGORY, 20240613 + 1)
    _, hard_ref = bt.choose_references(spheremap, *next(iter(hard.values())), [])
    errors = {}
    for name, (p, n) in hard.items():
        st = mesa_gl.sphere_map_texcoords(p, n)
        ref = hard_ref.fn(p, n)
        finite = np.isfinite(st).all(axis=1)
        errors[name] = bt.max_abs_err(np.where(finite[:, None], st, ref[0]), ref)
        errors[name + " (NaN results)"] = int((~finite).sum())
    worst = max(v for k, v in errors.items() if not k.endswith("(NaN results)"))
    return dict(error=worst, per_case=errors, renderer=mesa_gl.context().describe())


# --------------------------------------------------------------------------- #
# Rendering
# --------------------------------------------------------------------------- #

#: Rays per pixel side of the render panel's box-filtered truth (odd, so that
#: no supersampled contender's samples coincide with the truth's).
TRUTH_K = 7


def box_truth(A, name: str, env: np.ndarray, k: int):
    """The box-filtered truth of ``A.CASES[name]`` at ``A.SIZE``: (image, full), cached."""
    import hashlib

    import filter_truth as ft

    case = A.CASES[name]
    key = ft._digest("pareto", name, A.SIZE, k, hashlib.sha256(env.tobytes()).hexdigest())

    def make():
        image, full, _ = A.box_truth(case.surface, case.modelview, case.projection(A.SIZE), A.SIZE, env, k)
        return {"image": image, "mask": full}

    got = ft._cached(key, make)
    return got["image"], got["mask"]


def render_points(quick: bool, threads: int) -> dict:
    os.environ["LP_NUM_THREADS"] = str(threads)  # before the Mesa context exists
    import analytic_scenes as A
    import mesa_gl
    import spheremap

    spheremap.set_num_threads(threads)
    env = A.envmap()
    if env.dtype != np.uint8:  # one 8-bit map for every renderer, as GL would be given it
        env = np.clip(np.rint(np.asarray(env, np.float64) * 255.0), 0, 255).astype(np.uint8)
    ok, why = mesa_gl.available()
    contenders = {
        "spheremap vertex": dict(mode="vertex"),
        "spheremap pixel": dict(mode="pixel"),
        "spheremap vertex, trilinear": dict(mode="vertex", filter="trilinear"),
        "spheremap pixel, trilinear": dict(mode="pixel", filter="trilinear"),
        "spheremap vertex, anisotropic": dict(mode="vertex", filter="anisotropic"),
        "spheremap pixel, anisotropic": dict(mode="pixel", filter="anisotropic"),
        "spheremap vertex, 2x2 supersampled": dict(mode="vertex", supersample=2),
        "spheremap pixel, 2x2 supersampled": dict(mode="pixel", supersample=2),
        "spheremap vertex, refine=auto": dict(mode="vertex", refine="auto"),
        "spheremap pixel, refine=auto": dict(mode="pixel", refine="auto"),
        "spheremap normal-only (fake)": dict(mode="vertex", mapping="normal"),
        "spheremap matcap (fake)": dict(mode="vertex", mapping="matcap"),
    }
    repeat = 3 if quick else 7
    results = []
    for name in ("sphere 24x12", "torus 32x16, side"):
        case = A.CASES[name]
        v, n, t = case.mesh()
        kw = dict(modelview=case.modelview, projection=case.projection(A.SIZE), size=A.SIZE)
        runs = {label: (lambda o=o: spheremap.render(v, n, t, env, **kw, **o)) for label, o in contenders.items()}
        if ok:
            runs["Mesa llvmpipe (per vertex)"] = lambda: mesa_gl.render_sphere_mapped(
                v, n, t, env, case.modelview, case.projection(A.SIZE), (A.SIZE, A.SIZE))
        images = {label: f() for label, f in runs.items()}  # warm-up, and the picture to score
        times = interleaved_times(runs, repeat)  # interleaved, so drift hits every contender alike
        want, full = box_truth(A, name, env, 3 if quick else TRUTH_K)
        for label in runs:
            results.append(dict(scene=name, label=label, ms=1e3 * statistics.median(times[label]),
                                psnr_db=A.psnr_against(images[label], want, full)))
            log(f"render {name}: {label}: {results[-1]['ms']:.1f} ms, {results[-1]['psnr_db']:.1f} dB")
    return dict(threads=threads, points=results, mesa=(mesa_gl.context().describe() if ok else why))


# --------------------------------------------------------------------------- #
# The picture
# --------------------------------------------------------------------------- #

def place_labels(ax, items, fontsize: float = 7, obstacles=()) -> dict:
    """Annotates each (x, y, text) of ``items`` beside its point, where its box (measured by the
    renderer) overlaps no label placed before it, no point's marker and none of the ``obstacles``
    (display-space boxes: a legend), and stays inside the axes: to the right of the point first,
    then to its left, each stepped up and down a line at a time; crowded points keep the place that
    overlaps least. Call once the figure's layout and the axes' scales are final (``tight_layout``
    first: it moves the axes, and the labels with their points only in points of offset).
    Returns each text's (horizontal side, vertical offset in points)."""
    ax.autoscale_view()
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    to_px = fig.dpi / 72.0
    frame = ax.get_window_extent(renderer)
    marker = 4 * to_px  # half the side of a point's marker box (60 points squared, the larger, is 7.7 points a side)
    markers = [(px - marker, py - marker, px + marker, py + marker)
               for px, py in (ax.transData.transform((x, y)) for x, y, _ in items)]
    blocked = [tuple(b) for b in obstacles]
    placed: list = []
    offsets: dict = {}
    steps = [5, -13, 15, -23, 25, -33, 35, -43, 45, -53, 55]  # points; the first clear the marker

    def overlap(a, b) -> float:
        w = min(a[2], b[2]) - max(a[0], b[0])
        h = min(a[3], b[3]) - max(a[1], b[1])
        return max(w, 0.0) * max(h, 0.0)

    def outside(box) -> float:
        inner = (max(box[0], frame.x0), max(box[1], frame.y0), min(box[2], frame.x1), min(box[3], frame.y1))
        area = (box[2] - box[0]) * (box[3] - box[1])
        return area - max(inner[2] - inner[0], 0.0) * max(inner[3] - inner[1], 0.0)

    for x, y, text in sorted(items, key=lambda it: (it[0], it[1])):
        px, py = ax.transData.transform((x, y))
        note = ax.annotate(text, (x, y), fontsize=fontsize, xytext=(4, 3), textcoords="offset points")
        extent = note.get_window_extent(renderer)
        width, height = extent.width, extent.height
        best = None
        for dy in steps:
            for side in (1, -1):
                x0 = px + 4 * to_px if side > 0 else px - 4 * to_px - width
                y0 = py + dy * to_px
                box = (x0, y0, x0 + width, y0 + height)
                cost = (sum(overlap(box, other) for other in placed + blocked + markers)
                        + 4 * outside(box))
                if best is None or cost < best[0] - 1e-9:
                    best = (cost, side, dy, box)
            if best[0] == 0:
                break
        _, side, dy, box = best
        placed.append(box)
        offsets[text] = (side, dy)
        note.remove()  # measured; drawn again where it goes, with a leader line when moved off its point
        ax.annotate(text, (x, y), fontsize=fontsize, xytext=(4 * side, dy), textcoords="offset points",
                    ha="left" if side > 0 else "right",
                    arrowprops=None if abs(dy) < 10 else dict(arrowstyle="-", lw=0.4, color="0.5"))
    return offsets


def label_boxes(ax) -> list:
    """The display-space boxes of the annotations on ``ax``, as drawn (for checking the placement)."""
    import matplotlib.text

    renderer = ax.figure.canvas.get_renderer()
    # Text's own extent: an Annotation's includes its leader line
    return [matplotlib.text.Text.get_window_extent(t, renderer) for t in ax.texts
            if isinstance(t, matplotlib.text.Annotation)]


def _log_ticks(axis) -> None:
    """Ticks at 1, 2 and 5 of each decade, labelled as plain numbers, and no minor labels: matplotlib's
    own minor labels (3x10^0 4x10^0 ...) run into each other on an axis spanning a decade or so."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def draw(doc: dict, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(15, 7.2))
    pts = doc["kernels"]["points"]
    markers = {1: "o", 2: "s", None: "D"}
    xy = [(p["mvert_per_s"], max(p["worst_error"], 1e-9)) for p in pts]
    labels1: list = []
    front = set(pareto_front(xy, lambda a, b: a > b, lambda a, b: a < b))
    for i, p in enumerate(pts):
        x, y = xy[i]
        colour = "tab:red" if p["key"].startswith("sm-") else "tab:blue"
        ax1.scatter(x, y, marker=markers.get(p["threads"], "o"), s=60 if i in front else 30,
                    c=colour, edgecolors="black" if i in front else "none", zorder=3)
        thr = "" if p["threads"] is None else f" ({p['threads']}t)"
        labels1.append((x, y, p["label"] + thr))
    f_pts = sorted((xy[i] for i in front), key=lambda q: q[0])
    ax1.plot([q[0] for q in f_pts], [q[1] for q in f_pts], "k--", lw=0.8, zorder=2, label="Pareto front")
    mesa = doc.get("mesa_texgen", {})
    if mesa.get("error"):
        ax1.axhline(mesa["error"], color="tab:green", lw=1, ls=":", label="Mesa llvmpipe texgen (error only)")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_ylim(top=max(q[1] for q in xy) * 30)  # room for the labels stacked above the top row
    ax1.set_xlabel("throughput, Mvert/s (1e6 float32 vertices; o 1 thread, s 2 threads, D single-threaded)")
    ax1.set_ylabel("worst error in (s, t) over the hard cases")
    ax1.set_title("texture coordinates: speed against error")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8, loc="lower right")

    rp = doc["render"]["points"]
    labels2: list = []
    for scene, colour in (("sphere 24x12", "tab:purple"), ("torus 32x16, side", "tab:orange")):
        sub = [p for p in rp if p["scene"] == scene]
        xy2 = [(p["ms"], p["psnr_db"]) for p in sub]
        front2 = set(pareto_front(xy2, lambda a, b: a < b, lambda a, b: a > b))
        for i, p in enumerate(sub):
            ax2.scatter(*xy2[i], c=colour, s=60 if i in front2 else 30,
                        edgecolors="black" if i in front2 else "none", zorder=3,
                        marker="^" if "Mesa" in p["label"] else "o")
            labels2.append((*xy2[i], p["label"].replace("spheremap ", "")))
        f2 = sorted((xy2[i] for i in front2))
        ax2.plot([q[0] for q in f2], [q[1] for q in f2], "--", color=colour, lw=0.8, label=f"{scene}: Pareto front")
    ax2.set_xscale("log")
    _log_ticks(ax2.xaxis)
    if max(q[0] for q in xy) / min(q[0] for q in xy) < 1e3:  # few decades: the same plain ticks
        _log_ticks(ax1.xaxis)
    ax2.set_xlabel(f"ms per 512x512 frame ({doc['render']['threads']} threads; llvmpipe LP_NUM_THREADS the same)")
    ax2.set_ylabel("PSNR against the analytic surface, dB (covered pixels)")
    ax2.set_title("rendering: time against fidelity to the true surface")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8, loc="lower right")

    m = doc["kernels"]["machine"]
    caption = (f"{m.get('cpu', '?')}; {m.get('cores', '')}; spheremap {m.get('spheremap', '?')} isa "
               f"{m.get('spheremap isa', '?')}; numpy {m.get('numpy', '?')}; numba {m.get('numba', 'absent')}; "
               f"{m.get('gcc', '')}; Mesa: {doc['render'].get('mesa', '?')}; {doc['date']}")
    fig.text(0.01, 0.005, caption, fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    for ax in (ax1, ax2):  # the layout is final: the axes' data-to-pixel maps hold from here
        ax.autoscale_view()
        ax.set_xlim(ax.get_xlim())
        ax.set_ylim(ax.get_ylim())
    renderer = fig.canvas.get_renderer()
    place_labels(ax1, labels1, obstacles=[ax1.get_legend().get_window_extent(renderer).extents])
    place_labels(ax2, labels2, obstacles=[ax2.get_legend().get_window_extent(renderer).extents])
    fig.savefig(out.with_suffix(".png"), dpi=110)
    fig.savefig(out.with_suffix(".svg"))
    log(f"wrote {out.with_suffix('.png')} and {out.with_suffix('.svg')}")
    return fig


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="pareto",
                    help="path without suffix for OUT.png, OUT.svg and OUT.json (default: pareto, in the current "
                         "folder; --out docs/images/pareto refreshes the repository's own picture)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (rough figures)")
    ap.add_argument("--threads", default="1,2", help="thread counts for the kernels (default 1,2)")
    ap.add_argument("--render-threads", type=int, default=2, help="threads for both renderers (default 2)")
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = dict(date=time.strftime("%Y-%m-%d"))
    doc["kernels"] = kernel_points(args.quick, args.threads)
    doc["mesa_texgen"] = mesa_texgen_error()
    doc["render"] = render_points(args.quick, args.render_threads)
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1))
    draw(doc, out)
    print(f"| contender | threads | Mvert/s | worst hard-case error |\n|---|---|---|---|")
    for p in doc["kernels"]["points"]:
        print(f"| {p['label']} | {p['threads'] or '1*'} | {p['mvert_per_s']:.0f} | {p['worst_error']:.2g} |")
    if doc["mesa_texgen"].get("error"):
        print(f"| Mesa llvmpipe texgen | - | - | {doc['mesa_texgen']['error']:.2g} |")
    print(f"\n| scene | contender | ms per frame | PSNR, dB |\n|---|---|---|---|")
    for p in doc["render"]["points"]:
        print(f"| {p['scene']} | {p['label']} | {p['ms']:.1f} | {p['psnr_db']:.1f} |")
    return 0


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('pareto', 'Speed against error (the picture docs/images/pareto.png)', main, isa=_isa))
