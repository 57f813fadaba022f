"""
The fakes: matcap and normal-only against the true mapping
==========================================================

Two cheaper lookups often stand in for sphere mapping: the normal-only
lookup ``(s, t) = 1/2 + n_xy / 2``, and the view-corrected matcap of
sculpting tools. Both are exact only for an orthographic view. Here the
built-in scene is drawn with each, next to GL_SPHERE_MAP, and
``mapping_error`` says how far each one looks from the true reflection.
"""

import matplotlib.pyplot as plt

import spheremap

scene = spheremap.default_scene()
p, n, mv = scene.mesh.vertices, scene.mesh.normals, scene.modelview()

fakes = {"normal": spheremap.normal_texcoords(p, n, mv), "matcap": spheremap.matcap_texcoords(p, n, mv)}
for name, st in fakes.items():
    error = spheremap.mapping_error(st, p, n, mv)
    print(f"{name:>6}: largest angle {error['max_angle']:.1f} deg, mean {error['mean_angle']:.1f} deg "
          f"over {error['count']} front-facing vertices")

fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), layout="constrained")
for ax, mapping in zip(axes, ["sphere", "normal", "matcap"]):
    ax.imshow(scene.render(224, mapping=mapping))
    ax.set(title="GL_SPHERE_MAP" if mapping == "sphere" else f"{mapping} (fake)", xticks=[], yticks=[])
