"""
Render modes side by side
=========================

``render`` draws a sphere-mapped mesh as fixed-function OpenGL does:
texture coordinates per vertex, interpolated across each triangle
(``mode="vertex"``). ``mode="pixel"`` reflects the eye ray at every pixel
instead, which is what a per-pixel shader would do. On a coarse mesh the
difference is plain; the third picture shows where they differ.
"""

import matplotlib.pyplot as plt
import numpy as np

import spheremap

scene = spheremap.default_scene()
scene.mesh = spheremap.knot_mesh(segments=96, sides=12)  # coarser than the default

vertex = scene.render(256, mode="vertex")
pixel = scene.render(256, mode="pixel")
difference = np.abs(vertex.astype(np.int16) - pixel.astype(np.int16)).max(axis=2)

fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), layout="constrained")
for ax, image, title in zip(axes, [vertex, pixel, difference], ["per vertex (GL)", "per pixel", "difference"]):
    ax.imshow(image, cmap="magma" if image.ndim == 2 else None)
    ax.set(title=title, xticks=[], yticks=[])
print("pixels that differ by more than 8 levels:", int((difference > 8).sum()))
