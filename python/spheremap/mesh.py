"""Triangle meshes: positions, unit vertex normals and triangles, loaded or computed.

A :class:`Mesh` holds read-only float32 positions and normals and int64
triangles, and a ``version`` renewed on every change (a new array assigned;
see :mod:`spheremap.scene`'s notes). Normals come from the caller, from the
file (:meth:`Mesh.load`), or from the triangles: area-weighted
(:func:`vertex_normals`) or split at creases as auto smooth does
(:func:`crease_normals`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays
from ._versions import new_version
from .prepared import PreparedMesh
from .transforms import transform_normals, transform_points

__all__ = ["Mesh", "vertex_normals", "crease_normals"]

# A file's axes into the scene's (y up): Blender's Z-up front (-y) faces the default camera (+z).
UP_AXES = {"y": np.eye(3), "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


def _vertices(name: str, a: ArrayLike) -> np.ndarray:
    """(N, 3) finite positions or normals, float32, an array of the mesh's own."""
    return _arrays.vertex_array(name, a, finite=True, copy=True)


def _triangles(a: ArrayLike, count: int) -> np.ndarray:
    """(M, 3) int64 indices, each checked against ``count`` vertices; an empty list is no triangles."""
    arr = np.asarray(a)
    if arr.size == 0 and arr.ndim <= 2:
        arr = arr.reshape(0, 3).astype(np.int64)
    return _arrays.triangle_array(arr, count, check_indices=True, copy=True)


def vertex_normals(vertices: ArrayLike, triangles: ArrayLike) -> NDArray[np.float32]:
    """Area-weighted unit vertex normals of a triangle mesh.

    Each vertex gets the sum of the (counter-clockwise) cross products of
    the triangles that use it, whose lengths are twice their areas, then
    normalised. A vertex no triangle of non-zero area uses gets a zero
    normal, which GL_SPHERE_MAP treats as reflecting nothing.

    Examples
    --------
    >>> from spheremap.mesh import vertex_normals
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
    return _arrays.unit_rows(n).astype(np.float32)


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
    >>> from spheremap.mesh import crease_normals
    >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]  # two faces of a tetrahedron's corner
    >>> t = [[0, 1, 2], [0, 3, 1]]  # at 90 degrees, sharing the edge 0-1
    >>> len(crease_normals(v, t, 45)[0]), len(crease_normals(v, t, 100)[0])
    (6, 4)
    """
    v = _vertices("vertices", vertices).astype(np.float64)
    t = _triangles(triangles, v.shape[0])
    angle = _arrays.number("crease_angle", crease_angle)
    if not 0.0 <= angle <= 180.0:
        raise ValueError(f"crease_angle must be in 0..180 degrees, got {crease_angle!r}")
    m = t.shape[0]
    if m == 0:
        return v.astype(np.float32), np.zeros_like(v, dtype=np.float32), t
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # length: twice the area
    unit = _arrays.unit_rows(face)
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
    out_n = _arrays.unit_rows(out_n)
    return out_v.astype(np.float32), out_n.astype(np.float32), corner_vertex.reshape(m, 3).astype(np.int64)


