"""The kernel benchmark's table (benches/bench_texcoords.py): a disturbed run says so in its own row.

Under load the stream loop (the memory roofline) can be descheduled and
come out slow; a spheremap row then printed 18120% of the roofline
(issue #27). Nothing outruns the roofline, so such a share is no figure.
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
import bench_texcoords as bt  # noqa: E402


def _row(key, label, mvert, load, computes=True):
    contender = bt.Contender(key=key, label=label, prepare=None, computes=computes)
    return bt.Row(n=10**6, threads=1, contender=contender, timing="py call", mvert=mvert, err=None,
                  group_threads=1, other_load=load)


def _cells(rows):
    header, body = bt.table_rows(rows)
    return [dict(zip(header, line)) for line in body]


def test_a_share_of_the_roofline_above_it_is_not_printed():
    rows = [_row("stream", "C stream (roofline)", [1.1, 1.0, 1.2], 0.9, computes=False),
            _row("c", "C textbook loop", [150.0, 140.0, 160.0], 0.9),
            _row("sm-exact", "spheremap exact", [201.0, 180.0, 220.0], 0.9)]
    cells = _cells(rows)
    exact = next(c for c in cells if c["contender"] == "spheremap exact")
    assert exact["% roofline"] == "n/a: roofline run disturbed", exact
    assert exact["other load"] == "0.90 NOT CLEAN", exact
    assert not any(c["% roofline"].rstrip("%").isdigit() and int(c["% roofline"].rstrip("%")) > 110 for c in cells)


def test_a_clean_run_prints_its_share_and_a_loaded_plausible_one_is_marked():
    clean = [_row("stream", "C stream (roofline)", [300.0], 0.05, computes=False),
             _row("sm-exact", "spheremap exact", [240.0], 0.05)]
    exact = next(c for c in _cells(clean) if c["contender"] == "spheremap exact")
    assert exact["% roofline"] == "80%" and exact["other load"] == "0.05"
    loaded = [_row("stream", "C stream (roofline)", [300.0], 0.6, computes=False),
              _row("sm-exact", "spheremap exact", [240.0], 0.6)]
    exact = next(c for c in _cells(loaded) if c["contender"] == "spheremap exact")
    assert exact["% roofline"] == "80% (not clean)" and exact["other load"].endswith("NOT CLEAN")
