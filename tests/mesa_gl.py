"""Reference answers from Mesa's real OpenGL (llvmpipe), for conformance tests.

What Mesa does, and how this module asks it
-------------------------------------------
Mesa's desktop GL has no fixed-function hardware path any more: when the
application enables GL_TEXTURE_GEN_S/T with GL_SPHERE_MAP, Mesa's state
tracker writes a small vertex program (``ffvertex_prog.c``) that does what
the spec says, in float32 vector instructions: transform the position by the
modelview; transform the normal by the inverse transpose of the modelview's
3x3 and, with GL_NORMALIZE, renormalise it (dot product, reciprocal square
root, multiply); normalise the eye-space position to get u (same again);
r = u - 2 (n . u) n; then 1/m from a reciprocal square root of
rx^2 + ry^2 + (rz + 1)^2, and s, t = r/m + 1/2 by multiply-add.  llvmpipe
compiles that program with LLVM and runs it on the CPU.  There is no guard
for m = 0: at the singular reflection r = (0, 0, -1) (the rim of the map) it
computes rsqrt(0) * 0 and returns NaN for s and t (measured: a vertex at
(0, 0, -1) with normal (1, 0, 0) gives s = t = NaN; so does a vertex at the
eye).  Elsewhere it agrees with the float64 formula to a few float32 ulps of
r divided by m (max |mesa - f64| * m = 4.1e-7 measured), which says its
rsqrt is full precision, not a 12-bit estimate; near the rim the direction
of r, and so s, t, is decided by rounding.

Texgen only runs while the texture unit has a *complete* texture bound and
enabled, so a 1x1 texture with a non-mipmap minification filter is bound.
We read the per-vertex result with GL *feedback mode*: glRenderMode
(GL_FEEDBACK) makes GL skip rasterisation and write, for every point that
survives clipping, a GL_POINT_TOKEN followed by window x, y, z, w, colour
r, g, b, a and texture s, t, r, q (GL_4D_COLOR_TEXTURE: 13 floats a point).
Points are drawn from vertex arrays with glDrawArrays(GL_POINTS), so each
vertex comes back once.  Points outside the clip volume would be dropped, so
the projection is set to a uniform scaling that puts every vertex of the
batch inside it; texgen happens in eye space, so the projection cannot
change s, t.  Each vertex also carries its index, encoded in its colour
(16 bits in r and g), so the order of the feedback records is checked, not
assumed.

The context comes from EGL with no window system at all
(EGL_PLATFORM_SURFACELESS_MESA, falling back to the default display), bound
to EGL_OPENGL_API with no attributes, which on Mesa gives the compatibility
profile (fixed-function texgen included); it is made current with no
surface and draws into a framebuffer object.  ``LIBGL_ALWAYS_SOFTWARE`` is
set (unless already set) so the answers come from llvmpipe even on a machine
with a GPU.  One context is made per process, on first use, and cached.

Conventions
-----------
* Matrices are numpy's column-vector convention: eye = M @ [x, y, z, 1].
  GL wants column-major storage, so M.T is what is uploaded.
* Inputs go to GL as float32 (what GL uses); ``reference_sphere_map``
  computes the same formulas in float64 from the float32-rounded inputs, so
  the two differ only by Mesa's arithmetic.
* ``render_sphere_mapped`` returns an (H, W, 3) uint8 image with row 0 at the
  top (glReadPixels' rows are flipped).

Public API: ``available()``, ``context()``, ``sphere_map_texcoords()``,
``render_sphere_mapped()`` (bilinear, trilinear, anisotropic),
``max_anisotropy_limit()``, and the numpy references ``reference_sphere_map()``
and ``reflection_vectors()``.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import sys
import threading
from contextlib import contextmanager

import numpy as np

__all__ = [
    "MesaUnavailable",
    "MesaContext",
    "available",
    "context",
    "sphere_map_texcoords",
    "render_sphere_mapped",
    "max_anisotropy_limit",
    "reference_sphere_map",
    "reflection_vectors",
]

# EGL_MESA_platform_surfaceless; PyOpenGL 3.1.10 does not name it.
EGL_PLATFORM_SURFACELESS_MESA = 0x31DD

# GL 4.6 / EXT_texture_filter_anisotropic (PyOpenGL names them only in some versions).
GL_TEXTURE_MAX_ANISOTROPY = 0x84FE
GL_MAX_TEXTURE_MAX_ANISOTROPY = 0x84FF

# Floats per feedback record with GL_4D_COLOR_TEXTURE: token, xyzw, rgba, strq.
_RECORD = 13
# Vertices per feedback draw: the index is encoded in 16 bits of colour.
_CHUNK = 1 << 16


class MesaUnavailable(RuntimeError):
    """No Mesa OpenGL context could be made (the message says why)."""


def _prepare_environment() -> None:
    """Ask PyOpenGL for EGL and Mesa for surfaceless llvmpipe.

    Must happen before OpenGL is first imported; if another module already
    imported it for another platform, ``context()`` reports that.
    """
    if "OpenGL" not in sys.modules:
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    os.environ["EGL_PLATFORM"] = "surfaceless"
    os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")


# ---------------------------------------------------------------------------
# The context
# ---------------------------------------------------------------------------


class MesaContext:
    """One surfaceless EGL + desktop-GL compatibility context.

    Use ``with ctx.current():`` around GL calls; it takes a lock and makes
    the context current in the calling thread, releasing it afterwards, so
    the context can be used from any thread (one at a time).
    """

    def __init__(self) -> None:
        _prepare_environment()
        try:
            from OpenGL import EGL, GL  # noqa: F401
            import OpenGL.platform
        except Exception as exc:  # ImportError, or PyOpenGL failing to load libEGL
            raise MesaUnavailable(f"PyOpenGL/EGL could not be loaded: {exc!r}") from exc
        # Which platform class PyOpenGL picked says nothing reliable: 3.1.x
        # has an EGLPlatform, 4.x one LinuxPlatform for GLX and EGL alike.
        # What counts is what it can do, checked below: an EGL display
        # opens, a surfaceless context binds EGL_OPENGL_API, and the
        # renderer it reports is llvmpipe.
        self._platform = type(OpenGL.platform.PLATFORM).__name__
        self._EGL = EGL
        self._GL = GL
        self._lock = threading.RLock()
        self._depth = 0
        self.display = self._open_display()
        try:
            if not EGL.eglBindAPI(EGL.EGL_OPENGL_API):
                raise MesaUnavailable("eglBindAPI(EGL_OPENGL_API) failed")
            # No config (EGL_KHR_no_config_context), no attributes: Mesa then
            # gives its highest compatibility-profile version.
            ctx = EGL.eglCreateContext(self.display, None, EGL.EGL_NO_CONTEXT, None)
            if not ctx:
                raise MesaUnavailable(f"eglCreateContext failed: 0x{EGL.eglGetError():x}")
            self.egl_context = ctx
            with self.current():
                self.renderer = GL.glGetString(GL.GL_RENDERER).decode()
                self.version = GL.glGetString(GL.GL_VERSION).decode()
                self.vendor = GL.glGetString(GL.GL_VENDOR).decode()
                if "llvmpipe" not in self.renderer.lower():
                    raise MesaUnavailable(
                        f"the GL renderer is {self.renderer!r}, not Mesa's llvmpipe "
                        f"(PyOpenGL platform {self._platform}; LIBGL_ALWAYS_SOFTWARE="
                        f"{os.environ.get('LIBGL_ALWAYS_SOFTWARE')!r})"
                    )
                profile = GL.glGetIntegerv(GL.GL_CONTEXT_PROFILE_MASK)
                if int(profile) & GL.GL_CONTEXT_CORE_PROFILE_BIT:
                    raise MesaUnavailable(
                        f"got a core-profile context ({self.version}); texgen needs compatibility"
                    )
                self._setup_objects()
        except MesaUnavailable:
            self._terminate()
            raise
        except Exception as exc:
            self._terminate()
            raise MesaUnavailable(f"creating the GL context failed: {exc!r}") from exc
        self._fbo = None
        self._fbo_size = None
        self._kept_textures: dict = {}
        atexit.register(self.close)

    # -- EGL plumbing --------------------------------------------------------

    def _open_display(self):
        EGL = self._EGL
        errors = []
        candidates = []
        try:
            candidates.append(
                (
                    "surfaceless",
                    lambda: EGL.eglGetPlatformDisplayEXT(
                        EGL_PLATFORM_SURFACELESS_MESA, EGL.EGL_DEFAULT_DISPLAY, None
                    ),
                )
            )
        except AttributeError:
            pass
        candidates.append(("default", lambda: EGL.eglGetDisplay(EGL.EGL_DEFAULT_DISPLAY)))
        for name, get in candidates:
            try:
                disp = get()
                if not disp:
                    errors.append(f"{name}: no display")
                    continue
                major, minor = EGL.EGLint(), EGL.EGLint()
                if not EGL.eglInitialize(disp, ctypes.pointer(major), ctypes.pointer(minor)):
                    errors.append(f"{name}: eglInitialize failed")
                    continue
                self.egl_version = f"{major.value}.{minor.value}"
                self.display_kind = name
                return disp
            except Exception as exc:
                errors.append(f"{name}: {exc!r}")
        raise MesaUnavailable("no EGL display: " + "; ".join(errors))

    @contextmanager
    def current(self):
        """Make the context current in this thread for the ``with`` block."""
        EGL = self._EGL
        with self._lock:
            if self._depth == 0:
                if not EGL.eglMakeCurrent(
                    self.display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, self.egl_context
                ):
                    raise RuntimeError(f"eglMakeCurrent failed: 0x{EGL.eglGetError():x}")
            self._depth += 1
            try:
                yield self._GL
            finally:
                self._depth -= 1
                if self._depth == 0:
                    EGL.eglMakeCurrent(
                        self.display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT
                    )

    def _terminate(self) -> None:
        EGL = self._EGL
        try:
            EGL.eglMakeCurrent(
                self.display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT
            )
            if getattr(self, "egl_context", None):
                EGL.eglDestroyContext(self.display, self.egl_context)
            EGL.eglTerminate(self.display)
        except Exception:
            pass
        self.egl_context = None

    def close(self) -> None:
        if getattr(self, "egl_context", None) is not None:
            self._terminate()

    def describe(self) -> str:
        return f"{self.renderer} | OpenGL {self.version} | EGL {self.egl_version} ({self.display_kind})"

    # -- GL objects ----------------------------------------------------------

    def _setup_objects(self) -> None:
        GL = self._GL
        # A 1x1 texture: complete without mipmaps, so texgen runs.
        self._dummy_tex = GL.glGenTextures(1)
        GL.glBindTexture(GL.GL_TEXTURE_2D, self._dummy_tex)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_NEAREST)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_NEAREST)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexImage2D(
            GL.GL_TEXTURE_2D, 0, GL.GL_RGBA8, 1, 1, 0, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE,
            np.full(4, 255, np.uint8),
        )
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        self._fbo = None
        self._fbo_size = None

    def bind_framebuffer(self, width: int, height: int) -> None:
        """Bind an RGBA8 + depth24 FBO of the given size (made/resized lazily)."""
        GL = self._GL
        if self._fbo is None:
            self._fbo = GL.glGenFramebuffers(1)
            self._color_rb, self._depth_rb = GL.glGenRenderbuffers(2)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        if self._fbo_size != (width, height):
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._color_rb)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_RGBA8, width, height)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._depth_rb)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24, width, height)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, 0)
            GL.glFramebufferRenderbuffer(
                GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, self._color_rb
            )
            GL.glFramebufferRenderbuffer(
                GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, self._depth_rb
            )
            status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
            if status != GL.GL_FRAMEBUFFER_COMPLETE:
                raise RuntimeError(f"framebuffer incomplete: 0x{int(status):x}")
            self._fbo_size = (width, height)
        GL.glViewport(0, 0, width, height)

    def reset_fixed_function_state(self) -> None:
        """Put the state this module relies on back to GL's defaults."""
        GL = self._GL
        GL.glDisable(GL.GL_LIGHTING)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_BLEND)
        GL.glDisable(GL.GL_DITHER)
        for cap in (GL.GL_TEXTURE_GEN_S, GL.GL_TEXTURE_GEN_T, GL.GL_TEXTURE_GEN_R,
                    GL.GL_TEXTURE_GEN_Q):
            GL.glDisable(cap)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glMatrixMode(GL.GL_TEXTURE)
        GL.glLoadIdentity()
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadIdentity()
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadIdentity()
        GL.glColor4f(1.0, 1.0, 1.0, 1.0)
        GL.glTexCoord4f(0.0, 0.0, 0.0, 1.0)
        GL.glNormal3f(0.0, 0.0, 1.0)

    def enable_sphere_map(self) -> None:
        GL = self._GL
        GL.glEnable(GL.GL_NORMALIZE)
        for coord, cap in ((GL.GL_S, GL.GL_TEXTURE_GEN_S), (GL.GL_T, GL.GL_TEXTURE_GEN_T)):
            GL.glTexGeni(coord, GL.GL_TEXTURE_GEN_MODE, GL.GL_SPHERE_MAP)
            GL.glEnable(cap)

    def check_error(self, what: str) -> None:
        err = self._GL.glGetError()
        if err:
            raise RuntimeError(f"GL error 0x{int(err):x} after {what}")