def _crease_in_place(
    vertices: np.ndarray, triangles: np.ndarray, crease_angle: float
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`crease_normals`, keeping every vertex at its index (a vertex no triangle uses too, with a
    zero normal); the copies a hard edge needs are appended after them."""
    out_v, out_n, out_t = crease_normals(vertices, triangles, crease_angle)
    count = len(vertices)
    source = np.zeros(len(out_v), dtype=np.int64)  # the vertex each output vertex was split from
    source[out_t.reshape(-1)] = triangles.reshape(-1)
    order = np.argsort(source, kind="stable")
    primary = np.zeros(len(out_v), dtype=bool)
    if len(out_v):
        primary[order[np.r_[True, source[order][1:] != source[order][:-1]]]] = True
    extra = np.flatnonzero(~primary)
    index = np.empty(len(out_v), dtype=np.int64)
    index[primary] = source[primary]
    index[extra] = count + np.arange(extra.size)
    normals = np.zeros((count + extra.size, 3), dtype=np.float32)
    normals[index] = out_n
    v = np.concatenate([np.asarray(vertices, dtype=np.float32), out_v[extra]])
    return v, normals, index[out_t]


class Mesh:
    """A triangle mesh: vertex positions, unit vertex normals and triangles.

    Parameters
    ----------
    vertices : array_like, shape (N, 3)
        Positions, stored as float32 (what the kernels and the rasterizer
        read).
    normals : array_like, shape (N, 3), or None
        Vertex normals, normalised on the way in (zero normals stay zero).
        ``None`` computes them as :meth:`Mesh.load` and the ``spheremap``
        command do for a file without normals (:func:`crease_normals`):
        smooth across edges flatter than ``crease_angle`` degrees, hard at
        sharper ones, so a box keeps its flat faces. A vertex on a hard edge
        is split into one per side, so the mesh can then have more vertices
        than ``vertices`` (``crease_angle=180`` smooths every edge and
        splits none).
    triangles : array_like of int, shape (M, 3)
        Vertex indices, counter-clockwise seen from the outside (GL's front
        face).
    name : str, optional
    crease_angle : float, default 45
        Degrees, 0..180; used only when ``normals`` is None.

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
        crease_angle: float = 45.0,
    ) -> None:
        v = _vertices("vertices", vertices)
        t = _triangles(triangles, v.shape[0])
        if normals is None:  # the one default, shared with Mesh.load and the command line
            v, n, t = _crease_in_place(v, t, crease_angle)
        else:
            n = self._unit(normals, v.shape)
        self._vertices, self._normals, self._triangles = _arrays.readonly(v), _arrays.readonly(n), _arrays.readonly(t)
        self.name = name
        self.version = new_version()

    @staticmethod
    def _unit(normals: ArrayLike, shape: Tuple[int, ...]) -> np.ndarray:
        n = _vertices("normals", normals)
        if n.shape != shape:
            raise ValueError(f"normals must have the shape of vertices {shape}, got {n.shape}")
        return _arrays.unit_rows(n.astype(np.float64)).astype(np.float32)

    def __getstate__(self) -> Dict[str, Any]:
        # The arrays and the name; a version belongs to one process and is
        # drawn anew when the mesh is unpickled.
        return {"vertices": self._vertices, "normals": self._normals, "triangles": self._triangles, "name": self.name}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self._vertices = _arrays.readonly(_arrays.loaded(state["vertices"], np.float32))
        self._normals = _arrays.readonly(_arrays.loaded(state["normals"], np.float32))
        self._triangles = _arrays.readonly(_arrays.loaded(state["triangles"], np.int64))
        self.name = state["name"]
        self.version = new_version()

    def __len__(self) -> int:
        return self._vertices.shape[0]

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"<Mesh{label}: {len(self)} vertices, {self._triangles.shape[0]} triangles>"

    def prepared(self) -> PreparedMesh:
        """This mesh as a :class:`spheremap.PreparedMesh`, made once per version and kept."""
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
        self._vertices = _arrays.readonly(v)
        self.version = new_version()

    @property
    def normals(self) -> NDArray[np.float32]:
        """(N, 3) float32 unit normals, read-only."""
        return self._normals

    @normals.setter
    def normals(self, value: Optional[ArrayLike]) -> None:
        """New normals; ``None``: crease normals as the constructor makes them, where no vertex has to be split."""
        if value is None:
            v, n, _ = _crease_in_place(self._vertices, self._triangles, 45.0)
            if len(v) != len(self._vertices):
                raise ValueError(f"crease normals split {len(v) - len(self._vertices)} of this mesh's vertices, which "
                                 "a setter cannot do: make a new Mesh(vertices, None, triangles) instead")
        else:
            n = self._unit(value, self._vertices.shape)
        self._normals = _arrays.readonly(n)
        self.version = new_version()

    @property
    def triangles(self) -> NDArray[np.int64]:
        """(M, 3) int64 vertex indices, read-only."""
        return self._triangles

    @triangles.setter
    def triangles(self, value: ArrayLike) -> None:
        self._triangles = _arrays.readonly(_triangles(value, len(self)))
        self.version = new_version()

    def bounding_sphere(self) -> Tuple[NDArray[np.float64], float]:
        """Centre of the bounding box and the largest distance of a vertex from it."""
        v = self._vertices.astype(np.float64)
        centre = (v.min(axis=0) + v.max(axis=0)) / 2
        return centre, float(np.sqrt(((v - centre) ** 2).sum(axis=1).max()))

    @classmethod
    def load(
        cls, path: Union[str, Path], *, merge: bool = True, crease_angle: float = 45.0, up_axis: str = "y"
    ) -> "Mesh":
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

        ``up_axis`` is the file's up axis: ``"y"`` (glTF, OBJ from most
        tools) keeps the coordinates; ``"z"`` (Blender, CAD, many STL files)
        turns them into y-up ones, as the command's ``--up-axis z`` does, so
        that z becomes y and the file's front (-y) faces +z, the default
        camera.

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
        if up_axis not in UP_AXES:
            raise ValueError(f"up_axis must be one of 'y', 'z', got {up_axis!r}")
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
            raise ValueError(
                f"cannot read {path} as a mesh: read as {_kind(path)}, it holds no triangles "
                "(a truncated or empty file?)"
            )
        if up_axis != "y":
            axes = UP_AXES[up_axis]  # a rotation: normals turn with the positions
            parts = [(v @ axes.T, None if n is None else n @ axes.T, t) for v, n, t in parts]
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


