#!/usr/bin/env python3
"""Regenerates the images of docs/refinement.md (into docs/images/).

    python docs/make_refine_images.py

For three of the analytic scenes of ``tests/analytic_scenes.py`` (a 24x12
sphere, a 32x16 torus from the side and from above, 512x512), one strip:
the analytic surface, GL's per-vertex picture of the coarse mesh, pixel
mode, and ``refine="auto"`` per vertex; then the error of the GL picture
and of the refined one against the truth, amplified four times. Prints the
PSNR of each.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "docs"))

import analytic_scenes as an  # noqa: E402
from make_images import write_png  # noqa: E402

OUT = ROOT / "docs" / "images"
CASES = {"sphere 24x12": "refine_sphere", "torus 32x16, side": "refine_torus_side",
         "torus 32x16, above": "refine_torus_above"}


def half(img: np.ndarray) -> np.ndarray:
    """2x2 box-filtered, so the strips stay a readable width."""
    h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
    return np.round(img[:h, :w].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))).astype(np.uint8)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name, stem in CASES.items():
        truth, _ = an.truth(name)
        gl = an.render(name, "vertex")
        pixel = an.render(name, "pixel")
        auto = an.render(name, "vertex", refine="auto")

        def error(img):
            diff = np.abs(img.astype(np.int16) - truth.astype(np.int16)).max(-1)
            return np.stack([np.clip(4 * diff, 0, 255).astype(np.uint8)] * 3, -1)

        gap = np.full((truth.shape[0], 8, 3), 255, np.uint8)
        top = np.concatenate([truth, gap, gl, gap, pixel, gap, auto], 1)
        write_png(OUT / f"{stem}.png", half(top))
        write_png(OUT / f"{stem}_error.png", half(np.concatenate([error(gl), gap, error(auto)], 1)))
        print(f"{name}: GL {an.psnr(gl, name):.1f} dB, pixel {an.psnr(pixel, name):.1f} dB, "
              f"auto {an.psnr(auto, name):.1f} dB")


if __name__ == "__main__":
    main()
