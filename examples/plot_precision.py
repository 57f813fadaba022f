"""
The precision ladder and ``choose_precision``
=============================================

``sphere_texcoords`` has three precision modes: ``"exact"`` (IEEE square
root and division), ``"fast"`` (the hardware reciprocal-square-root
estimate and one Newton step) and ``"approx"`` (the estimate alone). Each
has a proven worst-case error; ``choose_precision`` picks the cheapest
whose error is invisible in a map of a given size.
"""

import matplotlib.pyplot as plt
import numpy as np

import spheremap
import spheremap.reference
from spheremap.precision import texcoord_bound

# The built-in knot's vertices, and GL_SPHERE_MAP computed in float64 by
# the numpy reference as the truth.
scene = spheremap.default_scene()
p, n, mv = scene.mesh.vertices, scene.mesh.normals, scene.modelview()
truth = spheremap.reference.sphere_texcoords(p.astype(np.float64), n.astype(np.float64), mv)

modes = ["approx", "fast", "exact"]
errors = [np.abs(spheremap.sphere_texcoords(p, n, mv, precision=m) - truth).max() for m in modes]
bounds = [texcoord_bound(m) for m in modes]
for m, e, b in zip(modes, errors, bounds):
    print(f"{m:>6}: largest error on the knot {e:.2e}, bound {b:.1e}")

# Which mode each map size gets: an error e is e * size texels, and the
# default allows 1/256 of a texel.
for size in (8, 32, 512, 1024, 4096):
    print(f"{size:>5}-texel map:", spheremap.choose_precision(size))

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
x = np.arange(len(modes))
ax.bar(x - 0.2, errors, 0.4, label="largest error on the knot")
ax.bar(x + 0.2, bounds, 0.4, label="proven bound")
ax.set(xticks=x, xticklabels=modes, yscale="log", ylabel="error in s or t")
ax.set_title(f"precision modes on {spheremap.isa()}")
ax.legend()
