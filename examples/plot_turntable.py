"""
A turntable
===========

A turntable is the model turning on the spot in front of a fixed camera
and a fixed environment: one ``Transform`` per frame. Only the texture
coordinates change from frame to frame; the scene keeps the mesh and the
sphere map it made once. ``save_animation`` writes the frames as a GIF
(``spheremap turntable`` does all of this from the command line).
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import spheremap

scene = spheremap.default_scene()
tilt = scene.transform
frames = []
for angle in range(0, 360, 45):
    scene.transform = tilt.then(spheremap.Transform.rotation(angle, [0.0, 1.0, 0.0]))
    frames.append(scene.render(160, supersample=1))
print("sphere maps made for", len(frames), "frames:", scene.stats["sphere_maps"])

gif = spheremap.save_animation(Path(tempfile.mkdtemp()) / "turntable.gif", frames, fps=12)
print("wrote", gif.name, gif.stat().st_size, "bytes")

fig, axes = plt.subplots(2, 4, figsize=(10, 5.2), layout="constrained")
for ax, image, angle in zip(axes.flat, frames, range(0, 360, 45)):
    ax.imshow(image)
    ax.set(title=f"{angle} degrees", xticks=[], yticks=[])