_lock = threading.Lock()
_context: MesaContext | None = None
_failure: str | None = None


def context() -> MesaContext:
    """The process-wide Mesa context (made on first call); MesaUnavailable if it can't be."""
    global _context, _failure
    with _lock:
        if _context is not None:
            return _context
        if _failure is not None:
            raise MesaUnavailable(_failure)
        try:
            _context = MesaContext()
        except MesaUnavailable as exc:
            _failure = str(exc)
            raise
        except Exception as exc:  # anything odd from the driver stack
            _failure = f"unexpected error creating the Mesa context: {exc!r}"
            raise MesaUnavailable(_failure) from exc
        return _context


def available() -> tuple[bool, str]:
    """(True, renderer description) if a Mesa GL context can be made, else (False, why not)."""
    try:
        ctx = context()
    except MesaUnavailable as exc:
        return False, str(exc)
    return True, ctx.describe()


# ---------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------


def _as_modelview(modelview) -> np.ndarray:
    """The 4x4 modelview as GL will see it: float32-rounded, returned as float64."""
    if modelview is None:
        return np.eye(4)
    m = np.asarray(modelview, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"modelview must be 4x4, got shape {m.shape}")
    return m.astype(np.float32).astype(np.float64)


def _as_vectors(positions, normals):
    p = np.asarray(positions)
    n = np.asarray(normals)
    if p.shape[-1:] != (3,) or n.shape[-1:] != (3,):
        raise ValueError(f"positions and normals must be (..., 3), got {p.shape} and {n.shape}")
    shape = np.broadcast_shapes(p.shape, n.shape)
    p = np.ascontiguousarray(np.broadcast_to(p, shape).reshape(-1, 3), dtype=np.float32)
    n = np.ascontiguousarray(np.broadcast_to(n, shape).reshape(-1, 3), dtype=np.float32)
    return p, n, shape[:-1]


