"""spheremap: GL_SPHERE_MAP texture coordinates on the CPU, for numpy arrays.

Thin topic modules over the compiled core ``spheremap._core``:

* :mod:`spheremap.texgen`: ``sphere_texcoords``, ``sphere_texcoords_object``,
  ``sphere_directions``
* :mod:`spheremap.vectors`: ``rsqrt``, ``normalize``, ``reflect``
* :mod:`spheremap.transforms`: ``normal_matrix``, ``transform_points``,
  ``transform_normals``
* :mod:`spheremap.render`: ``render``, ``Material``
* :mod:`spheremap.prepared`: ``Texture``, ``PreparedMesh`` (a map and a mesh made once for many renders)
* :mod:`spheremap.precision`: ``choose_precision``, the precision mode a
  map needs
* :mod:`spheremap.refinement`: ``refine`` (curved refinement of coarse meshes)
* :mod:`spheremap.threads`: ``set_num_threads``, ``get_num_threads``, ``isa``
* :mod:`spheremap.envmap`: ``Environment``, ``sphere_map_from_equirect``,
  ``sphere_map_from_cube``, ``sphere_map_from_function``,
  ``equirect_from_sphere_map``, ``equirect_directions``, ``cube_directions``
* :mod:`spheremap.fakes`: ``normal_texcoords``, ``matcap_texcoords``,
  ``mapping_error``
* :mod:`spheremap.mesh`: ``Mesh``; :mod:`spheremap.camera`: ``Camera``,
  ``Transform``; :mod:`spheremap.scene`: ``Scene`` (and the other three)
* :mod:`spheremap.sky`: ``default_sky``, ``default_environment``
* :mod:`spheremap.builtin`: ``sphere_mesh``, ``torus_mesh``, ``knot_mesh``,
  ``default_scene`` (and the sky)
* :mod:`spheremap.color`: ``tonemap`` (exposure and tone curves to 8-bit sRGB),
  ``linear_to_srgb``, ``srgb_to_linear``
* :mod:`spheremap.images`: ``load_image``, ``save_image``, ``save_animation``
* :mod:`spheremap.display`: ``show`` (a picture in a notebook), ``Picture``

The command line, ``spheremap render | envmap | turntable | bench``, is
:mod:`spheremap.cli`.

:mod:`spheremap.reference` holds pure-numpy versions of the same functions,
the oracle the tests hold the kernels to.
"""

from .precision import PrecisionChoice, choose_precision
from .prepared import PreparedMesh, Texture
from .render import Material, render
from .refinement import refine
from .texgen import sphere_directions, sphere_texcoords, sphere_texcoords_object
from .threads import get_num_threads, isa, set_num_threads, supported_isas
from .transforms import normal_matrix, transform_normals, transform_points
from .vectors import normalize, reflect, rsqrt
from .envmap import (
    CUBE_FACES,
    Environment,
    cube_directions,
    equirect_directions,
    equirect_from_sphere_map,
    sphere_map_from_cube,
    sphere_map_from_equirect,
    sphere_map_from_function,
)
from .fakes import mapping_error, matcap_texcoords, normal_texcoords
from .mesh import Mesh
from .camera import Camera, Transform
from .scene import Scene
from .sky import SUN_DIRECTION, default_environment, default_sky
from .builtin import default_scene, knot_mesh, sphere_mesh, torus_mesh
from .images import load_image, save_animation, save_image
from .color import linear_to_srgb, srgb_to_linear, tonemap
from .display import Picture, show

# The version is defined once, in Cargo.toml: maturin writes it into the
# package's metadata (pyproject.toml lists it as dynamic), read here.
try:
    from importlib.metadata import PackageNotFoundError as _NotFound, version as _version

    __version__ = _version("spheremap")
except _NotFound:  # pragma: no cover - the extension imported without its metadata
    __version__ = "unknown"
del _NotFound, _version

from .threads import _check_environment

_check_environment()
del _check_environment

__all__ = [
    "sphere_texcoords",
    "sphere_texcoords_object",
    "sphere_directions",
    "rsqrt",
    "normalize",
    "reflect",
    "normal_matrix",
    "transform_points",
    "transform_normals",
    "set_num_threads",
    "get_num_threads",
    "isa",
    "supported_isas",
    "render",
    "Material",
    "Texture",
    "PreparedMesh",
    "choose_precision",
    "PrecisionChoice",
    "refine",
    "Environment",
    "CUBE_FACES",
    "sphere_map_from_equirect",
    "sphere_map_from_cube",
    "sphere_map_from_function",
    "equirect_from_sphere_map",
    "equirect_directions",
    "cube_directions",
    "normal_texcoords",
    "matcap_texcoords",
    "mapping_error",
    "Mesh",
    "Camera",
    "Transform",
    "Scene",
    "default_sky",
    "default_environment",
    "SUN_DIRECTION",
    "sphere_mesh",
    "torus_mesh",
    "knot_mesh",
    "default_scene",
    "load_image",
    "save_image",
    "save_animation",
    "tonemap",
    "linear_to_srgb",
    "srgb_to_linear",
    "show",
    "Picture",
]
