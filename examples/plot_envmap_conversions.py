"""
Environment conversions: panorama, sphere map, cube
===================================================

An :class:`~spheremap.Environment` is a colour for every direction. It can
be made from an equirectangular panorama, a sphere map, a cube map or a
function, and turned into any of them, filtered. Here a panorama is
painted from a formula, turned into the sphere map a camera would use,
and that sphere map into the six faces of a cube map.
"""

import matplotlib.pyplot as plt
import numpy as np

import spheremap

# A panorama: longitude bands of colour, a dark ground and a bright sun
# behind the camera's right shoulder (a sphere map shows what is behind the
# camera in its middle; what is straight ahead is its rim).
directions = spheremap.equirect_directions(256)  # (128, 256, 3) unit vectors
x, y, z = np.moveaxis(directions, -1, 0)
longitude = np.arctan2(x, -z)
panorama = np.stack([0.5 + 0.4 * np.cos(3 * longitude), 0.5 + 0.4 * np.sin(2 * longitude),
                     0.6 + 0.4 * y], axis=-1)
panorama[y < 0] *= 0.35
panorama[np.einsum("...i,i->...", directions, [0.4, 0.45, 0.8]) > 0.995] = 1.0
panorama = panorama.astype(np.float32)

environment = spheremap.Environment.from_equirect(panorama)
sphere_map = environment.sphere_map(256)  # seen by a camera looking along -z
cube = spheremap.Environment.from_sphere_map(sphere_map).cube(64)  # (6, 64, 64, 3)

fig, ax = plt.subplot_mosaic([["panorama"] * 3 + ["sphere map"] * 3, list(spheremap.CUBE_FACES)],
                              figsize=(10, 5.2), layout="constrained", height_ratios=[2.2, 1])
ax["panorama"].imshow(panorama)
ax["panorama"].set(title="panorama (input)", xticks=[], yticks=[])
ax["sphere map"].imshow(np.clip(sphere_map, 0, 1))
ax["sphere map"].set(title="sphere map from the panorama", xticks=[], yticks=[])
# The cube's faces in OpenGL's order, each as GL stores it (row 0 first):
# seen from inside the cube, GL's faces are mirror images.
for face, name in zip(cube, spheremap.CUBE_FACES):
    ax[name].imshow(np.clip(face, 0, 1))
    ax[name].set(title=f"cube face {name}", xticks=[], yticks=[])