# ---------------------------------------------------------------------------
# Plain numpy float64 reference (the formulas of the GL spec)
# ---------------------------------------------------------------------------


def reflection_vectors(positions, normals, modelview=None):
    """Eye-space reflection r and m = 2|r + (0,0,1)| in float64, shape (..., 3) and (...).

    Inputs are rounded to float32 first (as GL receives them), then everything
    is float64: eye = M @ [p, 1]; u = eye.xyz / |eye.xyz|; n = normalise(
    inverse(M[:3, :3]).T @ normal); r = u - 2 (n . u) n.
    """
    p, n, lead = _as_vectors(positions, normals)
    m4 = _as_modelview(modelview)
    eye = p.astype(np.float64) @ m4[:3, :3].T + m4[:3, 3]
    normal_matrix = np.linalg.inv(m4[:3, :3]).T
    ne = n.astype(np.float64) @ normal_matrix.T
    with np.errstate(divide="ignore", invalid="ignore"):  # zero vectors give NaN
        u = eye / np.linalg.norm(eye, axis=-1, keepdims=True)
        ne = ne / np.linalg.norm(ne, axis=-1, keepdims=True)
        r = u - 2.0 * np.sum(ne * u, axis=-1, keepdims=True) * ne
        m = 2.0 * np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2 + (r[:, 2] + 1.0) ** 2)
    return r.reshape(lead + (3,)), m.reshape(lead)


