"""Where a scene is seen from: a look-at camera with its lens, and the model transform.

:class:`Camera` holds gluLookAt's eye, target and up and a perspective or
orthographic lens, and makes the view and projection matrices
(:func:`look_at`, :func:`frustum`, :func:`ortho`, in numpy's convention:
column vectors). :class:`Transform` is the object-to-world matrix, affine
and invertible, immutable. Both carry a ``version`` renewed on every change
(:mod:`spheremap.scene`'s notes).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Dict, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays
from ._versions import new_version
from .transforms import normal_matrix

if TYPE_CHECKING:
    from .mesh import Mesh

__all__ = ["Camera", "Transform", "look_at", "frustum", "ortho"]


def _vector3(name: str, a: ArrayLike) -> np.ndarray:
    arr = _arrays.as_real_array(name, a)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be three numbers (x, y, z), got shape {arr.shape}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite component")
    return arr


#: The farthest a camera's far plane may be: its square (a projection entry times a distance) stays finite.
MAX_FAR = 1e150


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> NDArray[np.float64]:
    """gluLookAt's view matrix (numpy convention: ``eye_coords = V @ [x, y, z, 1]``).

    Examples
    --------
    >>> from spheremap.camera import look_at
    >>> look_at([0, 0, 5], [0, 0, 0]) @ [0, 0, 0, 1]  # the target is 5 units ahead
    array([ 0.,  0., -5.,  1.])
    """
    e, t, u = _vector3("eye", eye), _vector3("target", target), _vector3("up", up)
    with np.errstate(over="ignore"):
        f = t - e
    if not np.isfinite(f).all():
        raise ValueError("eye and target are too far apart: target - eye overflows float64")
    if not np.any(f):
        raise ValueError("eye and target must differ")
    f = _arrays.unit_vector("target - eye", f)
    if not np.any(u):
        raise ValueError("up must not be zero")
    s = np.cross(f, _arrays.unit_vector("up", u))
    if not np.linalg.norm(s) > 1e-12:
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
        self.version = new_version()

    def __getstate__(self) -> Dict[str, Any]:
        # The version is drawn anew in the process that unpickles (see Mesh).
        return {name: getattr(self, name) for name in self.__slots__ if name != "version"}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)
        self.version = new_version()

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
        # The projection's entries grow as far (glFrustum's 2 far near / (far - near)), and a point there is
        # that far from the eye: their product must stay below float64's 1.8e308, or clip space is inf.
        if not far <= MAX_FAR:
            raise ValueError(f"far must be at most {MAX_FAR:g}, got {far:g}: the eye is too far from what it looks "
                             "at for a float64 projection")

    @staticmethod
    def _check_bool(value: object) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"orthographic must be a bool, got {type(value).__name__}")
        return bool(value)

    def _changed(self) -> None:
        self.version = new_version()

    @property
    def eye(self) -> NDArray[np.float64]:
        """Position of the eye, (3,) float64 (a copy)."""
        return self._eye.copy()

    @eye.setter
    def eye(self, value: ArrayLike) -> None:
        new = _vector3("eye", value)
        look_at(new, self._target, self._up)  # validates the three together
        self._eye = new
        self._changed()

    @property
    def target(self) -> NDArray[np.float64]:
        """The point looked at, (3,) float64 (a copy)."""
        return self._target.copy()

    @target.setter
    def target(self, value: ArrayLike) -> None:
        new = _vector3("target", value)
        look_at(self._eye, new, self._up)  # validates the three together
        self._target = new
        self._changed()

    @property
    def up(self) -> NDArray[np.float64]:
        """The up direction, (3,) float64 (a copy)."""
        return self._up.copy()

    @up.setter
    def up(self, value: ArrayLike) -> None:
        new = _vector3("up", value)
        look_at(self._eye, self._target, new)  # validates the three together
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
        d = _arrays.unit_vector("direction", _vector3("direction", direction))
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
        r = _arrays.number("radius", radius)
        if not (math.isfinite(r) and r >= 0):
            raise ValueError(f"radius must be a non-negative number, got {radius!r}")
        distance = _arrays.length(self._eye - c)
        far = (distance + r) * 1.01 + 1e-9
        near = max((distance - r) * 0.99, far * 1e-5)
        self._check_depth(near, far)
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
        self._matrix = _arrays.readonly(np.array(m, dtype=np.float64))
        self.version = new_version()

    def __getstate__(self) -> Dict[str, Any]:
        return {"matrix": self._matrix}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self._matrix = _arrays.readonly(_arrays.loaded(state["matrix"], np.float64))
        self.version = new_version()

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
        x, y, z = _arrays.unit_vector("axis", _vector3("axis", axis))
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
