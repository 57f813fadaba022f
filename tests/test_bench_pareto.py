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
    assert offsets["spheremap fast"] == 3, offsets  # nothing near it: the first offset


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
