"""``python -m spheremap``: sphere-map a built-in mesh and report speed and accuracy.

Builds a finely tessellated sphere in front of the eye (most of its
vertices are seen at grazing angles near its silhouette, the hard case),
computes its GL_SPHERE_MAP coordinates in each precision mode, and prints
the throughput and the largest error against the float64 reference, with
the instruction set and thread count in use.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import spheremap
from spheremap import reference


def uv_sphere(rings: int, segments: int, centre=(0.0, 0.0, -3.0)) -> tuple:
    """Positions and unit normals of a UV sphere of radius 1 (float32)."""
    theta = np.linspace(0.0, np.pi, rings)[:, None]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)[None, :]
    normals = np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta) * np.ones_like(phi)], axis=-1
    ).reshape(-1, 3)
    positions = normals + np.asarray(centre)
    return positions.astype(np.float32), normals.astype(np.float32)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m spheremap", description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=1_000_000, help="approximate vertex count (default 1e6)")
    parser.add_argument("--threads", type=int, default=0, help="threads to use (default: all cores)")
    args = parser.parse_args(argv)
    if args.vertices < 1 or args.vertices > 100_000_000:
        parser.error("--vertices must be between 1 and 1e8")
    if args.threads < 0:
        parser.error("--threads must be non-negative")
    spheremap.set_num_threads(args.threads)

    side = max(2, int(np.sqrt(args.vertices / 2)))
    positions, normals = uv_sphere(side, 2 * side)
    want = reference.sphere_texcoords(positions, normals)
    out = np.empty((len(positions), 2), dtype=np.float32)
    print(f"spheremap {spheremap.__version__}: {len(positions):,} vertices of a sphere, "
          f"instruction set {spheremap.isa()}, {spheremap.get_num_threads()} thread(s)")
    print(f"{'precision':>10} {'Mvert/s':>9} {'max |error| in (s, t)':>22}")
    for precision in ("exact", "fast", "approx"):
        spheremap.sphere_texcoords(positions, normals, precision=precision, out=out)
        best = np.inf
        for _ in range(5):
            start = time.perf_counter()
            spheremap.sphere_texcoords(positions, normals, precision=precision, out=out)
            best = min(best, time.perf_counter() - start)
        error = float(np.abs(out - want).max())
        print(f"{precision:>10} {len(positions) / best / 1e6:9.0f} {error:22.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