def reference_sphere_map(positions, normals, modelview=None) -> np.ndarray:
    """GL_SPHERE_MAP (s, t) from the spec's formulas in float64, shape (..., 2).

    Where m = 0 (r = (0, 0, -1)) the result is NaN, like Mesa's.
    """
    r, m = reflection_vectors(positions, normals, modelview)
    with np.errstate(divide="ignore", invalid="ignore"):
        return r[..., :2] / m[..., None] + 0.5


# ---------------------------------------------------------------------------
# Mesa's answers
# ---------------------------------------------------------------------------


def sphere_map_texcoords(positions, normals, modelview=None, *, return_strq=False) -> np.ndarray:
    """Mesa's GL_SPHERE_MAP texture coordinates for each vertex, float32 (..., 2).

    ``positions`` and ``normals`` are (..., 3) (broadcast against each other)
    and go to GL as float32; ``modelview`` is a 4x4 in numpy's column-vector
    convention (eye = M @ [x, y, z, 1]), default identity.  GL_NORMALIZE is
    on.  With ``return_strq`` the full (..., 4) s, t, r, q from feedback.

    The eye-space positions must have w > 0 (any affine modelview) and be
    finite; a vertex at the eye itself has no direction and gives NaN in Mesa.
    """
    p, n, lead = _as_vectors(positions, normals)
    m4 = _as_modelview(modelview)
    count = p.shape[0]
    out = np.empty((count, 4), np.float32)
    if count == 0:
        return out.reshape(lead + (4,))[..., : 4 if return_strq else 2]

    # Eye coordinates in float64, only to choose a projection that keeps every
    # point inside the clip volume: clip = (x/S, y/S, z/S, w).
    eye = np.c_[p.astype(np.float64), np.ones(count)] @ m4.T
    if not np.all(np.isfinite(eye)):
        raise ValueError("non-finite eye-space position")
    if np.any(eye[:, 3] <= 0):
        raise ValueError("eye-space w must be positive (use an affine modelview)")
    extent = np.max(np.abs(eye[:, :3]) / eye[:, 3:4])
    scale = 1.0 / (2.0 * extent) if extent > 0 else 1.0
    projection = np.diag([scale, scale, scale, 1.0]).astype(np.float32)

    ctx = context()
    with ctx.current() as GL:
        from OpenGL.raw.GL.VERSION import GL_1_0 as raw

        ctx.bind_framebuffer(16, 16)
        ctx.reset_fixed_function_state()
        GL.glBindTexture(GL.GL_TEXTURE_2D, ctx._dummy_tex)
        GL.glEnable(GL.GL_TEXTURE_2D)
        ctx.enable_sphere_map()
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadMatrixf(np.ascontiguousarray(projection.T))
        GL.glMatrixMode(GL.GL_MODELVIEW)
        # numpy column-vector matrix -> GL column-major storage: upload M.T row-major.
        GL.glLoadMatrixf(np.ascontiguousarray(m4.T, dtype=np.float32))

        GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
        GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
        GL.glEnableClientState(GL.GL_COLOR_ARRAY)
        feedback = np.zeros(_RECORD * _CHUNK + 16, np.float32)
        feedback_ptr = feedback.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
        index = np.arange(_CHUNK, dtype=np.uint32)
        colours = np.empty((_CHUNK, 4), np.uint8)
        colours[:, 0] = index & 0xFF
        colours[:, 1] = index >> 8
        colours[:, 2] = 0
        colours[:, 3] = 255
        try:
            for start in range(0, count, _CHUNK):
                stop = min(start + _CHUNK, count)
                k = stop - start
                pc = p[start:stop]
                nc = n[start:stop]
                GL.glVertexPointer(3, GL.GL_FLOAT, 0, pc)
                GL.glNormalPointer(GL.GL_FLOAT, 0, nc)
                GL.glColorPointer(4, GL.GL_UNSIGNED_BYTE, 0, colours)
                raw.glFeedbackBuffer(feedback.size, GL.GL_4D_COLOR_TEXTURE, feedback_ptr)
                raw.glRenderMode(GL.GL_FEEDBACK)
                GL.glDrawArrays(GL.GL_POINTS, 0, k)
                used = raw.glRenderMode(GL.GL_RENDER)
                ctx.check_error("feedback draw")
                if used < 0:
                    raise RuntimeError("feedback buffer overflowed")
                rec = feedback[:used].reshape(-1, _RECORD)
                if rec.shape[0] != k or np.any(rec[:, 0] != GL.GL_POINT_TOKEN):
                    raise RuntimeError(
                        f"feedback returned {rec.shape[0]} records for {k} points "
                        "(some were clipped or the stream is not all points)"
                    )
                got = np.rint(rec[:, 5] * 255.0).astype(np.int64) + 256 * np.rint(
                    rec[:, 6] * 255.0
                ).astype(np.int64)
                if not np.array_equal(got, np.arange(k)):
                    raise RuntimeError("feedback records came back out of order")
                out[start:stop] = rec[:, 9:13]
        finally:
            GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
            GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
            GL.glDisableClientState(GL.GL_COLOR_ARRAY)
            GL.glDisable(GL.GL_TEXTURE_2D)
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
    out = out.reshape(lead + (4,))
    return out if return_strq else out[..., :2]


