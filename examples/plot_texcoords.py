"""
Texture coordinates for a mesh
==============================

``sphere_texcoords`` gives each vertex the (s, t) that OpenGL's
``GL_SPHERE_MAP`` would: where in the sphere map its reflection looks.
Here they are computed for a sphere seen by a camera and drawn on top of
the sphere map they index.
"""

import matplotlib.pyplot as plt
import numpy as np

import spheremap

# A coarse sphere, a camera five units away, and the built-in sky.
mesh = spheremap.sphere_mesh(stacks=16, slices=32)
camera = spheremap.Camera.look_at([0.0, 1.0, 4.0])
scene = spheremap.Scene(mesh, camera)

# The object-to-eye matrix is the camera's view times the model transform;
# positions and normals are in object space, as glTexGen takes them.
modelview = scene.modelview()
st = spheremap.sphere_texcoords(mesh.vertices, mesh.normals, modelview)
print(st.shape, st.dtype, st.min(axis=0), st.max(axis=0))

# Only the vertices that face the eye are seen; their coordinates fill the
# disk of the map, the rim being the direction straight behind the sphere.
eye_normals = spheremap.transform_normals(modelview, mesh.normals)
eye_points = spheremap.transform_points(modelview, mesh.vertices)
front = np.einsum("ij,ij->i", eye_normals, eye_points) < 0

sphere_map = scene.sphere_map()  # the sky as seen from this camera
fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4.5), layout="constrained")
left.imshow(sphere_map, extent=(0, 1, 0, 1))
left.scatter(st[front, 0], st[front, 1], s=4, c="k")
left.set(title="(s, t) of the front-facing vertices", xlabel="s", ylabel="t")
right.imshow(scene.render(256))
right.set(title="the sphere, rendered", xticks=[], yticks=[])
