"""
A mesh file through trimesh
===========================

``Mesh.load`` reads OBJ, PLY, STL, glTF and OFF files with trimesh (the
``scene`` extra). Here trimesh makes a shape and writes it to a temporary
STL file, which has no normals: spheremap smooths them across edges
gentler than ``crease_angle`` and keeps the sharper ones, as a modelling
tool's auto smooth does.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import trimesh

import spheremap

folder = Path(tempfile.mkdtemp())
shape = trimesh.creation.capsule(height=1.0, radius=0.5, count=[24, 24])
shape = trimesh.util.concatenate([shape, trimesh.creation.box([1.6, 0.25, 0.25])])
path = folder / "capsule.stl"
shape.export(path)

mesh = spheremap.Mesh.load(path)  # the triangles as the file has them
print(f"{path.name}: {len(mesh.vertices)} vertices, {len(mesh.triangles)} triangles")

camera = spheremap.Camera.look_at([2.0, 1.5, 3.0])
scene = spheremap.Scene(mesh, camera, spheremap.Transform.fit(mesh))

sharp = spheremap.Scene(spheremap.Mesh.load(path, crease_angle=5.0), camera, scene.transform)
fig, axes = plt.subplots(1, 2, figsize=(8, 4), layout="constrained")
for ax, s, title in zip(axes, [scene, sharp], ["crease_angle=45 (default)", "crease_angle=5"]):
    ax.imshow(s.render(256))
    ax.set(title=title, xticks=[], yticks=[])
