"""The kernels' oracle: rsqrt, normalize, reflect, the transforms and the sphere-map index in float64 numpy.

Two forms of the sphere-map index are given:

* :func:`sphere_texcoords_textbook` is the formula exactly as the OpenGL
  specification writes it (normalise u and n, reflect, divide by
  ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)``). It is here to be compared
  against, not trusted: near the rim it loses accuracy even in float64.
* :func:`sphere_texcoords` is the stable form the kernels use (see
  ``docs/accuracy.md``): the reflection is formed without normalising
  anything, ``r = p |n|^2 - 2 (n . p) n``, which is ``|p| |n|^2`` times GL's
  unit reflection, and ``|r| + rz`` is evaluated without cancellation.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rsqrt",
    "normalize",
    "reflect",
    "normal_matrix",
    "transform_points",
    "transform_normals",
    "sphere_texcoords",
    "sphere_texcoords_textbook",
    "sphere_texcoords_object",
    "sphere_directions",
    "normal_texcoords",
    "matcap_texcoords",
]


def _vec3(a: object, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    return arr


def _mat4(m: object, name: str = "m") -> np.ndarray:
    arr = np.asarray(m, dtype=np.float64)
    if arr.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {arr.shape}")
    return arr


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _limit_direction(v: np.ndarray) -> np.ndarray:
    """Replace vectors with an infinite component by their limiting direction.

    A vector such as ``(inf, 1, -2)`` is treated as the limit of ``(t, 1, -2)``
    as ``t`` grows, whose direction is ``(1, 0, 0)``: infinite components become
    ``+-1`` and finite ones ``0``. NaN stays NaN.
    """
    v = np.array(v, dtype=np.float64, copy=True)
    has_inf = np.isinf(v).any(axis=-1) & ~np.isnan(v).any(axis=-1)
    if has_inf.any():
        w = v[has_inf]
        v[has_inf] = np.where(np.isinf(w), np.sign(w), 0.0)
    return v


def _rescale(v: np.ndarray) -> np.ndarray:
    """Scale each vector by a power of two so its largest component is in [1, 2).

    Power-of-two scaling is exact, and every function built on it is
    invariant to the length of its input vectors, so this only removes
    overflow and underflow. Zero vectors stay zero.
    """
    big = np.max(np.abs(v), axis=-1)
    _, exponent = np.frexp(np.where((big > 0) & np.isfinite(big), big, 1.0))
    return np.ldexp(v, (1 - exponent)[..., None])


def rsqrt(x: object) -> np.ndarray:
    """1 / sqrt(x) in float64: 0 gives inf, inf gives 0, negative gives NaN."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / np.sqrt(x)


