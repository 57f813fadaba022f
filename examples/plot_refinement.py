"""
Curved refinement of a coarse mesh
==================================

A coarse mesh shows its facets in a reflection: the texture coordinates
are right at the vertices and interpolated linearly between them.
``refine`` replaces each triangle by a curved PN-triangle patch cut into
small triangles; ``render(refine="auto")`` cuts each edge to a few pixels
for the view at hand.
"""

import matplotlib.pyplot as plt

import spheremap

coarse = spheremap.sphere_mesh(stacks=6, slices=12)
scene = spheremap.Scene(coarse, spheremap.Camera.look_at([0.0, 1.0, 3.5]))

# refine can also be called on its own: 4 pieces an edge, 16 a triangle.
v, n, t = spheremap.refine(coarse.vertices, coarse.normals, coarse.triangles, level=4)
print(f"{len(coarse.triangles)} triangles refined to {len(t)}")

pictures = [(f"coarse: {len(coarse.triangles)} triangles", scene.render(256)),
            ("refine=4", scene.render(256, refine=4)),
            ('refine="auto"', scene.render(256, refine="auto"))]
fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), layout="constrained")
for ax, (title, image) in zip(axes, pictures):
    ax.imshow(image)
    ax.set(title=title, xticks=[], yticks=[])