_KINDS = {".obj": "OBJ", ".ply": "PLY", ".stl": "STL", ".glb": "glTF binary (GLB)", ".gltf": "glTF", ".off": "OFF",
          ".dae": "COLLADA", ".3mf": "3MF"}


def _kind(path: Path) -> str:
    """The file's kind as its extension names it, for messages: 'an OBJ file'."""
    kind = _KINDS.get(path.suffix.lower())
    if kind is None:
        return f"a {path.suffix or 'mesh'} file"
    return f"{'an' if kind[0] in 'AEFIOSU' else 'a'} {kind} file"


def _load_failure(path: Path, exc: BaseException) -> str:
    """Why trimesh could not read ``path``, in the file's terms rather than trimesh's internals.

    The text formats (OBJ, OFF) are checked line by line for the first line
    that cannot be what it says, so the message can name it; otherwise the
    message names the file's kind and trimesh's reason.
    """
    suffix = path.suffix.lower()
    where = {".obj": _bad_obj_line, ".off": _bad_off_line}.get(suffix)
    if where is not None:
        bad = where(path)
        if bad:
            return f"{_kind(path)}, {bad}"
    if isinstance(exc, ImportError):
        # trimesh falls back on optional modules (text-encoding detection, ...) when a file is
        # not what its name says; the missing module is not the user's problem.
        what = {".stl": "a binary STL's length does not match its triangle count, and it is not ASCII STL either"}
        return what.get(suffix, f"it is truncated or not a {suffix or 'mesh'} file")
    if isinstance(exc, (IndexError, KeyError)):
        return f"{_kind(path)}, truncated or malformed ({_reason(exc)})"
    return f"{_kind(path)}: {_reason(exc)}"


def _numbers(words: list) -> bool:
    try:
        [float(w) for w in words]
    except ValueError:
        return False
    return True


def _text_lines(path: Path) -> Optional[list]:
    try:
        with open(path, "rb") as f:
            data = f.read(64 << 20)  # a text mesh too large to scan is reported by trimesh's words alone
    except OSError:
        return None
    if b"\0" in data:
        return None  # not text
    return data.decode("utf-8", errors="replace").splitlines()


def _bad_off_line(path: Path) -> Optional[str]:
    """The first line of an OFF file that is not what the format puts there, counted from 1."""
    lines = _text_lines(path)
    if lines is None:
        return None
    body = [(k, line.split("#")[0].split()) for k, line in enumerate(lines, 1)]
    body = [(k, w) for k, w in body if w]
    if not body:
        return "the file is empty"
    k, words = body[0]
    if not words[0].upper().endswith("OFF"):
        return f"line {k}: the first line must be 'OFF', got {lines[k - 1].strip()[:40]!r}"
    rest = words[1:] if len(words) > 1 else None
    body = body[1:]
    if rest is None:
        if not body:
            return "no counts line after 'OFF'"
        k, rest = body[0]
        body = body[1:]
    if len(rest) < 2 or not all(w.isdigit() for w in rest[:3]):
        return f"line {k}: expected the counts 'vertices faces edges', got {' '.join(rest)[:40]!r}"
    nv, nf = int(rest[0]), int(rest[1])
    for j, (k, words) in enumerate(body[:nv]):
        if len(words) < 3 or not _numbers(words[:3]):
            return f"line {k}: vertex {j} must be three numbers, got {' '.join(words)[:40]!r}"
    if len(body) < nv:
        return f"the header declares {nv} vertices, the file has {len(body)}"
    for j, (k, words) in enumerate(body[nv:nv + nf]):
        if not words[0].isdigit() or len(words) < 1 + int(words[0]) or not all(w.isdigit() for w in words[1:1 + int(words[0])]):
            return f"line {k}: face {j} must be a count and that many vertex numbers, got {' '.join(words)[:40]!r}"
        if any(int(w) >= nv for w in words[1:1 + int(words[0])]):
            return f"line {k}: face {j} names a vertex beyond the {nv} the file has (0..{nv - 1})"
    if len(body) < nv + nf:
        return f"the header declares {nf} faces, the file has {len(body) - nv}"
    return None


def _bad_obj_line(path: Path) -> Optional[str]:
    """The first OBJ line that cannot be read: a vertex that is not numbers, or a face naming a vertex that
    does not exist (counted from 1, as OBJ counts)."""
    lines = _text_lines(path)
    if lines is None:
        return None
    count = sum(1 for line in lines if line.startswith("v "))
    for number, line in enumerate(lines, 1):
        words = line.split()
        if words and words[0] in ("v", "vn", "vt"):
            want = 2 if words[0] == "vt" else 3
            if len(words) < 1 + want or not _numbers(words[1:]):
                return f"line {number}: {line.strip()[:40]!r} must be {words[0]} and {want} or more numbers"
            continue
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
