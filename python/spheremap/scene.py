"""A small scene model: mesh, camera, model transform, environment, material.

Design notes
------------
**Plain objects, versioned.** Each :class:`Mesh`, :class:`Camera` and
:class:`Transform` carries a ``version`` drawn from one process-wide
counter, renewed on every change: a mesh's arrays are read-only and change
only by assignment, a camera's attributes by assignment, and a transform
never (its methods return new transforms). A :class:`Scene` keys its caches
on the versions of the objects it holds, so replacing an object and
changing one are the same event, and nothing is recomputed otherwise.

**What is cached.** Texture coordinates (per mapping and precision) are
recomputed only when the mesh, the transform or the camera changed, as the
seed's multipass renderer does: passes that change only the material, the
environment or the image size reuse them (``benches/bench_scene.py``
measures the saving). A world-fixed environment's sphere map depends on
the camera's orientation only, and is rebuilt only when that changed.

**Rendering.** :meth:`Scene.render` calls ``spheremap.render`` (the
rasterizer, looked up when called so tests can substitute a fake) with the
scene's arrays and matrices and its ``mapping``: GL_SPHERE_MAP or one of
the fakes of :mod:`spheremap.fakes`, which the rasterizer computes itself,
per vertex or per pixel. :meth:`Scene.render_normals` gives, for a fake,
the normals that make GL_SPHERE_MAP texgen itself produce the fake's
(s, t): a way to draw the fakes with any GL, and the tests' cross-check of
the rasterizer's own.
"""

from __future__ import annotations

import importlib
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays
from .envmap import Environment
from .texgen import sphere_directions, sphere_texcoords
from .transforms import normal_matrix, transform_normals, transform_points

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
MAPPINGS = ("sphere", "normal", "matcap")

_versions = itertools.count(1)


def _render_function() -> Any:
    """``spheremap.render``, looked up when called so a test can substitute a recording fake."""
    import spheremap

    return spheremap.render


def _loaded(a: Any, dtype: Any) -> np.ndarray:
    """An unpickled array as the kernels read it: C-contiguous and aligned.

    An array that came over a network (dask's, say) can lie at any byte
    offset of its message; it is copied then, and only then.
    """
    return np.require(a, dtype=dtype, requirements=["C", "A"])


def _texture_class() -> Any:
    from .prepared import Texture

    return Texture


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ---------------------------------------------------------------------------
# Mesh


