"""spheremap: GL_SPHERE_MAP texture coordinates on the CPU, for numpy arrays.

Thin topic modules over the compiled core ``spheremap._core``:

* :mod:`spheremap.texgen`: ``sphere_texcoords``, ``sphere_texcoords_object``,
  ``sphere_directions``
* :mod:`spheremap.vectors`: ``rsqrt``, ``normalize``, ``reflect``
* :mod:`spheremap.transforms`: ``normal_matrix``, ``transform_points``,
  ``transform_normals``
* :mod:`spheremap.render`: ``render``, ``Material``
* :mod:`spheremap.threads`: ``set_num_threads``, ``get_num_threads``, ``isa``

:mod:`spheremap.reference` holds pure-numpy versions of the same functions,
the oracle the tests hold the kernels to.
"""

from .render import Material, render
from .texgen import sphere_directions, sphere_texcoords, sphere_texcoords_object
from .threads import get_num_threads, isa, set_num_threads, supported_isas
from .transforms import normal_matrix, transform_normals, transform_points
from .vectors import normalize, reflect, rsqrt

__version__ = "0.1.0"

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
]
