"""
A batch of frames on a dask cluster
===================================

``spheremap.dask.render_frames`` renders one frame per camera as one task
each on a ``distributed`` cluster, writing every file whole (a frame is
complete or absent, whichever worker died when). Here a small
``LocalCluster`` of two single-threaded workers renders an orbit of eight
frames, and ``spheremap.dask.sphere_texcoords`` computes texture
coordinates lazily, chunk by chunk, on the same cluster. The cluster is
closed at the end.
"""

import tempfile

import dask.array as da
import matplotlib.pyplot as plt
import numpy as np
from dask.distributed import Client, LocalCluster

import spheremap
import spheremap.dask

# Workers as threads of this process keep the example quick to start and
# runnable as a plain script; on a real cluster, pass its scheduler address
# or Client instead (render_frames(client=...)), or client=None to have
# render_frames start (and close) a LocalCluster of worker processes.
cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
client = Client(cluster)

scene = spheremap.default_scene()
scene.envmap_size = 256  # each orbit frame's sky map: small frames need no 512² map
cameras = [scene.camera.orbited(angle) for angle in range(0, 360, 45)]
paths = spheremap.dask.render_frames(scene, cameras, tempfile.mkdtemp(), client=client, size=128, supersample=1)
print([p.name for p in paths[:3]], "...")

# Lazy texture coordinates: a million random vertices, made by the workers
# in chunks of 250 000 (nothing is computed until .compute()).
rng = da.random.default_rng(0)
positions = rng.normal(size=(1_000_000, 3), chunks=(250_000, 3)).astype(np.float32) + np.float32([0, 0, -4])
normals = rng.normal(size=(1_000_000, 3), chunks=(250_000, 3)).astype(np.float32)
st = spheremap.dask.sphere_texcoords(positions, normals)
print(st)  # nothing computed yet
counts = da.histogram(st[:, 0], bins=16, range=(0, 1))[0].compute()

client.close()
cluster.close()

fig, axes = plt.subplots(2, 4, figsize=(10, 5.2), layout="constrained")
for ax, path in zip(axes.flat, paths):
    ax.imshow(spheremap.load_image(path))
    ax.set(title=path.stem, xticks=[], yticks=[])
print("s histogram:", counts)
