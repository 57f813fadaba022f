"""The speed-against-error picture's label placement (benches/bench_pareto.py).

Needs matplotlib (the ``bench`` extra); skipped without it."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
import bench_pareto  # noqa: E402


def test_labels_of_crowded_points_are_moved_apart_and_lone_ones_stay():
    fig, ax = plt.subplots()
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.scatter([100, 105, 110, 1e4], [1.0, 1.0, 1.0, 1e-6])
    offsets = bench_pareto.place_labels(
        ax, [(100, 1.0, "C unit-normal loop"), (105, 1.0, "C textbook loop"),
             (110, 1.0, "numba njit fastmath"), (1e4, 1e-6, "spheremap fast")])
    plt.close(fig)
    crowded = [offsets[t] for t in ("C unit-normal loop", "C textbook loop", "numba njit fastmath")]
    assert len(set(crowded)) == 3, offsets
    # nothing near it: the first height; on the left, as the axes end just right of it
    assert offsets["spheremap fast"] == (-1, 5), offsets


def test_the_picture_is_drawn_from_a_run_of_json(tmp_path):
    point = dict(key="sm-fast", label="spheremap fast", threads=1, mvert_per_s=500.0, worst_error=3e-7)
    doc = dict(
        date="2026-12-18",
        kernels=dict(points=[point, dict(point, key="c-unit", label="C unit-normal loop",
                                         mvert_per_s=450.0, worst_error=0.99)],
                     machine=dict(cpu="test cpu")),
        render=dict(threads=2, mesa="absent", points=[
            dict(scene="sphere 24x12", label="spheremap vertex", ms=1.5, psnr_db=21.5),
            dict(scene="sphere 24x12", label="spheremap pixel", ms=1.9, psnr_db=19.2)]),
    )
    bench_pareto.draw(doc, tmp_path / "p")
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert "spheremap fast" in (tmp_path / "p.svg").read_text()


def _overlap(a, b) -> float:
    return max(0.0, min(a.x1, b.x1) - max(a.x0, b.x0)) * max(0.0, min(a.y1, b.y1) - max(a.y0, b.y0))


def _check_layout(fig):
    """No label overlaps another, a point's marker or the legend, and each lies inside its axes."""
    from matplotlib.transforms import Bbox

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        boxes = bench_pareto.label_boxes(ax)
        assert boxes
        frame = ax.get_window_extent(renderer)
        legend = ax.get_legend().get_window_extent(renderer)
        points = [p for c in ax.collections for p in c.get_offset_transform().transform(c.get_offsets())]
        for i, a in enumerate(boxes):
            assert frame.x0 - 1 <= a.x0 and a.x1 <= frame.x1 + 1 and frame.y0 - 1 <= a.y0 and a.y1 <= frame.y1 + 1
            assert _overlap(a, legend) == 0
            for b in boxes[i + 1:]:
                assert _overlap(a, b) == 0, (a, b)
            for px, py in points:
                assert _overlap(a, Bbox.from_extents(px - 3, py - 3, px + 3, py + 3)) == 0, (a, px, py)
        ticks = [t.get_window_extent(renderer) for t in ax.xaxis.get_ticklabels(which="both")
                 if t.get_visible() and t.get_text() and frame.x0 - 5 <= t.get_window_extent(renderer).x0 <= frame.x1]
        ticks.sort(key=lambda b: b.x0)
        for a, b in zip(ticks, ticks[1:]):
            assert a.x1 <= b.x0, [t.get_text() for t in ax.xaxis.get_ticklabels(which="both")]


def test_the_repositorys_picture_has_no_overlapping_labels_or_ticks(tmp_path):
    import json

    doc = json.loads((Path(__file__).resolve().parents[1] / "docs" / "images" / "pareto.json").read_text())
    fig = bench_pareto.draw(doc, tmp_path / "p")
    try:
        _check_layout(fig)
    finally:
        plt.close(fig)


def test_a_narrow_time_axis_gets_ticks_that_do_not_run_into_each_other(tmp_path):
    """The right panel over 1.5..8 ms: matplotlib's minor labels (2x10^0 3x10^0 4x10^0 ...) overlapped there."""
    point = dict(key="sm-fast", label="spheremap fast", threads=1, mvert_per_s=500.0, worst_error=3e-7)
    labels = ["vertex", "pixel", "vertex, 2x2 supersampled", "pixel, 2x2 supersampled", "Mesa llvmpipe (per vertex)"]
    render = [dict(scene=scene, label=label, ms=1.5 + k * 1.6 + 0.1 * j, psnr_db=20.0 + k * 0.3 - j)
              for j, scene in enumerate(("sphere 24x12", "torus 32x16, side")) for k, label in enumerate(labels)]
    doc = dict(date="2026-12-21", kernels=dict(points=[point, dict(point, key="c-unit", label="C unit-normal loop",
                                                                   mvert_per_s=450.0, worst_error=0.99)],
                                               machine=dict(cpu="test cpu")),
               render=dict(threads=2, mesa="absent", points=render))
    fig = bench_pareto.draw(doc, tmp_path / "p")
    try:
        _check_layout(fig)
        shown = [t.get_text() for t in fig.axes[1].xaxis.get_ticklabels() if t.get_text()]
        assert "2" in shown and "5" in shown, shown
    finally:
        plt.close(fig)