def _upload_texture(ctx, GL, env, filter, max_anisotropy) -> None:
    """Fill the bound texture with ``env`` and set its filters (``render_sphere_mapped``'s)."""
    GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
    GL.glTexImage2D(
        GL.GL_TEXTURE_2D, 0, GL.GL_RGB8, env.shape[1], env.shape[0], 0,
        GL.GL_RGB, GL.GL_UNSIGNED_BYTE, env,
    )
    if filter == "trilinear":
        GL.glGenerateMipmap(GL.GL_TEXTURE_2D)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_LINEAR)
    else:
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_LINEAR)
    if max_anisotropy > 1.0:
        GL.glTexParameterf(GL.GL_TEXTURE_2D, GL_TEXTURE_MAX_ANISOTROPY, max_anisotropy)
    ctx.check_error("texture filter state")
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_S, GL.GL_CLAMP_TO_EDGE)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_T, GL.GL_CLAMP_TO_EDGE)


def render_sphere_mapped(
    vertices,
    normals,
    triangles,
    envmap_rgb_uint8,
    modelview,
    projection,
    size,
    *,
    envmap_origin: str = "top",
    background=(0, 0, 0),
    filter: str = "bilinear",
    max_anisotropy: float = 1.0,
    keep_texture: bool = False,
    texture_key=None,
) -> np.ndarray:
    """Render a sphere-mapped triangle mesh with Mesa into an FBO; (H, W, 3) uint8, row 0 on top.

    * ``vertices``, ``normals``: (V, 3); ``triangles``: (T, 3) vertex indices.
    * ``envmap_rgb_uint8``: (h, w, 3) uint8 sphere map.  With
      ``envmap_origin="top"`` (default) its row 0 is the top of the image,
      i.e. t = 1 (reflections pointing up, +y in eye space); with
      ``"bottom"`` row 0 is t = 0, as glTexImage2D takes rows.
    * ``modelview``, ``projection``: 4x4, numpy column-vector convention.
    * ``size``: (width, height) or one int for a square image.

    * ``filter``: ``"bilinear"`` (GL_LINEAR min and mag filters, no
      mipmaps) or ``"trilinear"`` (``glGenerateMipmap`` after
      ``glTexImage2D``, GL_LINEAR_MIPMAP_LINEAR min filter, GL_LINEAR mag).
    * ``max_anisotropy``: GL_TEXTURE_MAX_ANISOTROPY (0x84FE, core in GL 4.6,
      EXT_texture_filter_anisotropic before), 1 (off) to
      ``max_anisotropy_limit()`` (16 on llvmpipe).
    * ``keep_texture``: keep the texture object (with its mip levels) in the
      context, keyed by the map's bytes and the filter, and reuse it on the
      next call with the same map, as a GL program that uploads once does
      (the last eight are kept). Default: upload, and delete it afterwards.
      ``texture_key``, if given, names the map's contents instead of a hash
      of its bytes (hashing a 2048² map takes longer than drawing with it);
      the caller promises that the same key means the same map.

    State: per-vertex GL_SPHERE_MAP texgen with GL_NORMALIZE, GL_REPLACE,
    the filters above, GL_CLAMP_TO_EDGE, depth test GL_LESS (cleared to 1),
    no culling, no lighting, no blending, no multisampling, background
    cleared to ``background``.
    """
    if filter not in ("bilinear", "trilinear"):
        raise ValueError(f"filter must be 'bilinear' or 'trilinear', got {filter!r}")
    max_anisotropy = float(max_anisotropy)
    if not max_anisotropy >= 1.0:
        raise ValueError(f"max_anisotropy must be at least 1, got {max_anisotropy}")
    width, height = (size, size) if np.isscalar(size) else (int(size[0]), int(size[1]))
    v = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
    n = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
    if v.shape != n.shape:
        raise ValueError(f"vertices {v.shape} and normals {n.shape} differ")
    tri = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
    if tri.size and tri.max() >= v.shape[0]:
        raise ValueError("triangle index out of range")
    env = np.asarray(envmap_rgb_uint8)
    if env.ndim != 3 or env.shape[2] != 3 or env.dtype != np.uint8:
        raise ValueError("envmap must be an (h, w, 3) uint8 array")
    if envmap_origin == "top":
        env = env[::-1]
    elif envmap_origin != "bottom":
        raise ValueError("envmap_origin must be 'top' or 'bottom'")
    env = np.ascontiguousarray(env)
    mv = _as_modelview(modelview)
    pr = np.asarray(projection, dtype=np.float64)
    if pr.shape != (4, 4):
        raise ValueError("projection must be 4x4")

    ctx = context()
    with ctx.current() as GL:
        from OpenGL.raw.GL.VERSION import GL_1_0 as raw

        ctx.bind_framebuffer(width, height)
        ctx.reset_fixed_function_state()
        key = None
        if keep_texture:
            name = hashlib.blake2b(env.tobytes(), digest_size=16).digest() if texture_key is None else texture_key
            key = (name, env.shape, filter, max_anisotropy)
        kept = ctx._kept_textures.get(key) if key is not None else None
        tex = GL.glGenTextures(1) if kept is None else kept
        try:
            GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
            if kept is None:
                _upload_texture(ctx, GL, env, filter, max_anisotropy)
                if key is not None:
                    while len(ctx._kept_textures) >= 8:
                        GL.glDeleteTextures([ctx._kept_textures.pop(next(iter(ctx._kept_textures)))])
                    ctx._kept_textures[key] = tex
            GL.glTexEnvi(GL.GL_TEXTURE_ENV, GL.GL_TEXTURE_ENV_MODE, GL.GL_REPLACE)
            GL.glEnable(GL.GL_TEXTURE_2D)
            ctx.enable_sphere_map()
            GL.glEnable(GL.GL_DEPTH_TEST)
            GL.glDepthFunc(GL.GL_LESS)
            GL.glDepthMask(GL.GL_TRUE)
            GL.glDisable(GL.GL_MULTISAMPLE)
            GL.glShadeModel(GL.GL_SMOOTH)
            GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
            GL.glClearColor(*(c / 255.0 for c in background), 1.0)
            GL.glClearDepth(1.0)
            GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
            GL.glMatrixMode(GL.GL_PROJECTION)
            GL.glLoadMatrixf(np.ascontiguousarray(pr.T, dtype=np.float32))
            GL.glMatrixMode(GL.GL_MODELVIEW)
            GL.glLoadMatrixf(np.ascontiguousarray(mv.T, dtype=np.float32))
            if tri.size:
                GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
                GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
                try:
                    GL.glVertexPointer(3, GL.GL_FLOAT, 0, v)
                    GL.glNormalPointer(GL.GL_FLOAT, 0, n)
                    GL.glDrawElements(GL.GL_TRIANGLES, tri.size, GL.GL_UNSIGNED_INT, tri)
                finally:
                    GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
                    GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
            GL.glFinish()
            ctx.check_error("render")
            pixels = np.empty((height, width, 3), np.uint8)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            raw.glReadPixels(
                0, 0, width, height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE,
                pixels.ctypes.data_as(ctypes.c_void_p),
            )
            ctx.check_error("glReadPixels")
        finally:
            GL.glDisable(GL.GL_TEXTURE_2D)
            GL.glDisable(GL.GL_DEPTH_TEST)
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
            if ctx._kept_textures.get(key) != tex:  # not kept (or its upload failed)
                GL.glDeleteTextures([tex])
    return pixels[::-1].copy()


def max_anisotropy_limit() -> float:
    """GL_MAX_TEXTURE_MAX_ANISOTROPY of the context (the largest ``max_anisotropy`` it takes)."""
    ctx = context()
    with ctx.current() as GL:
        return float(GL.glGetFloatv(GL_MAX_TEXTURE_MAX_ANISOTROPY))


if __name__ == "__main__":  # quick look: python tests/mesa_gl.py
    ok, why = available()
    print("available:", ok, "-", why)
    if ok:
        print("singular vertex (0,0,-1), normal (1,0,0):",
              sphere_map_texcoords([[0, 0, -1]], [[1, 0, 0]]))