def normalize(v: object) -> np.ndarray:
    """Unit vectors along v; zero vectors stay zero, infinite ones become their
    limit, a NaN component makes the vector NaN."""
    v = _vec3(v, "v")
    has_nan = np.isnan(v).any(axis=-1)[..., None]
    v = _rescale(_limit_direction(v))
    length = np.sqrt(_dot(v, v))[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = np.where(length > 0, v / np.where(length > 0, length, 1.0), v)
    return np.where(has_nan, np.nan, unit)


def reflect(incident: object, normal: object) -> np.ndarray:
    """Reflection of incident about the plane with normal n: i - 2 (n.i)/(n.n) n.

    The normal need not be unit length; a zero normal reflects nothing.
    """
    i = _vec3(incident, "incident")
    n = _vec3(normal, "normal")
    has_nan = (np.isnan(i).any(axis=-1) | np.isnan(n).any(axis=-1))[..., None]
    n = _rescale(_limit_direction(n))
    nn = _dot(n, n)
    # Linear in i: scale i by a power of two so nothing is subnormal, and back.
    big = np.max(np.abs(i), axis=-1)
    _, e = np.frexp(np.where((big > 0) & np.isfinite(big), big, 1.0))
    i = np.ldexp(i, (1 - e)[..., None])
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(nn > 0, 2.0 * _dot(n, i) / np.where(nn > 0, nn, 1.0), 0.0)
        r = np.ldexp(i - k[..., None] * n, (e - 1)[..., None])
    return np.where(has_nan, np.nan, r)


def normal_matrix(m: object) -> np.ndarray:
    """Inverse transpose of the upper 3x3 of a 4x4 (or of a 3x3) matrix."""
    arr = np.asarray(m, dtype=np.float64)
    if arr.shape not in ((4, 4), (3, 3)):
        raise ValueError(f"m must be a 4x4 or 3x3 matrix, got shape {arr.shape}")
    a = arr[:3, :3]
    if not np.isfinite(a).all():
        raise ValueError("m has a NaN or infinite entry")
    big = np.abs(a).max()
    if big == 0:
        raise ValueError("m is singular: its upper 3x3 has no inverse")
    # A power-of-two scale keeps the determinant in range; the test is relative.
    scale = 2.0 ** -np.floor(np.log2(big))
    scaled = a * scale
    det = np.linalg.det(scaled)
    if not abs(det) > 1e-14 * np.prod(np.linalg.norm(scaled, axis=1)):
        raise ValueError("m is singular: its upper 3x3 has no inverse")
    return np.linalg.inv(scaled).T * scale


def transform_points(m: object, p: object) -> np.ndarray:
    """M @ [p, 1], keeping xyz; M must be affine (last row 0, 0, 0, 1)."""
    mat = _mat4(m)
    pts = _vec3(p, "p")
    return pts @ mat[:3, :3].T + mat[:3, 3]


def transform_normals(m: object, n: object, *, normalize_result: bool = True) -> np.ndarray:
    """normal_matrix(m) @ n, renormalised as GL_NORMALIZE does unless told otherwise."""
    nm = normal_matrix(m)
    out = _vec3(n, "n") @ nm.T
    return normalize(out) if normalize_result else out


def _index_stable(r: np.ndarray, n_eye: np.ndarray) -> np.ndarray:
    """(s, t) from an unnormalised reflection r, without cancellation near the rim.

    With L = |r|, the textbook m equals 2 sqrt(2 L (L + rz)) / L. For rz >= 0,
    L + rz has no cancellation; for rz < 0 it equals (rx^2 + ry^2) / (L - rz).
    At the singularity r = (0, 0, -L) the result is the rim point in the
    direction of the eye-space normal's xy part: the limit reached as the
    normal tilts toward the viewer (see docs/accuracy.md).
    """
    r = _rescale(r)
    rx, ry, rz = r[..., 0], r[..., 1], r[..., 2]
    rho2 = rx * rx + ry * ry
    length = np.sqrt(rho2 + rz * rz)
    with np.errstate(divide="ignore", invalid="ignore"):
        plus = np.where(rz >= 0, length + rz, rho2 / (length - rz))
        m = 2.0 * np.sqrt(2.0 * length * plus)
        s = 0.5 + rx / m
        t = 0.5 + ry / m
    singular = (m == 0) & ~np.isnan(m)
    if singular.any():
        nxy = _rescale(n_eye[singular])[..., :2]
        norm = np.hypot(nxy[..., 0], nxy[..., 1])
        dx = np.where(norm > 0, nxy[..., 0] / np.where(norm > 0, norm, 1.0), 1.0)
        dy = np.where(norm > 0, nxy[..., 1] / np.where(norm > 0, norm, 1.0), 0.0)
        s[singular] = 0.5 + 0.5 * dx
        t[singular] = 0.5 + 0.5 * dy
    return np.stack([s, t], axis=-1)


def _reflection(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """p |n|^2 - 2 (n.p) n, with the documented special cases applied first.

    A vertex at the eye (p = 0) is taken to lie straight ahead, p = (0, 0, -1).
    A zero normal reflects nothing: r = p.
    """
    p = _rescale(_limit_direction(p))
    n = _rescale(_limit_direction(n))
    at_eye = ~(p != 0).any(axis=-1)
    p = np.where(at_eye[..., None], np.array([0.0, 0.0, -1.0]), p)
    nn = _dot(n, n)
    r = p * nn[..., None] - 2.0 * _dot(n, p)[..., None] * n
    return np.where((nn == 0)[..., None], p, r)


def sphere_texcoords(positions: object, normals: object, modelview: object = None) -> np.ndarray:
    """GL_SPHERE_MAP texture coordinates (s, t), in float64, stable form.

    Same contract as :func:`spheremap.sphere_texcoords`: positions and
    normals of shape (..., 3) in eye space, or in object space with a 4x4
    modelview (normals then go through its normal matrix).
    """
    p = _vec3(positions, "positions")
    n = _vec3(normals, "normals")
    p, n = np.broadcast_arrays(p, n)
    if modelview is not None:
        mv = _mat4(modelview, "modelview")
        # Infinite inputs are first replaced by their limiting directions; a
        # position at infinity is a direction, so it loses the translation.
        p_inf = np.isinf(p).any(axis=-1)[..., None]
        p = _limit_direction(p)
        p = np.where(p_inf, p @ mv[:3, :3].T, transform_points(mv, p))
        n = _limit_direction(n) @ normal_matrix(mv).T
    return _index_stable(_reflection(p, n), _limit_direction(n))


def sphere_texcoords_textbook(positions: object, normals: object, modelview: object = None) -> np.ndarray:
    """GL_SPHERE_MAP exactly as the GL specification writes it, in float64.

    No special cases: the rim singularity gives NaN (0/0), as Mesa's current
    code does. Use it to see what the stable form improves on.
    """
    p = _vec3(positions, "positions")
    n = _vec3(normals, "normals")
    if modelview is not None:
        mv = _mat4(modelview, "modelview")
        p = transform_points(mv, p)
        n = transform_normals(mv, n, normalize_result=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = p / np.sqrt(_dot(p, p))[..., None]
        n = n / np.sqrt(_dot(n, n))[..., None]
        r = u - 2.0 * _dot(n, u)[..., None] * n
        m = 2.0 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1.0) ** 2)
        return np.stack([r[..., 0] / m + 0.5, r[..., 1] / m + 0.5], axis=-1)


def sphere_texcoords_object(positions: object, normals: object, eye: object, frame: object = None) -> np.ndarray:
    """The seed's object-space form, in float64.

    The view vector runs from the object-space eye point to the vertex, the
    reflection is formed in object space, then rotated into the viewing frame
    by the 3x3 (or upper 3x3 of a 4x4) ``frame`` before the sphere-map index.
    With ``frame`` the rotation part of the modelview and ``eye`` the
    object-space position of the eye, this equals the eye-space form.
    """
    p = _vec3(positions, "positions")
    n = _vec3(normals, "normals")
    e = _vec3(eye, "eye")
    p, n = np.broadcast_arrays(p, n)
    r = _reflection(p - e, n)
    n_view = _limit_direction(n)
    if frame is not None:
        f = np.asarray(frame, dtype=np.float64)
        if f.shape == (4, 4):
            f = f[:3, :3]
        if f.shape != (3, 3):
            raise ValueError(f"frame must be a 3x3 or 4x4 matrix, got shape {f.shape}")
        r = r @ f.T
        n_view = n_view @ f.T
    return _index_stable(r, n_view)


def sphere_directions(st: object) -> np.ndarray:
    """The inverse map: unit reflection directions for texture coordinates (s, t).

    x = 2s - 1, y = 2t - 1 lie in the unit disk; z = sqrt(1 - x^2 - y^2) is the
    mirror sphere's normal there and r = (2zx, 2zy, 2z^2 - 1). Points outside
    the disk give NaN.
    """
    st = np.asarray(st, dtype=np.float64)
    if st.ndim < 1 or st.shape[-1] != 2:
        raise ValueError(f"st must have shape (..., 2), got {st.shape}")
    x = 2.0 * st[..., 0] - 1.0
    y = 2.0 * st[..., 1] - 1.0
    rho2 = x * x + y * y
    with np.errstate(invalid="ignore"):
        z = np.sqrt(np.where(rho2 <= 1.0, 1.0 - rho2, np.nan))
    return np.stack([2.0 * z * x, 2.0 * z * y, 1.0 - 2.0 * rho2], axis=-1) * np.where(
        rho2 <= 1.0, 1.0, np.nan
    )[..., None]


def _eye_space(positions: object, normals: object, modelview: object) -> "tuple[np.ndarray, np.ndarray]":
    p = _vec3(positions, "positions")
    n = _vec3(normals, "normals")
    p, n = np.broadcast_arrays(p, n)
    if modelview is not None:
        mv = _mat4(modelview, "modelview")
        p = transform_points(mv, p)
        n = transform_normals(mv, n, normalize_result=False)
    return p, n


def normal_texcoords(positions: object, normals: object, modelview: object = None) -> np.ndarray:
    """:func:`spheremap.normal_texcoords` in numpy: ``1/2 + n_xy / 2`` of the
    unit eye-space normal (:func:`normalize`'s special cases: a zero normal
    gives the centre, an infinite one its limiting direction, a NaN gives
    NaN), clamped to [0, 1]. The positions are broadcast but not used."""
    _, n = _eye_space(positions, normals, modelview)
    u = normalize(n)
    return np.clip(0.5 + 0.5 * u[..., :2], 0.0, 1.0)


def matcap_texcoords(positions: object, normals: object, modelview: object = None, *, scale: float = 0.5) -> np.ndarray:
    """:func:`spheremap.matcap_texcoords` in numpy.

    With ``v`` the unit vector from the vertex to the eye (straight ahead
    for a vertex at the eye), ``x = normalize(v_z, 0, -v_x)`` (``(1, 0, 0)`` where ``v`` is vertical),
    ``y = v × x``, ``(s, t) = 1/2 + scale (x . n, y . n)`` for the unit normal,
    clamped to [0, 1]; a NaN in a position or normal gives NaN."""
    p, n = _eye_space(positions, normals, modelview)
    has_nan = (np.isnan(p).any(axis=-1) | np.isnan(n).any(axis=-1))[..., None]
    u = normalize(n)
    w = normalize(np.where(np.isnan(p), 0.0, p))
    at_eye = ~(w != 0).any(axis=-1, keepdims=True)
    v = np.where(at_eye, np.array([0.0, 0.0, 1.0]), -w)
    xl = np.sqrt(v[..., 2] * v[..., 2] + v[..., 0] * v[..., 0])[..., None]
    safe = np.where(xl > 0, xl, 1.0)
    x = np.where(xl > 0, np.stack([v[..., 2], np.zeros_like(xl[..., 0]), -v[..., 0]], axis=-1) / safe,
                 np.array([1.0, 0.0, 0.0]))
    y = np.cross(v, x)
    st = 0.5 + scale * np.stack([_dot(x, u), _dot(y, u)], axis=-1)
    return np.where(has_nan, np.nan, np.clip(st, 0.0, 1.0))