def vertex_normals(vertices: ArrayLike, triangles: ArrayLike) -> NDArray[np.float32]:
    """Area-weighted unit vertex normals of a triangle mesh.

    Each vertex gets the sum of the (counter-clockwise) cross products of
    the triangles that use it, whose lengths are twice their areas, then
    normalised. A vertex no triangle of non-zero area uses gets a zero
    normal, which GL_SPHERE_MAP treats as reflecting nothing.

    Examples
    --------
    >>> from spheremap.scene import vertex_normals
    >>> vertex_normals([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2]])
    array([[0., 0., 1.],
           [0., 0., 1.],
           [0., 0., 1.],
           [0., 0., 0.]], dtype=float32)
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    face = np.cross(b - a, c - a)
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, t[:, k], face)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0).astype(np.float32)


def crease_normals(
    vertices: ArrayLike, triangles: ArrayLike, crease_angle: float = 45.0
) -> Tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.int64]]:
    """Split a mesh's vertices at sharp edges and give each part a smooth normal, as auto smooth does.

    Around every vertex the triangles that use it are gathered into fans:
    two triangles sharing an edge at that vertex fall in one fan when the
    angle between their normals is at most ``crease_angle`` degrees. Each
    fan gets its own copy of the vertex, with the normal of the fan's
    triangles weighted by their angles at the vertex (as Blender and
    trimesh weight them: a face counts the same however it is
    triangulated), so edges sharper than the angle stay hard (a box keeps
    flat faces) while the rest is smooth. A crease that ends inside a
    smooth region is smoothed out where the fan closes around it, as in
    Blender. ``crease_angle=180`` smooths everything, 0 makes every
    triangle flat unless it is coplanar with its neighbour.

    Parameters
    ----------
    vertices : array_like, shape (N, 3)
    triangles : array_like of int, shape (M, 3)
        Vertices used by several triangles are shared (merge duplicates
        first: a triangle soup has no edges to smooth across).
    crease_angle : float, degrees in [0, 180]

    Returns
    -------
    vertices, normals : ndarray of float32, shape (K, 3)
        K >= the number of vertices used.
    triangles : ndarray of int64, shape (M, 3)
        The same triangles in the same order, on the split vertices.

    Examples
    --------
    >>> from spheremap.scene import crease_normals
    >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]  # two faces of a tetrahedron's corner
    >>> t = [[0, 1, 2], [0, 3, 1]]  # at 90 degrees, sharing the edge 0-1
    >>> len(crease_normals(v, t, 45)[0]), len(crease_normals(v, t, 100)[0])
    (6, 4)
    """
    v = _vertices("vertices", vertices).astype(np.float64)
    t = _triangles(triangles, v.shape[0])
    try:
        angle = float(crease_angle)
    except (TypeError, ValueError):
        raise TypeError(f"crease_angle must be a number of degrees, got {type(crease_angle).__name__}") from None
    if not 0.0 <= angle <= 180.0:
        raise ValueError(f"crease_angle must be in 0..180 degrees, got {crease_angle!r}")
    m = t.shape[0]
    if m == 0:
        return v.astype(np.float32), np.zeros_like(v, dtype=np.float32), t
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # length: twice the area
    length = np.linalg.norm(face, axis=1)
    unit = face / np.where(length > 0, length, 1.0)[:, None]
    # Corners: 3 f + k is vertex t[f, k] of triangle f. Half-edge k of f runs t[f, k] -> t[f, k + 1].
    start = t.reshape(-1)
    end = t[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(start, end) * (v.shape[0] + 1) + np.maximum(start, end)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    first = order[:-1][same]  # each half-edge paired with the next one on the same edge
    second = order[1:][same]
    fa, fb = first // 3, second // 3
    cos_limit = math.cos(math.radians(angle))
    smooth = np.einsum("ij,ij->i", unit[fa], unit[fb]) >= cos_limit - 1e-12
    if angle >= 180.0:
        smooth[:] = True
    fa, fb, first, second = fa[smooth], fb[smooth], first[smooth], second[smooth]
    # The corners at the edge's two ends, in either face: join them.
    links = []
    ka, kb = first % 3, second % 3
    # the half-edge's start corner is (f, k), its end corner (f, k + 1)
    a_start, a_end = 3 * fa + ka, 3 * fa + (ka + 1) % 3
    b_start, b_end = 3 * fb + kb, 3 * fb + (kb + 1) % 3
    a_start_vertex = start[first]
    b_start_vertex = start[second]
    # Opposite windings meet start-to-end; equal windings (a flipped face) start-to-start.
    flipped = a_start_vertex == b_start_vertex
    links.append(np.stack([a_start, np.where(flipped, b_start, b_end)], axis=1))
    links.append(np.stack([a_end, np.where(flipped, b_end, b_start)], axis=1))
    pairs = np.concatenate(links) if links else np.zeros((0, 2), np.int64)
    label = np.arange(3 * m)
    while pairs.size:  # min-label propagation with pointer jumping: a few rounds for a fan
        low = np.minimum(label[pairs[:, 0]], label[pairs[:, 1]])
        new = label.copy()
        np.minimum.at(new, pairs[:, 0], low)
        np.minimum.at(new, pairs[:, 1], low)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    groups, corner_vertex = np.unique(label, return_inverse=True)
    corner_vertex = corner_vertex.reshape(-1)
    out_v = np.empty((groups.size, 3))
    out_v[corner_vertex] = v[start]
    # Each corner adds its triangle's unit normal times the corner's angle (Blender's and
    # trimesh's weighting): unlike area weights, independent of how a face is triangulated.
    corners = v[t]
    weight = np.empty((m, 3))
    for k in range(3):
        e1 = corners[:, (k + 1) % 3] - corners[:, k]
        e2 = corners[:, (k + 2) % 3] - corners[:, k]
        cos = np.einsum("ij,ij->i", e1, e2) / np.maximum(np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
        weight[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
    out_n = np.zeros((groups.size, 3))
    np.add.at(out_n, corner_vertex, (unit[:, None, :] * weight[:, :, None]).reshape(-1, 3))
    n_len = np.linalg.norm(out_n, axis=1, keepdims=True)
    out_n = np.where(n_len > 0, out_n / np.where(n_len > 0, n_len, 1.0), 0.0)
    return out_v.astype(np.float32), out_n.astype(np.float32), corner_vertex.reshape(m, 3).astype(np.int64)


def _vertices(name: str, a: ArrayLike) -> np.ndarray:
    arr = _arrays.as_real_array(name, a)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite value")
    return np.array(arr, dtype=np.float32)


def _triangles(a: ArrayLike, count: int) -> np.ndarray:
    arr = np.asarray(a)
    if arr.size == 0 and arr.ndim <= 2:
        arr = arr.reshape(0, 3).astype(np.int64)
    if arr.dtype == np.bool_ or arr.dtype.kind not in "iu":
        raise TypeError(f"triangles must be an integer array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"triangles must have shape (M, 3), got shape {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= count):
        bad = int(np.argmax(((arr < 0) | (arr >= count)).any(axis=1)))
        raise IndexError(f"triangle {bad} has a vertex index outside 0..{count - 1}: {arr[bad].tolist()}")
    return np.array(arr, dtype=np.int64)


class Mesh:
    """A triangle mesh: vertex positions, unit vertex normals and triangles.

    Parameters
    ----------
    vertices : array_like, shape (N, 3)
        Positions, stored as float32 (what the kernels and the rasterizer
        read).
    normals : array_like, shape (N, 3), or None
        Vertex normals, normalised on the way in (zero normals stay zero).
        ``None`` computes area-weighted normals (:func:`vertex_normals`).
    triangles : array_like of int, shape (M, 3)
        Vertex indices, counter-clockwise seen from the outside (GL's front
        face).
    name : str, optional

    Notes
    -----
    The arrays are read-only; assign new ones to change the mesh (which
    gives it a new ``version``). A new ``vertices`` array of another length
    needs new ``normals`` and ``triangles`` too: use a new Mesh.

    Examples
    --------
    >>> from spheremap import Mesh
    >>> quad = Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], None, [[0, 1, 2], [0, 2, 3]])
    >>> quad.normals[0], quad.triangles.dtype, len(quad)
    (array([0., 0., 1.], dtype=float32), dtype('int64'), 4)
    """

    def __init__(
        self,
        vertices: ArrayLike,
        normals: Optional[ArrayLike],
        triangles: ArrayLike,
        *,
        name: Optional[str] = None,
    ) -> None:
        v = _vertices("vertices", vertices)
        t = _triangles(triangles, v.shape[0])
        n = vertex_normals(v, t) if normals is None else self._unit(normals, v.shape)
        self._vertices, self._normals, self._triangles = _readonly(v), _readonly(n), _readonly(t)
        self.name = name
        self.version = next(_versions)

    @staticmethod
    def _unit(normals: ArrayLike, shape: Tuple[int, ...]) -> np.ndarray:
        n = _vertices("normals", normals)
        if n.shape != shape:
            raise ValueError(f"normals must have the shape of vertices {shape}, got {n.shape}")
        length = np.linalg.norm(n.astype(np.float64), axis=1, keepdims=True)
        return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0).astype(np.float32)

    def __getstate__(self) -> Dict[str, Any]:
        # The arrays and the name; a version belongs to one process and is
        # drawn anew when the mesh is unpickled.
        return {"vertices": self._vertices, "normals": self._normals, "triangles": self._triangles, "name": self.name}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self._vertices = _readonly(_loaded(state["vertices"], np.float32))
        self._normals = _readonly(_loaded(state["normals"], np.float32))
        self._triangles = _readonly(_loaded(state["triangles"], np.int64))
        self.name = state["name"]
        self.version = next(_versions)

    def __len__(self) -> int:
        return self._vertices.shape[0]

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"<Mesh{label}: {len(self)} vertices, {self._triangles.shape[0]} triangles>"

    def prepared(self) -> Any:
        """This mesh as a :class:`spheremap.PreparedMesh`, made once per version and kept."""
        from .prepared import PreparedMesh

        hit = getattr(self, "_prepared", None)
        if hit is not None and hit[0] == self.version:
            return hit[1]
        made = PreparedMesh(self._vertices, self._normals, self._triangles)
        self._prepared = (self.version, made)
        return made

    @property
    def vertices(self) -> NDArray[np.float32]:
        """(N, 3) float32 positions, read-only."""
        return self._vertices

    @vertices.setter
    def vertices(self, value: ArrayLike) -> None:
        v = _vertices("vertices", value)
        if v.shape != self._vertices.shape:
            raise ValueError(f"vertices must keep shape {self._vertices.shape}, got {v.shape}; make a new Mesh")
        self._vertices = _readonly(v)
        self.version = next(_versions)

    @property
    def normals(self) -> NDArray[np.float32]:
        """(N, 3) float32 unit normals, read-only."""
        return self._normals

    @normals.setter
    def normals(self, value: Optional[ArrayLike]) -> None:
        n = vertex_normals(self._vertices, self._triangles) if value is None else self._unit(value, self._vertices.shape)
        self._normals = _readonly(n)
        self.version = next(_versions)

    @property
    def triangles(self) -> NDArray[np.int64]:
        """(M, 3) int64 vertex indices, read-only."""
        return self._triangles

    @triangles.setter
    def triangles(self, value: ArrayLike) -> None:
        self._triangles = _readonly(_triangles(value, len(self)))
        self.version = next(_versions)

    def bounding_sphere(self) -> Tuple[NDArray[np.float64], float]:
        """Centre of the bounding box and the largest distance of a vertex from it."""
        v = self._vertices.astype(np.float64)
        centre = (v.min(axis=0) + v.max(axis=0)) / 2
        return centre, float(np.sqrt(((v - centre) ** 2).sum(axis=1).max()))

    @classmethod
    def load(cls, path: Union[str, Path], *, merge: bool = True, crease_angle: float = 45.0) -> "Mesh":
        """Load a mesh file (OBJ, PLY, STL, glTF/GLB, OFF, ...) with trimesh.

        Every mesh in the file is placed by its scene-graph transform and
        all are joined into one, in the file's own units. Normals stored in
        the file are used (put through each node's normal matrix). A file
        without them gets normals as a modelling tool's auto smooth makes
        them (:func:`crease_normals`): vertices at the same position are
        merged first (``merge=True``, so that triangle soups such as STL
        files have edges to smooth across), then split again at edges
        sharper than ``crease_angle`` degrees, so a box keeps its flat
        faces and a curved surface comes out smooth.

        Raises
        ------
        FileNotFoundError
            If there is no such file.
        ValueError
            If trimesh cannot read it, or it holds no triangles.
        ModuleNotFoundError
            If trimesh is not installed: ``pip install '.[scene]'`` from a
            clone of the repository, ``pip install 'spheremap[scene]'`` from
            an index, or ``pip install trimesh``.
        """
        path = Path(path)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder, not a mesh file")
        if not path.is_file():
            raise FileNotFoundError(f"no such mesh file: {path}")
        try:
            import trimesh
        except ImportError:
            raise ModuleNotFoundError(
                "loading mesh files needs trimesh: pip install '.[scene]' from a clone of spheremap, "
                "or pip install 'spheremap[scene]', or pip install trimesh"
            ) from None
        try:
            loaded = trimesh.load_scene(str(path), process=False)
        except Exception as exc:
            raise ValueError(f"cannot read {path} as a mesh: {_load_failure(path, exc)}") from None
        parts = []
        for node in loaded.graph.nodes_geometry:
            matrix, geometry_name = loaded.graph[node]
            geometry = loaded.geometry[geometry_name]
            if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
                continue
            # trimesh computes normals on access when a file has none; only
            # its cache tells whether the file supplied them.
            cache = getattr(getattr(geometry, "_cache", None), "cache", {})
            stored = geometry.vertex_normals if "vertex_normals" in cache else None
            v = transform_points(matrix, np.asarray(geometry.vertices, dtype=np.float64))
            n = None if stored is None else transform_normals(matrix, np.asarray(stored, dtype=np.float64))
            parts.append((v, n, np.asarray(geometry.faces, dtype=np.int64)))
        if not parts:
            raise ValueError(f"cannot read {path} as a mesh: it holds no triangles")
        has_normals = all(n is not None for _, n, _ in parts)
        offsets = np.cumsum([0] + [len(v) for v, _, _ in parts])
        vertices = np.concatenate([v for v, _, _ in parts])
        triangles = np.concatenate([t + o for (_, _, t), o in zip(parts, offsets)])
        if has_normals:
            normals: Optional[np.ndarray] = np.concatenate([n for _, n, _ in parts])  # type: ignore[misc]
        else:
            if merge:
                vertices, inverse = np.unique(vertices, axis=0, return_inverse=True)
                triangles = inverse.reshape(-1)[triangles]
            vertices, normals, triangles = crease_normals(vertices, triangles, crease_angle)
        return cls(vertices, normals, triangles, name=path.name)


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _load_failure(path: Path, exc: BaseException) -> str:
    """Why trimesh could not read ``path``, in the file's terms rather than trimesh's internals."""
    suffix = path.suffix.lower()
    if suffix == ".obj" and isinstance(exc, IndexError):
        bad = _bad_obj_face(path)
        if bad:
            return bad
    if isinstance(exc, ImportError):
        # trimesh falls back on optional modules (text-encoding detection, ...) when a file is
        # not what its name says; the missing module is not the user's problem.
        what = {".stl": "a binary STL's length does not match its triangle count, and it is not ASCII STL either"}
        return what.get(suffix, f"it is truncated or not a {suffix or 'mesh'} file")
    if isinstance(exc, (IndexError, KeyError)):
        return f"it is truncated or malformed ({_reason(exc)})"
    return _reason(exc)


def _bad_obj_face(path: Path) -> Optional[str]:
    """The first OBJ face line naming a vertex that does not exist, counted from 1 as OBJ counts."""
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return None
    count = sum(1 for line in lines if line.startswith("v "))
    for number, line in enumerate(lines, 1):
        if not line.startswith("f "):
            continue
        for item in line.split()[1:]:
            try:
                index = int(item.split("/")[0])
            except ValueError:
                return f"line {number}: face item {item!r} is not a vertex number"
            if index == 0 or index > count or index < -count:
                return f"line {number}: a face names vertex {index}, but the file has {count} vertices (1..{count})"
    return None


# ---------------------------------------------------------------------------
# Camera and transforms


def _vector3(name: str, a: ArrayLike) -> np.ndarray:
    arr = _arrays.as_real_array(name, a)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be three numbers (x, y, z), got shape {arr.shape}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite component")
    return arr


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> NDArray[np.float64]:
    """gluLookAt's view matrix (numpy convention: ``eye_coords = V @ [x, y, z, 1]``).

    Examples
    --------
    >>> from spheremap.scene import look_at
    >>> look_at([0, 0, 5], [0, 0, 0]) @ [0, 0, 0, 1]  # the target is 5 units ahead
    array([ 0.,  0., -5.,  1.])
    """
    e, t, u = _vector3("eye", eye), _vector3("target", target), _vector3("up", up)
    f = t - e
    if not np.linalg.norm(f) > 0:
        raise ValueError("eye and target must differ")
    f = f / np.linalg.norm(f)
    s = np.cross(f, u)
    if not np.linalg.norm(s) > 1e-12 * max(1.0, float(np.linalg.norm(u))):
        raise ValueError("up must not be parallel to the viewing direction (target - eye)")
    s = s / np.linalg.norm(s)
    v = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, v, -f
    m[:3, 3] = -m[:3, :3] @ e
    return m


def frustum(left: float, right: float, bottom: float, top: float, near: float, far: float) -> NDArray[np.float64]:
    """glFrustum's projection matrix (numpy convention)."""
    return np.array(
        [
            [2 * near / (right - left), 0, (right + left) / (right - left), 0],
            [0, 2 * near / (top - bottom), (top + bottom) / (top - bottom), 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ]
    )


def ortho(left: float, right: float, bottom: float, top: float, near: float, far: float) -> NDArray[np.float64]:
    """glOrtho's projection matrix (numpy convention)."""
    return np.array(
        [
            [2 / (right - left), 0, 0, -(right + left) / (right - left)],
            [0, 2 / (top - bottom), 0, -(top + bottom) / (top - bottom)],
            [0, 0, -2 / (far - near), -(far + near) / (far - near)],
            [0, 0, 0, 1],
        ]
    )


class Camera:
    """A look-at camera with a perspective or orthographic lens.

    Parameters
    ----------
    eye, target, up : (x, y, z)
        As gluLookAt takes them.
    fovy : float
        Vertical field of view in degrees, in (0, 180) (perspective).
    near, far : float
        Clipping distances, ``0 < near < far``.
    orthographic : bool
        Use glOrtho with a view ``height`` units tall instead.
    height : float
        Height of the orthographic view volume.

    Notes
    -----
    Changing any attribute gives the camera a new ``version``. Texture
    coordinates depend only on the view matrix, which orthographic or not
    does not change: GL_SPHERE_MAP is computed in eye space, before the
    projection.

    Examples
    --------
    >>> from spheremap import Camera
    >>> cam = Camera.look_at([0, 0, 5], [0, 0, 0], fovy=90, near=1, far=10)
    >>> cam.projection_matrix(2.0)[:2, :2]  # gluPerspective(90, 2, 1, 10)
    array([[0.5, 0. ],
           [0. , 1. ]])
    """

    __slots__ = ("_eye", "_target", "_up", "_fovy", "_near", "_far", "_orthographic", "_height", "version")

    def __init__(
        self,
        eye: ArrayLike = (0.0, 0.0, 5.0),
        target: ArrayLike = (0.0, 0.0, 0.0),
        up: ArrayLike = (0.0, 1.0, 0.0),
        *,
        fovy: float = 40.0,
        near: float = 0.1,
        far: float = 100.0,
        orthographic: bool = False,
        height: float = 2.0,
    ) -> None:
        self._eye = _vector3("eye", eye)
        self._target = _vector3("target", target)
        self._up = _vector3("up", up)
        look_at(self._eye, self._target, self._up)  # validates the three together
        self._fovy = self._check_fovy(fovy)
        self._near = _arrays.positive("near", near)
        self._far = _arrays.positive("far", far)
        self._check_depth(self._near, self._far)
        self._orthographic = self._check_bool(orthographic)
        self._height = _arrays.positive("height", height)
        self.version = next(_versions)

    def __getstate__(self) -> Dict[str, Any]:
        # The version is drawn anew in the process that unpickles (see Mesh).
        return {name: getattr(self, name) for name in self.__slots__ if name != "version"}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)
        self.version = next(_versions)

    @classmethod
    def look_at(cls, eye: ArrayLike, target: ArrayLike = (0.0, 0.0, 0.0), up: ArrayLike = (0.0, 1.0, 0.0), **lens: Any) -> "Camera":
        """A camera at ``eye`` looking at ``target``; ``lens`` as the constructor's keywords."""
        return cls(eye, target, up, **lens)

    @staticmethod
    def _check_fovy(value: object) -> float:
        fovy = _arrays.positive("fovy", value)
        if fovy >= 180:
            raise ValueError(f"fovy must be below 180 degrees, got {fovy}")
        return fovy

    @staticmethod
    def _check_depth(near: float, far: float) -> None:
        if not near < far:
            raise ValueError(f"near must be below far, got near={near}, far={far}")

    @staticmethod
    def _check_bool(value: object) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"orthographic must be a bool, got {type(value).__name__}")
        return bool(value)

    def _changed(self) -> None:
        self.version = next(_versions)

    @property
    def eye(self) -> NDArray[np.float64]:
        """Position of the eye, (3,) float64 (a copy)."""
        return self._eye.copy()

    @eye.setter
    def eye(self, value: ArrayLike) -> None:
        new = _vector3("eye", value)
        parts = {"eye": self._eye, "target": self._target, "up": self._up, "eye": new}
        look_at(parts["eye"], parts["target"], parts["up"])
        self._eye = new
        self._changed()

    @property
    def target(self) -> NDArray[np.float64]:
        """The point looked at, (3,) float64 (a copy)."""
        return self._target.copy()

    @target.setter
    def target(self, value: ArrayLike) -> None:
        new = _vector3("target", value)
        parts = {"eye": self._eye, "target": self._target, "up": self._up, "target": new}
        look_at(parts["eye"], parts["target"], parts["up"])
        self._target = new
        self._changed()

    @property
    def up(self) -> NDArray[np.float64]:
        """The up direction, (3,) float64 (a copy)."""
        return self._up.copy()

    @up.setter
    def up(self, value: ArrayLike) -> None:
        new = _vector3("up", value)
        parts = {"eye": self._eye, "target": self._target, "up": self._up, "up": new}
        look_at(parts["eye"], parts["target"], parts["up"])
        self._up = new
        self._changed()

    @property
    def fovy(self) -> float:
        """Vertical field of view, degrees."""
        return self._fovy

    @fovy.setter
    def fovy(self, value: float) -> None:
        self._fovy = self._check_fovy(value)
        self._changed()

    @property
    def near(self) -> float:
        """Distance to the near clipping plane."""
        return self._near

    @near.setter
    def near(self, value: float) -> None:
        near = _arrays.positive("near", value)
        self._check_depth(near, self._far)
        self._near = near
        self._changed()

    @property
    def far(self) -> float:
        """Distance to the far clipping plane."""
        return self._far

    @far.setter
    def far(self, value: float) -> None:
        far = _arrays.positive("far", value)
        self._check_depth(self._near, far)
        self._far = far
        self._changed()

    @property
    def orthographic(self) -> bool:
        """Whether the lens is glOrtho's rather than gluPerspective's."""
        return self._orthographic

    @orthographic.setter
    def orthographic(self, value: bool) -> None:
        self._orthographic = self._check_bool(value)
        self._changed()

    @property
    def height(self) -> float:
        """Height of the orthographic view volume."""
        return self._height

    @height.setter
    def height(self, value: float) -> None:
        self._height = _arrays.positive("height", value)
        self._changed()

    def __repr__(self) -> str:
        lens = f"ortho height={self.height:g}" if self.orthographic else f"fovy={self.fovy:g}"
        return f"<Camera eye={self.eye.tolist()} target={self.target.tolist()} {lens}>"

    def view_matrix(self) -> NDArray[np.float64]:
        """The 4x4 world-to-eye matrix, as gluLookAt makes it."""
        return look_at(self.eye, self.target, self.up)

    def projection_matrix(self, aspect: float) -> NDArray[np.float64]:
        """The 4x4 eye-to-clip matrix for an image ``aspect = width / height``.

        gluPerspective(fovy, aspect, near, far), or glOrtho over
        ``height * aspect`` by ``height`` centred on the view axis.
        """
        aspect = _arrays.positive("aspect", aspect)
        if self.orthographic:
            h = self.height / 2
            return ortho(-h * aspect, h * aspect, -h, h, self.near, self.far)
        top = self.near * math.tan(math.radians(self.fovy) / 2)
        return frustum(-top * aspect, top * aspect, -top, top, self.near, self.far)

    @classmethod
    def framing(
        cls,
        points: ArrayLike,
        *,
        direction: ArrayLike = (0.0, 0.9, 4.2),
        up: ArrayLike = (0.0, 1.0, 0.0),
        aspect: float = 1.0,
        fovy: float = 40.0,
        orthographic: bool = False,
        margin: float = 1.1,
    ) -> "Camera":
        """A camera that frames ``points`` (N, 3), as a viewer's "view all" does.

        It looks at the centre of their bounding box from along
        ``direction`` (from the centre towards the eye), at the distance
        where the sphere around that centre through the farthest point
        fits the view both ways, times ``margin``. An orthographic camera
        gets the view height that fits it. Near and far hug the sphere.

        Examples
        --------
        >>> import numpy as np
        >>> from spheremap import Camera
        >>> cam = Camera.framing(np.array([[99, -1, 0], [101, 1, 0]]), direction=(0, 0, 1), fovy=90, margin=1)
        >>> cam.target.tolist(), cam.eye.round(3).tolist()  # sqrt(2) / sin(45 degrees) = 2 away
        ([100.0, 0.0, 0.0], [100.0, 0.0, 2.0])
        """
        p = _arrays.as_real_array("points", points).astype(np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
            raise ValueError(f"points must have shape (N, 3) with N >= 1, got shape {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("points has a NaN or infinite value")
        d = _vector3("direction", direction)
        if not np.linalg.norm(d) > 0:
            raise ValueError("direction must not be zero")
        d = d / np.linalg.norm(d)
        aspect = _arrays.positive("aspect", aspect)
        fovy = cls._check_fovy(fovy)
        margin = _arrays.positive("margin", margin)
        centre = (p.min(axis=0) + p.max(axis=0)) / 2
        radius = float(np.sqrt(((p - centre) ** 2).sum(axis=1).max()))
        scale = float(np.abs(p).max())
        radius = max(radius, 1e-6 * max(scale, 1.0))  # a single point still gets a view
        half = math.radians(fovy) / 2
        narrowest = min(half, math.atan(aspect * math.tan(half)))
        distance = margin * radius / math.sin(narrowest)
        height = 2 * margin * radius / min(1.0, aspect)
        camera = cls(centre + d * distance, centre, up, fovy=fovy, orthographic=bool(orthographic), height=height)
        camera.hug(centre, radius)
        return camera

    def hug(self, centre: ArrayLike, radius: float) -> None:
        """Set near and far to enclose the sphere (``centre``, ``radius``) with a little room.

        Near stays above ``far / 10**5`` (depth precision), so an eye inside
        the sphere sees everything from that distance on.
        """
        c = _vector3("centre", centre)
        r = float(radius)
        if not (math.isfinite(r) and r >= 0):
            raise ValueError(f"radius must be a non-negative number, got {radius!r}")
        distance = float(np.linalg.norm(self._eye - c))
        far = (distance + r) * 1.01 + 1e-9
        near = max((distance - r) * 0.99, far * 1e-5)
        self._near, self._far = near, far
        self._changed()

    def orbited(self, degrees: float, axis: Optional[ArrayLike] = None) -> "Camera":
        """A copy moved around ``target`` by ``degrees`` about ``axis`` (default ``up``)."""
        r = Transform.rotation(degrees, self.up if axis is None else axis).matrix[:3, :3]
        cam = self.copy()
        cam.eye = self.target + r @ (self.eye - self.target)
        cam.up = r @ self.up
        return cam

    def copy(self) -> "Camera":
        return Camera(
            self.eye, self.target, self.up, fovy=self.fovy, near=self.near, far=self.far,
            orthographic=self.orthographic, height=self.height,
        )


class Transform:
    """An object-to-world (model) matrix: affine, invertible, immutable.

    Build one from the constructors and chain with :meth:`then`:
    ``Transform.scaling(2).then(Transform.translation([0, 1, 0]))`` scales,
    then moves. ``a @ b`` is the matrix product (``b`` applied first).

    Examples
    --------
    >>> from spheremap import Transform
    >>> t = Transform.rotation(90, [0, 0, 1]).then(Transform.translation([1, 0, 0]))
    >>> (t.matrix @ [1, 0, 0, 1]).round(12)  # x turns to y, then moves by +x
    array([1., 1., 0., 1.])
    """

    __slots__ = ("_matrix", "version")

    def __init__(self, matrix: Optional[ArrayLike] = None) -> None:
        m = np.eye(4) if matrix is None else _arrays.matrix("matrix", matrix)
        if np.abs(m[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-12:
            hint = ""
            if np.abs(m[:, 3] - [0.0, 0.0, 0.0, 1.0]).max() <= 1e-12:
                hint = "; it looks column-major (OpenGL's order, the translation in the last row): pass its transpose"
            raise ValueError(f"matrix must be affine (last row 0, 0, 0, 1), got last row {m[3].tolist()}{hint}")
        normal_matrix(m)  # raises ValueError when singular
        self._matrix = _readonly(np.array(m, dtype=np.float64))
        self.version = next(_versions)

    def __getstate__(self) -> Dict[str, Any]:
        return {"matrix": self._matrix}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self._matrix = _readonly(_loaded(state["matrix"], np.float64))
        self.version = next(_versions)

    def __repr__(self) -> str:
        return f"Transform({self._matrix.tolist()})"

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 4x4 matrix (numpy convention, column vectors), read-only."""
        return self._matrix

    def __matmul__(self, other: "Transform") -> "Transform":
        if not isinstance(other, Transform):
            return NotImplemented
        return Transform(self._matrix @ other._matrix)

    def then(self, other: "Transform") -> "Transform":
        """This transform followed by ``other``."""
        return other @ self

    @classmethod
    def identity(cls) -> "Transform":
        return cls()

    @classmethod
    def translation(cls, offset: ArrayLike) -> "Transform":
        m = np.eye(4)
        m[:3, 3] = _vector3("offset", offset)
        return cls(m)

    @classmethod
    def rotation(cls, degrees: float, axis: ArrayLike) -> "Transform":
        """Rotation by ``degrees`` counter-clockwise about ``axis`` (right hand), as glRotate."""
        a = _vector3("axis", axis)
        length = np.linalg.norm(a)
        if not length > 0:
            raise ValueError("axis must not be zero")
        x, y, z = a / length
        c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
        m = np.eye(4)
        m[:3, :3] = [
            [x * x * (1 - c) + c, x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, y * y * (1 - c) + c, y * z * (1 - c) - x * s],
            [x * z * (1 - c) - y * s, y * z * (1 - c) + x * s, z * z * (1 - c) + c],
        ]
        return cls(m)

    @classmethod
    def scaling(cls, factors: Union[float, ArrayLike]) -> "Transform":
        f = np.broadcast_to(_arrays.as_real_array("factors", factors).astype(np.float64), (3,))
        return cls(np.diag([*f, 1.0]))

    @classmethod
    def fit(cls, mesh: Mesh, radius: float = 1.0) -> "Transform":
        """Centre ``mesh``'s bounding box at the origin and scale it to ``radius``."""
        centre, r = mesh.bounding_sphere()
        scale = _arrays.positive("radius", radius) / r if r > 0 else 1.0
        return cls.translation(-centre).then(cls.scaling(scale))


# ---------------------------------------------------------------------------
# Material


@dataclass(frozen=True)
class _SceneMaterial:
    """A simple material mixed with the reflection.

    The colour of a pixel is
    ``reflectivity * reflection + (1 - reflectivity) * color * diffuse``
    with ``diffuse = ambient + (1 - ambient) * max(0, n . light)`` for the
    unit eye-space normal ``n``. The same fields as the rasterizer's
    ``spheremap.render.Material``, which stands in for this one in builds
    that have it (``Material`` below is whichever is there).

    Parameters
    ----------
    color : (r, g, b), each in [0, 1]
    reflectivity : float in [0, 1]
    light : (x, y, z)
        Direction towards the light, in eye space.
    ambient : float in [0, 1]
    """

    color: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    reflectivity: float = 0.5
    light: Tuple[float, float, float] = (0.0, 0.0, 1.0)
    ambient: float = 0.2


def _material_class() -> Any:
    try:
        return importlib.import_module(".render", __package__).Material
    except (ImportError, AttributeError):
        return _SceneMaterial


#: The material class: ``spheremap.render.Material`` where the rasterizer is
#: built in (so that ``render(material=...)`` accepts it), else a plain
#: dataclass with the same fields.
Material: Any = _material_class()


# ---------------------------------------------------------------------------
# Scene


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
        if name == "envmap" and value is not None and not isinstance(value, (Environment, _texture_class())):
            value = np.asarray(value)
            if value.ndim != 3 or value.shape[2] not in (3, 4):
                raise ValueError(f"envmap must be a sphere map (H, W, 3|4) or an Environment, got shape {value.shape}")
            if value.dtype != np.uint8 and value.dtype.kind != "f":
                raise TypeError(f"envmap must be uint8 or float, got dtype {value.dtype}")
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
            object.__setattr__(self, name, _loaded(value, value.dtype) if isinstance(value, np.ndarray) else value)
        self.stats = {"texcoords": 0, "sphere_maps": 0}
        self._texcoord_cache = {}
        self._sphere_map_cache = None
        self._texture_cache = None
        self._background_cache = None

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
            from . import fakes

            fn = fakes.normal_texcoords if mapping == "normal" else fakes.matcap_texcoords
            st = fn(self.mesh.vertices, self.mesh.normals, mv)
        self.stats["texcoords"] += 1
        self._texcoord_cache[(mapping, precision)] = (key, _readonly(st))
        return st

    def sphere_map(self) -> np.ndarray:
        """The sphere map this scene renders with, for the current camera.

        An array envmap is returned as it is; an Environment's map is built
        for the camera's orientation, clipped to [0, 1] (what an 8-bit
        texture holds), and cached until the camera turns.
        """
        env = self.envmap
        if env is None:
            from .builtin import default_sky_environment

            env = default_sky_environment()
        if isinstance(env, _texture_class()):
            return env.image
        if not isinstance(env, Environment):
            return np.asarray(env)
        rotation = self.camera.view_matrix()[:3, :3]
        key = (id(env), self.envmap_size, rotation.round(12).tobytes())
        if self._sphere_map_cache is not None and self._sphere_map_cache[0] == key:
            return self._sphere_map_cache[1]
        if self.envmap is None:
            from .builtin import default_environment

            image = default_environment(self.envmap_size, eye_from_world=rotation)
        else:
            # Clipped to [0, 1], as GL clamps an HDR map uploaded to an 8-bit texture.
            image = _readonly(np.clip(env.sphere_map(self.envmap_size, eye_from_world=rotation), 0.0, 1.0))
        self.stats["sphere_maps"] += 1
        self._sphere_map_cache = (key, image)
        return image

    def texture(self) -> Any:
        """:meth:`sphere_map` as a :class:`spheremap.Texture`, made once per map and kept.

        A map the scene made (from an Environment) or a read-only array is
        kept while it stays the scene's map; a writeable array (which could
        change in place) is uploaded anew on every call.
        """
        Texture = _texture_class()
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
        from .render import _size

        width, height = _size(size)
        env = self.envmap
        if env is None:
            from .builtin import default_sky_environment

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
            image = env.image if isinstance(env, _texture_class()) else np.asarray(env)
            picture = Environment.from_sphere_map(image).view(projection, (width, height))
        if isinstance(env, (Environment, _texture_class())):
            self._background_cache = (key, _readonly(picture))
        return picture

    def in_view(self, size: Union[int, Sequence[int]] = 512) -> bool:
        """False when no triangle of the mesh can reach the picture.

        A triangle whose three vertices lie beyond one plane of the view
        volume (in clip space) cannot be drawn; when that holds for every
        triangle the picture shows the background only. A True answer is
        not a promise that something is drawn (a triangle can pass a
        corner of the volume without entering it), a False one is exact.
        """
        from .render import _size

        width, height = _size(size)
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
        length = np.linalg.norm(p, axis=1, keepdims=True)
        u = np.where(length > 0, p / np.where(length > 0, length, 1.0), [0.0, 0.0, -1.0])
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
        from .render import _size

        mapping = _check_mapping(mapping)
        width, height = _size(size)
        render = _render_function()
        projection = self.camera.projection_matrix(width / height)
        if isinstance(background, str) and background == "environment":
            background = self.background((width, height))
        if self.material is not None:
            options.setdefault("material", self.material)
        if mapping != "sphere":
            options["mapping"] = mapping
        if refine is not None:
            options["refine"] = refine
        from .render import render as real_render

        if render is real_render:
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
