"""A small scene model: a mesh seen by a camera in an environment, with a material.

The parts have modules of their own, :mod:`spheremap.mesh` and
:mod:`spheremap.camera` (``Mesh``, ``Camera``, ``Transform`` and their
helpers, importable from here too); this one holds the :class:`Scene` and
its caches.

Design notes
------------
**Plain objects, versioned.** Each :class:`Mesh`, :class:`Camera` and
:class:`Transform` carries a ``version`` drawn from one process-wide
counter (``_versions.py``), renewed on every change: a mesh's arrays are
read-only and change only by assignment, a camera's attributes by
assignment, and a transform never (its methods return new transforms). A :class:`Scene` keys its caches
on the versions of the objects it holds, so replacing an object and
changing one are the same event, and nothing is recomputed otherwise.

**What is cached.** Texture coordinates (per mapping and precision) are
recomputed only when the mesh, the transform or the camera changed, as the
seed's multipass renderer does: passes that change only the material, the
environment or the image size reuse them (``benches/bench_scene.py``
measures the saving). A world-fixed environment's sphere map depends on
the camera's orientation only, and is rebuilt only when that changed.

**Rendering.** :meth:`Scene.render` calls ``spheremap.render`` (the
rasterizer, through this module's ``_rasterizer``, which a test can replace
with a recording fake) with the scene's arrays and matrices and its
``mapping``: GL_SPHERE_MAP or one of the fakes of :mod:`spheremap.fakes`,
which the rasterizer computes itself, per vertex or per pixel. :meth:`Scene.render_normals` gives, for a fake,
the normals that make GL_SPHERE_MAP texgen itself produce the fake's
(s, t): a way to draw the fakes with any GL, and the tests' cross-check of
the rasterizer's own.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core
# look_at, frustum and ortho: importable from here, as before camera.py had them.
from .camera import Camera, Transform, frustum, look_at, ortho  # noqa: F401
from .envmap import Environment
from .fakes import matcap_texcoords, normal_texcoords
from .mesh import Mesh, crease_normals, vertex_normals
from .prepared import Texture
from .render import Material
from .render import render as _render
from .sky import default_environment, default_sky_environment
from .texgen import sphere_directions, sphere_texcoords
from .transforms import transform_points

__all__ = [
    "Mesh",
    "Camera",
    "Transform",
    "Material",
    "Scene",
    "vertex_normals",
    "crease_normals",
    "MAPPINGS",
]

#: Ways to turn a vertex into sphere-map coordinates: GL's, and the two fakes.
MAPPINGS = _core.MAPPINGS

#: What :meth:`Scene.render` draws with: ``spheremap.render``, or a
#: recording fake a test puts here.
_rasterizer: Callable[..., Any] = _render


def _check_mapping(mapping: object) -> str:
    if not isinstance(mapping, str) or mapping not in MAPPINGS:
        raise ValueError(f"mapping must be one of 'sphere', 'normal', 'matcap', got {mapping!r}")
    return mapping


_SCENE_PARTS = ("mesh", "camera", "transform", "envmap", "material", "envmap_size")


class Scene:
    """What one picture needs: a mesh seen by a camera in an environment.

    Parameters
    ----------
    mesh : Mesh
    camera : Camera, optional
        Default ``Camera()``: at ``(0, 0, 5)`` looking at the origin.
    transform : Transform, optional
        The model matrix; default identity.
    envmap : ndarray or Environment, optional
        A sphere map (H, W, 3|4) used as it is, attached to the eye as GL
        uses one; or an :class:`~spheremap.Environment` fixed in the world,
        whose sphere map for the camera's orientation the scene builds
        (``envmap_size`` texels a side) and rebuilds only when the camera
        turned. Default: the built-in sky, world-fixed.
    material : Material, optional
        Mixed with the reflection; default none (the reflection alone).
    envmap_size : int
        Side of the sphere map built from an Environment.

    Attributes
    ----------
    stats : dict
        How many times texture coordinates and sphere maps were computed
        (``"texcoords"``, ``"sphere_maps"``), for tests and benchmarks.

    Examples
    --------
    >>> from spheremap import Scene, Camera, sphere_mesh
    >>> scene = Scene(sphere_mesh(stacks=8, slices=16), Camera([0, 0, 4]), envmap=None)
    >>> st = scene.texcoords(); st = scene.texcoords()  # the second call is cached
    >>> st.shape, scene.stats["texcoords"]
    ((114, 2), 1)
    >>> scene.camera.eye = [0, 1, 4]  # the view changed: recomputed on the next call
    >>> _ = scene.texcoords(); scene.stats["texcoords"]
    2
    """

    def __init__(
        self,
        mesh: Mesh,
        camera: Optional[Camera] = None,
        transform: Optional[Transform] = None,
        envmap: Union[None, ArrayLike, Environment] = None,
        material: Optional[Any] = None,
        *,
        envmap_size: int = 512,
    ) -> None:
        self.mesh = mesh
        self.camera = Camera() if camera is None else camera
        self.transform = Transform() if transform is None else transform
        self.envmap = envmap
        self.material = material
        self.envmap_size = _arrays.index("envmap_size", envmap_size)
        self.stats: Dict[str, int] = {"texcoords": 0, "sphere_maps": 0}
        self._texcoord_cache: Dict[Tuple[str, str], Tuple[Tuple[int, ...], np.ndarray]] = {}
        self._sphere_map_cache: Optional[Tuple[Tuple[Any, ...], np.ndarray]] = None
        self._texture_cache: Optional[Tuple[np.ndarray, Any]] = None
        self._background_cache: Optional[Tuple[Tuple[Any, ...], np.ndarray]] = None

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "mesh" and not isinstance(value, Mesh):
            raise TypeError(f"mesh must be a spheremap.Mesh, got {type(value).__name__}")
        if name == "camera" and not isinstance(value, Camera):
            raise TypeError(f"camera must be a spheremap.Camera, got {type(value).__name__}")
        if name == "transform" and not isinstance(value, Transform):
            raise TypeError(f"transform must be a spheremap.Transform, got {type(value).__name__}")
        if name == "envmap" and value is not None and not isinstance(value, (Environment, Texture)):
            # Checked as render will check it; kept as given, so a change made
            # to the array in place shows in the next picture.
            _arrays.sphere_map("envmap", value, expected="be a sphere map (H, W, 3|4) or an Environment")
            value = np.asarray(value)
        if name == "material" and value is not None and not isinstance(value, Material):
            raise TypeError(f"material must be a spheremap Material, got {type(value).__name__}")
        object.__setattr__(self, name, value)
        if name in ("envmap", "envmap_size"):
            # The map and background caches key the environment by id(); a
            # replaced environment can be freed and its id reused by the next.
            object.__setattr__(self, "_sphere_map_cache", None)
            object.__setattr__(self, "_background_cache", None)

    def __getstate__(self) -> Dict[str, Any]:
        # What the scene is made of, each array once; the caches and the
        # counts are this process's and stay behind.
        return {name: getattr(self, name) for name in _SCENE_PARTS}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        for name in _SCENE_PARTS:
            value = state[name]
            object.__setattr__(self, name, _arrays.loaded(value, value.dtype) if isinstance(value, np.ndarray) else value)
        self.stats = {"texcoords": 0, "sphere_maps": 0}
        self._texcoord_cache = {}
        self._sphere_map_cache = None
        self._texture_cache = None
        self._background_cache = None

    def _repr_png_(self) -> bytes:
        """The notebook preview: the scene rendered at 128x128 (no supersampling), as PNG bytes."""
        from .display import PREVIEW_SIZE, png_bytes

        return png_bytes(self.render(PREVIEW_SIZE, supersample=1))

    def modelview(self) -> NDArray[np.float64]:
        """Object-to-eye matrix: the camera's view matrix times the model matrix."""
        return self.camera.view_matrix() @ self.transform.matrix

    def _key(self) -> Tuple[int, ...]:
        return (self.mesh.version, self.transform.version, self.camera.version)

    def texcoords(self, *, mapping: str = "sphere", precision: str = "exact") -> NDArray[np.floating]:
        """Sphere-map coordinates (N, 2) of the mesh's vertices, cached.

        ``mapping="sphere"`` is GL_SPHERE_MAP (:func:`spheremap.sphere_texcoords`);
        ``"normal"`` and ``"matcap"`` are the cheaper fakes of
        :mod:`spheremap.fakes`. Recomputed only when the mesh, the
        transform or the camera changed since the last call with the same
        ``mapping`` and ``precision``. The result is read-only.
        """
        mapping = _check_mapping(mapping)
        precision = _arrays.check_precision(precision)
        key = self._key()
        hit = self._texcoord_cache.get((mapping, precision))
        if hit is not None and hit[0] == key:
            return hit[1]
        mv = self.modelview()
        if mapping == "sphere":
            st = sphere_texcoords(self.mesh.vertices, self.mesh.normals, mv, precision=precision)
        else:
            fn = normal_texcoords if mapping == "normal" else matcap_texcoords
            st = fn(self.mesh.vertices, self.mesh.normals, mv)
        self.stats["texcoords"] += 1
        st = _arrays.readonly(st)
        self._texcoord_cache[(mapping, precision)] = (key, st)
        return st

    def sphere_map(self) -> np.ndarray:
        """The sphere map this scene renders with, for the current camera.

        An array envmap is returned as it is; an Environment's map is built
        for the camera's orientation, clipped to [0, 1] (what an 8-bit
        texture holds), and cached until the camera turns.
        """
        env = self.envmap
        if env is None:
            env = default_sky_environment()
        if isinstance(env, Texture):
            return env.image
        if not isinstance(env, Environment):
            return np.asarray(env)
        rotation = self.camera.view_matrix()[:3, :3]
        key = (id(env), self.envmap_size, rotation.round(12).tobytes())
        if self._sphere_map_cache is not None and self._sphere_map_cache[0] == key:
            return self._sphere_map_cache[1]
        if self.envmap is None:
            image = default_environment(self.envmap_size, eye_from_world=rotation)
        else:
            # Clipped to [0, 1], as GL clamps an HDR map uploaded to an 8-bit texture.
            image = _arrays.readonly(np.clip(env.sphere_map(self.envmap_size, eye_from_world=rotation), 0.0, 1.0))
        self.stats["sphere_maps"] += 1
        self._sphere_map_cache = (key, image)
        return image

    def texture(self) -> Any:
        """:meth:`sphere_map` as a :class:`spheremap.Texture`, made once per map and kept.

        A map the scene made (from an Environment) or a read-only array is
        kept while it stays the scene's map; a writeable array (which could
        change in place) is uploaded anew on every call.
        """
        if isinstance(self.envmap, Texture):
            return self.envmap
        image = self.sphere_map()
        hit = self._texture_cache
        if hit is not None and hit[0] is image:
            return hit[1]
        made = Texture(image)
        if not image.flags.writeable:
            self._texture_cache = (image, made)
        return made

    def background(self, size: Union[int, Sequence[int]] = 512) -> NDArray[np.uint8]:
        """The world behind the model as the camera sees it, (H, W, 3) uint8.

        From the world-fixed Environment (the built-in sky when ``envmap``
        is None) at full resolution, or from an eye-fixed sphere-map array
        along each eye ray (see :meth:`Environment.view`).
        """
        width, height = _arrays.image_size(size)
        env = self.envmap
        if env is None:
            env = default_sky_environment()
        # Kept while the camera, the size and the environment stay (a
        # turntable's frames share one); an array envmap could change in
        # place, so only a world-fixed Environment or a Texture is kept.
        key = (id(env), self.camera.version, width, height)
        hit = self._background_cache
        if hit is not None and hit[0] == key:
            return hit[1]
        projection = self.camera.projection_matrix(width / height)
        if isinstance(env, Environment):
            picture = env.view(projection, (width, height), eye_from_world=self.camera.view_matrix())
        else:
            image = env.image if isinstance(env, Texture) else np.asarray(env)
            picture = Environment.from_sphere_map(image).view(projection, (width, height))
        if isinstance(env, (Environment, Texture)):
            picture = _arrays.readonly(picture)
            self._background_cache = (key, picture)
        return picture

    def in_view(self, size: Union[int, Sequence[int]] = 512) -> bool:
        """False when no triangle of the mesh can reach the picture.

        A triangle whose three vertices lie beyond one plane of the view
        volume (in clip space) cannot be drawn; when that holds for every
        triangle the picture shows the background only. A True answer is
        not a promise that something is drawn (a triangle can pass a
        corner of the volume without entering it), a False one is exact.
        """
        width, height = _arrays.image_size(size)
        mvp = self.camera.projection_matrix(width / height) @ self.modelview()
        v = self.mesh.vertices.astype(np.float64)
        clip = v @ mvp[:3, :3].T + mvp[:3, 3], v @ mvp[3, :3] + mvp[3, 3]
        xyz, w = clip
        t = self.mesh.triangles
        if t.shape[0] == 0:
            return False
        outside = np.zeros(t.shape[0], dtype=bool)
        for axis in range(3):
            for sign in (1.0, -1.0):
                beyond = sign * xyz[:, axis] > w  # x > w, -x > w, ...
                outside |= beyond[t].all(axis=1)
        return not bool(outside.all())

    def render_normals(self, mapping: str = "sphere") -> NDArray[np.float32]:
        """Object-space normals that make GL_SPHERE_MAP texgen produce ``mapping``'s coordinates.

        For ``"sphere"`` the mesh's own normals. For a fake mapping, the
        normal of the mirror that reflects each vertex's eye ray ``u`` into
        the direction ``d`` the fake looks up, ``d - u``, taken back through
        the modelview (whose normal matrix undoes ``M^T``): with these,
        ``sphere_texcoords(vertices, normals, modelview)`` equals the fake's
        (s, t) to float32 rounding (module notes).
        """
        mapping = _check_mapping(mapping)
        if mapping == "sphere":
            return self.mesh.normals
        mv = self.modelview()
        st = self.texcoords(mapping=mapping).astype(np.float64)
        d = sphere_directions(st)
        p = transform_points(mv, self.mesh.vertices.astype(np.float64))
        u = _arrays.unit_rows(p, [0.0, 0.0, -1.0])
        mirror = d - u
        return (mirror @ mv[:3, :3]).astype(np.float32)

    def render(
        self,
        size: Union[int, Sequence[int]] = 512,
        *,
        mode: str = "vertex",
        mapping: str = "sphere",
        filter: str = "bilinear",
        background: Union[str, Sequence[float], np.ndarray] = "environment",
        supersample: int = 2,
        refine: Union[None, str, int] = None,
        **options: Any,
    ) -> NDArray[np.uint8]:
        """Render the scene with ``spheremap.render``: an (H, W, 3) uint8 image.

        Parameters
        ----------
        size : int or (width, height)
            Image size; the projection's aspect ratio follows it.
        mode : {"vertex", "pixel"}
            Passed to ``spheremap.render``: texture coordinates per vertex
            (GL) or reflections per pixel.
        mapping : {"sphere", "normal", "matcap"}
            GL_SPHERE_MAP, or one of the fakes of :mod:`spheremap.fakes`,
            passed to ``spheremap.render``.
        refine : None, "auto" or int
            Draw the mesh's curved refinement (``spheremap.render``'s
            ``refine``): ``"auto"`` cuts each edge to a few pixels for this
            camera and size, an int to that many pieces.
        background : "environment" or (r, g, b) in 0..255
            ``"environment"`` (the default, as ``spheremap render``) draws
            the world behind the model: a world-fixed Environment (the
            built-in sky by default) seen through each pixel, sharp; a
            sphere-map array read along each eye ray (blurred ahead of the
            camera, where the map's rim is). A colour is passed on.
        filter, supersample, **options
            Passed to ``spheremap.render`` as they are. The defaults are
            the command line's (2x2 supersampling).
        """
        mapping = _check_mapping(mapping)
        width, height = _arrays.image_size(size)
        render = _rasterizer
        projection = self.camera.projection_matrix(width / height)
        if isinstance(background, str) and background == "environment":
            background = self.background((width, height))
        if self.material is not None:
            options.setdefault("material", self.material)
        if mapping != "sphere":
            options["mapping"] = mapping
        if refine is not None:
            options["refine"] = refine
        if render is _render:
            # The mesh and the map as prepared once and kept (a stand-in for
            # render, in tests, is handed the arrays).
            drawn: Tuple[Any, ...] = (self.mesh.prepared(), self.texture())
        else:
            drawn = (self.mesh.vertices, self.mesh.normals, self.mesh.triangles, self.sphere_map())
        return render(  # type: ignore[no-any-return]
            *drawn,
            modelview=self.modelview(),
            projection=projection,
            size=(width, height),
            mode=mode,
            filter=filter,
            background=background,
            supersample=supersample,
            **options,
        )
