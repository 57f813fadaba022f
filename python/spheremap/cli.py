"""The ``spheremap`` command: render, convert environment maps, turntables, benchmarks.

    spheremap render                     # the built-in scene -> spheremap.png
    spheremap render --mesh bunny.obj --env studio.hdr --size 800x600 -o bunny.png
    spheremap envmap panorama.jpg sphere.png
    spheremap turntable -o knot.gif
    spheremap bench --quick

Every failure the user can cause (a missing file, an unreadable image, a bad
option value, a missing optional package) is reported as one line,
``spheremap <command>: error: ...``, with exit status 2 for bad usage and 1
for everything else; never a traceback (set ``SPHEREMAP_DEBUG=1`` to get one).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, NoReturn, Optional, Sequence, Tuple, Union

from . import _core

import numpy as np

__all__ = ["main"]

_MESHES = ("knot", "sphere", "torus")
# The rasterizer's limits (rust/src/raster/mod.rs: MAX_SIDE, MAX_SAMPLES), in samples, as the core exports them.
_MAX_SIDE = _core.MAX_SIDE
_MAX_SAMPLES = _core.MAX_SAMPLES
_ENV_KINDS = ("auto", "equirect", "sphere", "cube")


class UsageError(Exception):
    """A bad option value found after parsing: reported like argparse's errors, exit status 2."""


class _Parser(argparse.ArgumentParser):
    _argv: Sequence[str] = ()

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        _Parser._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}{_dash_hint(message, _Parser._argv)} (see {self.prog} --help)\n")


def _dash_hint(message: str, argv: Sequence[str]) -> str:
    """For 'argument --size: expected one argument' when the value given starts with '-' (argparse took it
    for an option): how to write it."""
    import re

    match = re.match(r"argument (--[\w-]+)(?:/-\w)?: expected one argument", message) or re.match(
        r"argument -\w/(--[\w-]+): expected one argument", message)
    if not match:
        return ""
    option = match.group(1)
    for k, word in enumerate(argv[:-1]):
        if word == option and argv[k + 1].startswith("-"):
            value = argv[k + 1]
            hint = f"; a value that starts with '-' is written {option}={value}"
            if option == "--size":
                hint += " (and a size must be positive)"
            return hint
    return ""


# ---------------------------------------------------------------------------
# Option values


def _floats(text: str, count: int, name: str) -> Tuple[float, ...]:
    parts = text.replace(",", " ").split()
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{name} must be {count} numbers separated by commas, got {text!r}")
    return values


def _vec3(name: str):
    def parse(text: str) -> Tuple[float, ...]:
        return _floats(text, 3, name)

    parse.__name__ = name
    return parse


def _size(text: str) -> Tuple[int, int]:
    parts = text.lower().split("x")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        values = []
    if len(values) == 1:
        values = values * 2
    if len(values) == 2 and min(values) <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive: N or WxH with each in 1..{_MAX_SIDE}, got {text!r}")
    if len(values) != 2 or not all(1 <= v <= _MAX_SIDE for v in values):
        raise argparse.ArgumentTypeError(f"size must be N or WxH with each in 1..{_MAX_SIDE}, got {text!r}")
    if values[0] * values[1] > _MAX_SAMPLES:
        raise argparse.ArgumentTypeError(f"size {values[0]}x{values[1]} has more than {_MAX_SAMPLES} pixels, "
                                         "the rasterizer's limit")
    return values[0], values[1]


def _int_range(low: int, high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in {low}..{high}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _refine_option(text: str) -> Union[str, int]:
    from .render import MAX_REFINE_LEVEL

    if text == "auto":
        return text
    try:
        level = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"refine must be 'auto' or a level 1..{MAX_REFINE_LEVEL}, got {text!r}") from None
    if not 1 <= level <= MAX_REFINE_LEVEL:
        raise argparse.ArgumentTypeError(f"refine level must be in 1..{MAX_REFINE_LEVEL}, got {level}")
    return level


def _colour(text: str) -> Tuple[int, int, int]:
    if text.startswith("#") and len(text) == 7:
        try:
            return tuple(int(text[k:k + 2], 16) for k in (1, 3, 5))  # type: ignore[return-value]
        except ValueError:
            pass
    values = _floats(text, 3, "background") if not text.startswith("#") else ()
    if len(values) != 3 or not all(0 <= v <= 255 for v in values):
        raise argparse.ArgumentTypeError(f"background must be R,G,B in 0..255 or #rrggbb, got {text!r}")
    # Written with a decimal point or exponent, a number is a float, as in the API: there 0.5,0.5,0.5 is
    # refused as a colour in [0, 1] (which would round to black), and so it is here, with the same hint.
    parts = text.replace(",", " ").split()
    typed = [v if any(c in p.lower() for c in ".en") else int(v) for p, v in zip(parts, values)]
    from ._arrays import colour255

    try:
        return colour255("--background", typed)
    except ValueError:  # the API's rule; the hint in the command's own syntax
        scaled = ",".join(str(int(round(v * 255))) for v in values)
        raise _ColourError(f"--background {text} looks like a colour in [0, 1]; colours are 0..255 "
                           f"(or #rrggbb): give --background {scaled}") from None


class _ColourError(argparse.ArgumentTypeError):
    """A colour that parses but is refused, with a message of its own to keep."""


# ---------------------------------------------------------------------------
# Building the scene from options


_DEFAULT_VIEW = (0.0, 0.9, 4.2)  # from the front and a little above, as the default scene
_BACKGROUNDS = "environment, R,G,B or #rrggbb"


def _background_option(text: str):
    if text.strip().lower() in ("environment", "env"):
        return "environment"
    try:
        return _colour(text)
    except _ColourError:
        raise
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"background must be {_BACKGROUNDS}, got {text!r}") from None


def _add_scene_options(p: argparse.ArgumentParser, size: Tuple[int, int]) -> None:
    p.add_argument("mesh_file", nargs="?", metavar="MESH", help="the mesh, as --mesh (give one or the other)")
    g = p.add_argument_group("scene")
    g.add_argument("--mesh", default=None, metavar="FILE|knot|sphere|torus",
                   help="a mesh file (OBJ, PLY, STL, glTF/GLB, OFF) or a built-in mesh (default: knot). "
                        "A file is used in its own units, not rescaled")
    g.add_argument("--up-axis", choices=("y", "z"), default="y",
                   help="the file's up axis: y (glTF, OBJ from most tools) or z (Blender, CAD, many STL); "
                        "camera options stay in the file's coordinates (default: y)")
    g.add_argument("--rotate", type=_vec3("rotate"), metavar="RX,RY,RZ",
                   help="turn the model about its centre by these degrees about x, then y, then z "
                        "(--rotate=-90,0,0 when the first is negative)")
    g.add_argument("--crease-angle", type=_angle, default=45.0, metavar="DEGREES",
                   help="for a file without normals: edges sharper than this stay hard, the rest are "
                        "smoothed, like Blender's auto smooth (default: 45; 180 smooths all, 0 is faceted)")
    g.add_argument("--env", metavar="FILE[,FILE...]",
                   help="environment: an equirectangular panorama, a sphere map, a cube map as one 6:1 strip "
                        "or six files +x,-x,+y,-y,+z,-z (default: the built-in sky)")
    g.add_argument("--env-kind", choices=_ENV_KINDS, default="auto",
                   help="what --env is; auto: 2:1 panorama, 1:1 sphere map, 6:1 or six files cube (default: auto)")
    g.add_argument("--envmap-size", type=_int_range(8, 4096), default=512, metavar="N",
                   help="side of the sphere map made from a panorama or cube map (default: 512)")
    _add_tone_options(g, "the --env map's radiance (not the built-in sky's, which is clipped)")
    c = p.add_argument_group("camera", "Positions are in the mesh's own units and coordinates.")
    c.add_argument("--fit", action=argparse.BooleanOptionalAction, default=None,
                   help="frame the mesh's bounds: aim at their centre and stand back until they fill the view "
                        "(default: on unless --eye is given; with --eye, keeps its direction)")
    c.add_argument("--eye", type=_vec3("eye"), metavar="X,Y,Z",
                   help="camera position (default: framed, from the front and a little above)")
    c.add_argument("--target", type=_vec3("target"), metavar="X,Y,Z",
                   help="point looked at (default: the centre of the mesh's bounds)")
    c.add_argument("--up", type=_vec3("up"), metavar="X,Y,Z", help="up direction (default: the --up-axis)")
    c.add_argument("--fov", type=_positive_float, default=35.0, metavar="DEGREES",
                   help="vertical field of view (default: 35)")
    c.add_argument("--ortho", type=_positive_float, nargs="?", const=0.0, metavar="HEIGHT",
                   help="orthographic view this many units tall (no value: fitted), instead of perspective")
    r = p.add_argument_group("rendering")
    r.add_argument("--size", type=_size, default=size, metavar="WxH", help=f"image size (default: {size[0]}x{size[1]})")
    r.add_argument("--mode", choices=_core.MODES, default="vertex",
                   help="texture coordinates per vertex, as GL, or reflections per pixel (default: vertex)")
    r.add_argument("--mapping", choices=_core.MAPPINGS, default="sphere",
                   help="GL_SPHERE_MAP, or a cheaper fake: normal-only or matcap (default: sphere)")
    r.add_argument("--filter", choices=("bilinear", "nearest", "trilinear", "anisotropic"), default="bilinear",
                   help="texture filter (default: bilinear; docs/rendering.md compares them)")
    r.add_argument("--supersample", type=_int_range(1, _core.MAX_SUPERSAMPLE), metavar="K",
                   help="K x K samples per pixel (default: 2, or 1 where 2 would exceed the "
                        f"rasterizer's {_MAX_SIDE} samples a side or {_MAX_SAMPLES} in all)")
    r.add_argument("--background", type=_background_option, default=None, metavar="COLOUR",
                   help=f"what shows where no surface is: {_BACKGROUNDS} (default: environment, the world "
                        "the model reflects, as a viewer draws it; for a sphere-map --env that cannot show it, "
                        "the map's mean colour, with a note saying why)")
    r.add_argument("--refine", type=_refine_option, default=None, metavar="auto|N",
                   help="draw the mesh's curved refinement (PN triangles): 'auto' cuts edges to a few pixels "
                        f"on screen, N cuts every edge into N pieces (1..{_core.MAX_REFINE_LEVEL}); default: the mesh as it is")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _angle(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected degrees, got {text!r}") from None
    if not 0.0 <= value <= 180.0:
        raise argparse.ArgumentTypeError(f"must be in 0..180 degrees, got {text!r}")
    return value


def _split_files(text: str) -> List[str]:
    return [f.strip() for f in text.split(",") if f.strip()]


def _not_the_input(out: Path, inputs: Sequence[str]) -> None:
    # samefile compares device and inode: a symlink, a hard link or another spelling of the path all match
    for name in inputs:
        try:
            same = out.exists() and Path(name).exists() and os.path.samefile(out, name)
        except OSError:
            same = False
        if same:
            raise UsageError(f"the output {out} is the input {name} (the same file): give another output file")


def _load_env(args: argparse.Namespace):
    """An Environment (world-fixed) or a sphere-map array (eye-fixed), or None for the built-in sky."""
    from . import images
    from .envmap import Environment

    if args.env is None:
        return None
    files = _split_files(args.env)
    kind = args.env_kind
    if len(files) == 6:
        if kind not in ("auto", "cube"):
            raise UsageError(f"six --env files make a cube map, not --env-kind {kind}")
        return Environment.from_cube([_displayed(images.load_image(f), args, f) for f in files])
    if len(files) != 1:
        raise UsageError(f"--env takes one file or six (a cube map), got {len(files)}")
    image = _displayed(images.load_image(files[0]), args, files[0])
    kind = _map_kind(image, files[0], kind, "--env-kind")
    if kind == "equirect":
        return Environment.from_equirect(image)
    if kind == "cube":
        return Environment.from_cube(_split_strip(image, files[0]))
    return image


def _displayed(image: np.ndarray, args: argparse.Namespace, name: str = "the map") -> np.ndarray:
    """A map as the 8-bit texture the rasterizer reads, through --exposure and --tone.

    Until the rasterizer reads float texels, the map is tone-mapped before it
    is filtered (an HDR file's radiance through the curve, aces by default,
    into 8-bit sRGB), rather than clipped: a lamp keeps its shape instead of
    becoming a flat white area. An 8-bit map is decoded, exposed and clipped
    (unchanged at the default 0 stops); both are then filtered as 8-bit maps
    are today (encoded values, GL_RGB8).
    """
    from .color import srgb_to_linear, tonemap

    hdr = image.dtype.kind == "f"
    tone = args.tone if args.tone != "auto" else ("aces" if hdr else "clip")
    if not hdr and tone == "clip" and args.exposure == 0.0:
        return image
    if hdr:
        radiance = image
    else:
        radiance = np.concatenate([srgb_to_linear(image[..., :3]), image[..., 3:] / np.float32(255)], axis=2)
    try:
        return tonemap(radiance, exposure=args.exposure, tone=tone)
    except ValueError as exc:  # a NaN or negative radiance: say which file holds it
        raise ValueError(f"--env {name}: {exc}") from None


def _map_kind(image: np.ndarray, name: str, kind: str, option: str) -> str:
    """The kind of one map file: as given (checked against its shape), or told from its aspect."""
    h, w = image.shape[:2]
    if kind == "auto":
        if w == 2 * h:
            return "equirect"
        if w == h:
            return "sphere"
        if w == 6 * h or h == 6 * w:
            return "cube"
        raise UsageError(f"cannot tell what kind of map {name} is ({w}x{h}); give {option}")
    if kind == "sphere" and w != h:
        likely = ("a 2:1 panorama", "equirect") if w == 2 * h else (
            ("a cube-map strip", "cube") if w == 6 * h or h == 6 * w else None)
        hint = f"; it looks like {likely[0]}: {option} {likely[1]}" if likely else ""
        raise UsageError(f"{option} sphere needs a square sphere map, {name} is {w}x{h}{hint}")
    return kind


def _split_strip(image: np.ndarray, name: str) -> List[np.ndarray]:
    h, w = image.shape[:2]
    if w == 6 * h:
        return [image[:, k * h:(k + 1) * h] for k in range(6)]
    if h == 6 * w:
        return [image[k * w:(k + 1) * w] for k in range(6)]
    raise UsageError(f"a cube map in one file must be a 6:1 or 1:6 strip of faces +x,-x,+y,-y,+z,-z, {name} is {w}x{h}")


def _up_axes():
    from .mesh import UP_AXES  # the one table, shared with Mesh.load(up_axis=...)

    return UP_AXES


def _scene(args: argparse.Namespace, progress=None):
    """The Scene the options describe; camera options are read in the file's coordinates."""
    from . import builtin
    from .scene import Camera, Mesh, Scene, Transform

    default = builtin.default_scene()
    if args.mesh in _MESHES:
        makers: Dict[str, Callable[[], Mesh]] = {
            "knot": builtin.knot_mesh, "sphere": builtin.sphere_mesh, "torus": builtin.torus_mesh,
        }
        mesh = makers[args.mesh]()
        # The knot as the default scene turns it; the torus tipped towards the eye to show its hole.
        placed = {"knot": default.transform,
                  "torus": Transform.fit(mesh, 1.1).then(Transform.rotation(55, [1.0, 0.0, 0.0])),
                  "sphere": Transform()}[args.mesh]
    else:
        path = Path(args.mesh)
        if path.is_dir():
            raise IsADirectoryError(f"--mesh {args.mesh} is a folder, not a mesh file")
        if not path.exists():
            raise FileNotFoundError(f"no such mesh file: {args.mesh} (or give a built-in: {', '.join(_MESHES)})")
        mesh = Mesh.load(args.mesh, crease_angle=args.crease_angle)
        placed = Transform()
    if progress is not None:
        progress("mesh loaded")
    # file coordinates -> scene coordinates (y up); the camera options are turned the same way
    axes = np.eye(4)
    axes[:3, :3] = _up_axes()[args.up_axis]
    to_scene = Transform(axes)
    model = placed
    if args.rotate is not None:
        placed_points = _points_through(placed.matrix, mesh.vertices)
        middle = (placed_points.min(axis=0) + placed_points.max(axis=0)) / 2
        turn = Transform()
        for degrees, axis in zip(args.rotate, np.eye(3)):
            turn = turn.then(Transform.rotation(degrees, axis))
        model = model.then(Transform.translation(-middle)).then(turn).then(Transform.translation(middle))
    model = model.then(to_scene)
    world = _points_through(model.matrix, mesh.vertices)
    centre = (world.min(axis=0) + world.max(axis=0)) / 2
    radius = float(np.sqrt(((world - centre) ** 2).sum(axis=1).max()))

    def scene_point(p):
        return None if p is None else axes[:3, :3] @ np.asarray(p, dtype=np.float64)

    up = scene_point(args.up) if args.up is not None else np.array([0.0, 1.0, 0.0])
    target = scene_point(args.target)
    eye = scene_point(args.eye)
    fit = args.fit if args.fit is not None else args.eye is None
    aspect = args.size[0] / args.size[1]
    try:
        if fit:
            look_from = target if target is not None else centre
            direction = (eye - look_from) if eye is not None else np.array(_DEFAULT_VIEW)
            camera = Camera.framing(world, direction=direction, up=up, aspect=aspect, fovy=args.fov,
                                    orthographic=args.ortho is not None)
            if target is not None:  # aim where asked, from the framed distance
                distance = float(np.linalg.norm(camera.eye - camera.target))
                unit = direction / np.linalg.norm(direction)
                camera = Camera(target + unit * distance, target, up, fovy=args.fov,
                                orthographic=args.ortho is not None, height=camera.height)
        else:
            look_at = target if target is not None else centre
            if eye is None:
                eye = look_at + np.array(_DEFAULT_VIEW)
            camera = Camera(eye, look_at, up, fovy=args.fov, orthographic=args.ortho is not None,
                            height=2.0 * radius * 1.05)
        if args.ortho:
            camera.height = args.ortho
        # A turning model sweeps the sphere about the target through its farthest point.
        reach = radius + float(np.linalg.norm(centre - camera.target))
        camera.hug(camera.target, reach)
    except ValueError as exc:
        raise UsageError(f"bad camera: {exc}") from None
    return Scene(mesh, camera, model, envmap=_load_env(args), envmap_size=args.envmap_size)


def _points_through(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]


def _nothing_in_view(prog: str, args: argparse.Namespace, scene) -> None:
    """A warning on stderr when no triangle can reach the picture."""
    if scene.in_view(args.size):
        return
    axes = _up_axes()[args.up_axis]
    in_file = _points_through(scene.transform.matrix, scene.mesh.vertices) @ axes  # scene -> file: R.T
    lo, hi = in_file.min(axis=0), in_file.max(axis=0)

    def file_point(p):
        return ",".join(f"{v:g}" for v in (axes.T @ p))

    bounds = " ".join(f"{a} {l:g}..{h:g}" for a, l, h in zip("xyz", lo, hi))
    lens = f"ortho {scene.camera.height:g} tall" if scene.camera.orthographic else f"fov {scene.camera.fovy:g}"
    print(f"{prog}: warning: nothing of the mesh is in view: its bounds are {bounds}; the camera is at "
          f"{file_point(scene.camera.eye)} looking at {file_point(scene.camera.target)} ({lens}, "
          f"near {scene.camera.near:g}, far {scene.camera.far:g}); leave out --eye to frame it (--fit)",
          file=sys.stderr)


def _supersample(args: argparse.Namespace) -> int:
    """--supersample as given (checked against the size), or 2 where that fits, else 1."""
    w, h = args.size

    def fits(k: int) -> bool:
        return w * k <= _MAX_SIDE and h * k <= _MAX_SIDE and w * h * k * k <= _MAX_SAMPLES

    if args.supersample is None:
        return 2 if fits(2) else 1
    if not fits(args.supersample):
        largest = max(k for k in range(1, 17) if fits(k) or k == 1)
        raise UsageError(f"--size {w}x{h} with --supersample {args.supersample} is {w * args.supersample}x"
                         f"{h * args.supersample} samples, beyond the rasterizer's {_MAX_SIDE} a side and "
                         f"{_MAX_SAMPLES} in all: give --supersample {largest} or less")
    return int(args.supersample)


def _render_options(args: argparse.Namespace) -> dict:
    return dict(mode=args.mode, mapping=args.mapping, filter=args.filter,
                background=args.background or "environment", supersample=_supersample(args), refine=args.refine)


# A picture behind the model whose texels are stretched over more pixels than this, radially, shows streaks.
_MAX_BACKGROUND_STRETCH = 8.0
# The corners outside a mirror-ball image's circle hold no world: constant along each ray from the centre (one
# flat colour, or the rim carried outwards), the median change within this (of 0..1). Measured: 0 for spheremap's
# own maps and a flat fill, 0.06 for a smooth 2-D gradient, 0.58 for noise.
_FLAT_CORNERS = 0.02


def _plain_background_reason(image: np.ndarray, camera, size: Tuple[int, int]) -> Optional[str]:
    """Why an eye-fixed sphere map cannot be drawn behind the model, or None when it can.

    The rule (README, "spheremap render"):

    - a mirror-ball image holds its world inside the inscribed circle; its
      corners, outside it, are one flat colour or the rim carried outwards
      (as spheremap makes them); a photograph or a cropped picture has
      other things there, and is not a sphere map of a world;
    - the picture behind the model is read from the map's rim: a view
      direction ``a`` from straight ahead reads the map at radius
      ``cos(a / 2)``, so a 35-degree view of a 512 map reads its outer 6
      texels, each stretched radially over some 60 pixels, in streaks. Over
      :data:`_MAX_BACKGROUND_STRETCH` pixels a texel, the rim holds no usable
      world for this view (a wide field of view on a large map can pass).
    """
    h, w = image.shape[:2]
    values = image[..., :3].astype(np.float32) / (255.0 if image.dtype == np.uint8 else 1.0)
    x = (np.arange(w) + 0.5) * (2.0 / w) - 1.0
    y = 1.0 - (np.arange(h) + 0.5) * (2.0 / h)
    r2 = x[None, :] ** 2 + y[:, None] ** 2
    # Corner texels against the texels 15% farther out on the same ray from the centre: equal (a flat colour,
    # or the rim carried outwards) in all but a few, or the picture is not a mirror ball's.
    near = (r2 > 1.05 ** 2) & (r2 < 1.2 ** 2)
    yy, xx = np.nonzero(near)
    far_x = ((x[xx] * 1.15 + 1) / 2 * w).astype(int)
    far_y = ((1 - y[yy] * 1.15) / 2 * h).astype(int)
    inside = (far_x >= 0) & (far_x < w) & (far_y >= 0) & (far_y < h)
    if inside.any():
        change = np.abs(values[yy[inside], xx[inside]] - values[far_y[inside], far_x[inside]]).max(axis=1)
        if float(np.median(change)) > _FLAT_CORNERS:
            return ("it is not a mirror-ball image (its corners, outside the ball, are neither one flat colour "
                    "nor its rim carried outwards)")
    width, height = size
    if camera.orthographic:
        return "an orthographic view reads one texel of its rim for the whole picture"
    half = math.radians(camera.fovy) / 2
    widest = math.atan(math.tan(half) * math.hypot(1.0, width / height))  # a corner of the view
    ring = min(h, w) / 2 * (1.0 - math.cos(widest / 2))  # texels of the rim the view reads, radially
    stretch = math.hypot(width, height) / 2 / max(ring, 1e-9)
    if stretch > _MAX_BACKGROUND_STRETCH:
        return (f"the picture behind the model would be read from its outer {ring:.1f} texels, each stretched "
                f"over {stretch:.0f} pixels")
    return None


def _choose_background(prog: str, args: argparse.Namespace, scene) -> None:
    """--background left to its default with a sphere-map --env that cannot be drawn behind: a plain colour."""
    if args.background is not None or not isinstance(scene.envmap, np.ndarray):
        return
    why = _plain_background_reason(scene.envmap, scene.camera, args.size)
    if why is None:
        return
    image = scene.envmap
    inside = image[..., :3].reshape(-1, 3)[_disk_mask(image).reshape(-1)]
    mean = inside.astype(np.float64).mean(axis=0) / (255.0 if image.dtype == np.uint8 else 1.0)
    args.background = tuple(int(round(c * 255)) for c in np.clip(mean, 0.0, 1.0))
    colour = ",".join(str(c) for c in args.background)
    print(f"{prog}: note: --env {args.env} is drawn as a sphere map, but {why}: the background is plain, "
          f"the map's mean colour ({colour}); give --background environment to draw it anyway", file=sys.stderr)


def _disk_mask(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    x = (np.arange(w) + 0.5) * (2.0 / w) - 1.0
    y = 1.0 - (np.arange(h) + 0.5) * (2.0 / h)
    return (x[None, :] ** 2 + y[:, None] ** 2) <= 1.0


def _check_output(path: str, suffixes: Sequence[str]) -> Path:
    out = Path(path)
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"output {path} must end in {' or '.join(suffixes)}")
    from .images import check_writable

    return check_writable(out)  # before any work: a long render must not fail at its last step


def _check_folder(path: str, option: str) -> Path:
    """A folder to write into, made later if missing: it is not a file, and the nearest existing one is writable."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{option} {path} is a file, not a folder")
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    from ._frames import probe_folder

    probe_folder(existing)
    return folder


# ---------------------------------------------------------------------------
# Commands


class _Progress:
    """A progress bar on stderr (tqdm), shown only on a terminal and without --quiet.

    ``update(n)`` advances by ``n`` of ``total`` steps; ``stage(text)`` names
    what is being done. Bars appear after half a second, so quick commands
    print nothing.
    """

    def __init__(self, total: float, label: str, args: argparse.Namespace, unit: str = "step") -> None:
        self.bar = None
        if getattr(args, "quiet", False) or not sys.stderr.isatty():
            return
        try:
            from tqdm import tqdm  # type: ignore[import-untyped]
        except ImportError:  # a broken install: the command still works, without a bar
            return
        try:
            width, height = os.get_terminal_size(sys.stderr.fileno())
        except (OSError, ValueError):
            width = height = 0
        # A terminal that reports no size (a bare pseudo-terminal, as `script -qec` makes, says 0x0) gets
        # 80 columns and 24 rows. Both must be given: tqdm takes the 0 rows for -1 and then draws nothing.
        sizing: Dict[str, object] = dict(dynamic_ncols=True) if width > 0 else dict(ncols=80)
        if height <= 0:
            sizing["nrows"] = 24
        self.bar = tqdm(total=total, desc=label, unit=unit, delay=0.5, leave=False, file=sys.stderr,
                        **sizing, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                        "[{elapsed}<{remaining}]{postfix}")

    def update(self, n: float = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def stage(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=True)

    def fraction(self, scale: float) -> Callable[[float], None]:
        """A callback taking the done share (0..1) of a part worth ``scale`` steps."""
        start = self.bar.n if self.bar is not None else 0.0

        def report(done: float) -> None:
            if self.bar is not None:
                self.bar.update(int(round(start + scale * done)) - self.bar.n)

        return report

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _cmd_render(args: argparse.Namespace) -> int:
    from . import images

    out = _check_output(args.output, (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"))
    _not_the_input(out, ([args.mesh] if args.mesh not in _MESHES else []) + _split_files(args.env or ""))
    options = _render_options(args)
    progress = _Progress(4, "render", args)
    try:
        progress.stage("reading the mesh and the environment")
        scene = _scene(args)  # reads and checks the input files first
        progress.update()
        _nothing_in_view("spheremap render", args, scene)
        _choose_background("spheremap render", args, scene)
        options = _render_options(args)
        start = time.perf_counter()
        progress.stage("the sphere map")
        scene.sphere_map()
        progress.update()
        progress.stage("drawing")
        image = scene.render(args.size, **options)
        progress.update()
        progress.stage("writing")
        images.save_image(out, image)
        progress.update()
    finally:
        progress.close()
    w, h = args.size
    print(f"wrote {out} ({w}x{h}, {scene.mesh.name or 'mesh'}, {len(scene.mesh)} vertices, "
          f"{args.mode} mode, {time.perf_counter() - start:.2f} s)")
    return 0


_FLOAT_OUTPUTS = (".hdr", ".exr")


def _tone_option(text: str) -> str:
    from .color import TONE_CURVES

    name = text.strip().lower()
    if name != "auto" and name not in TONE_CURVES:
        raise argparse.ArgumentTypeError(f"expected auto, {', '.join(TONE_CURVES)}, got {text!r}")
    return name


def _exposure_option(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected stops (a number), got {text!r}") from None
    if not (np.isfinite(value) and abs(value) <= 64):
        raise argparse.ArgumentTypeError(f"must be finite and within ±64 stops, got {text!r}")
    return value


def _add_tone_options(p: "argparse._ActionsContainer", what: str) -> None:
    # A parser or one of its argument groups (render's environment group).
    p.add_argument("--exposure", type=_exposure_option, default=0.0, metavar="STOPS",
                   help=f"for PNG/JPEG output: multiply {what} by 2^STOPS before the tone curve (default: 0)")
    p.add_argument("--tone", type=_tone_option, default="auto", metavar="CURVE",
                   help="for PNG/JPEG output: the tone curve, aces (Narkowicz's ACES filmic fit), reinhard "
                        "(x/(1+x)) or clip; auto: aces for HDR input (.hdr, .exr), clip for 8-bit input, whose "
                        "flat areas then keep their values (default: auto)")


def _read_map(name: str):
    """A map file and whether it is HDR (float, linear radiance) rather than 8-bit sRGB."""
    from . import images

    image = images.load_image(name)
    return image, image.dtype.kind == "f"


def _cmd_envmap(args: argparse.Namespace) -> int:
    from . import images
    from .color import tonemap
    from .envmap import Environment

    out = _check_output(args.output, (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp") + _FLOAT_OUTPUTS)
    files = _split_files(args.input)
    _not_the_input(out, files)
    kind = args.source
    # 8-bit files are sRGB-encoded: decoded to linear light before filtering, so
    # that every average is of light; HDR files (float) are linear radiance.
    if len(files) == 6:
        if kind not in ("auto", "cube"):
            raise UsageError(f"six input files make a cube map, not --from {kind}")
        kind = "cube"
        read = [_read_map(f) for f in files]
        hdr = any(h for _, h in read)
        env = Environment.from_cube([im for im, _ in read], colorspace="linear" if hdr else "srgb")
    elif len(files) == 1:
        image, hdr = _read_map(files[0])
        colorspace = "linear" if hdr else "srgb"
        kind = _map_kind(image, files[0], kind, "--from")
        if kind == "equirect":
            env = Environment.from_equirect(image, colorspace=colorspace)
        elif kind == "cube":
            env = Environment.from_cube(_split_strip(image, files[0]), colorspace=colorspace)
        else:
            env = Environment.from_sphere_map(image, colorspace=colorspace)
    else:
        raise UsageError(f"give one input file or six (a cube map), got {len(files)}")
    target = args.to or ("equirect" if kind == "sphere" else "sphere")
    size = args.size
    start = time.perf_counter()
    progress = _Progress(100, f"{kind} -> {target}", args, unit="%")
    try:
        report = progress.fraction(100)
        if target == "sphere":
            result = env.sphere_map(size or 512, samples=args.samples, progress=report)
        elif target == "equirect":
            result = env.equirect(size or 1024, samples=args.samples, progress=report)
        else:
            faces = env.cube(size or 256, samples=args.samples, progress=report)
            result = np.concatenate(list(faces), axis=1)  # a 6:1 strip, +x,-x,+y,-y,+z,-z
    finally:
        progress.close()
    if out.suffix.lower() in _FLOAT_OUTPUTS:
        images.save_image(out, result)  # linear radiance, no tone curve
    else:
        tone = args.tone if args.tone != "auto" else ("aces" if hdr else "clip")
        images.save_image(out, tonemap(result, exposure=args.exposure, tone=tone))
    h, w = result.shape[:2]
    print(f"wrote {out}: {kind} -> {target}, {w}x{h} ({time.perf_counter() - start:.2f} s)")
    return 0


def _turntable_views(args: argparse.Namespace, scene) -> Tuple[list, list]:
    """The camera and model transform of every frame."""
    from .scene import Transform

    base_camera, base_transform = scene.camera, scene.transform
    cameras, transforms = [], []
    for k in range(args.frames):
        degrees = 360.0 * k / args.frames
        if args.orbit:
            # The camera circles the target; a world-fixed environment is re-seen from each place.
            cameras.append(base_camera.orbited(degrees))
            transforms.append(base_transform)
        else:
            # The model turns about the up axis through the target; camera and environment stay.
            spin = Transform.translation(-base_camera.target).then(
                Transform.rotation(degrees, base_camera.up)).then(Transform.translation(base_camera.target))
            cameras.append(base_camera)
            transforms.append(base_transform.then(spin))
    return cameras, transforms


def _cmd_turntable(args: argparse.Namespace) -> int:
    from . import images

    out = _check_output(args.output, (".gif", ".mp4"))
    _not_the_input(out, ([args.mesh] if args.mesh not in _MESHES else []) + _split_files(args.env or ""))
    if out.suffix.lower() == ".mp4":
        images.check_mp4_support()
    if args.frames_dir is not None:
        _check_folder(args.frames_dir, "--frames-dir")
    if args.frames_dir is None:
        for flag, given in (("--workers", args.workers is not None), ("--scheduler", args.scheduler is not None),
                            ("--resume", args.resume)):
            if given:
                raise UsageError(f"{flag} needs --frames-dir DIR (the frames are rendered on a dask cluster)")
    fps = args.fps
    if out.suffix.lower() == ".gif":
        fps = images.gif_frame_rate(args.fps)
        if abs(fps - args.fps) > 1e-9:
            print(f"spheremap turntable: note: a GIF holds frame times in 1/100 s and players show at most "
                  f"50 frames a second: {args.fps:g} fps is written as {fps:g}", file=sys.stderr)
    options = _render_options(args)
    scene = _scene(args)
    _nothing_in_view("spheremap turntable", args, scene)
    _choose_background("spheremap turntable", args, scene)
    options = _render_options(args)
    cameras, transforms = _turntable_views(args, scene)
    progress = _Progress(args.frames, "turntable", args, unit="frame")
    try:
        if args.frames_dir is not None:
            from . import dask as sm_dask  # ModuleNotFoundError names the extra to install

            shown = [0]

            def finished(done: int, total: int) -> None:  # counts frames finished on the cluster
                progress.update(done - shown[0])
                shown[0] = done

            paths = sm_dask.render_frames(
                scene, cameras, args.frames_dir, client=args.scheduler, workers=args.workers,
                overwrite=not args.resume, transforms=transforms, progress=finished,
                size=args.size, **options,
            )
            frames = [images.load_image(p) for p in paths]
        else:
            frames = []
            for camera, transform in zip(cameras, transforms):
                scene.camera, scene.transform = camera, transform
                frames.append(scene.render(args.size, **options))
                progress.update()
    finally:
        progress.close()
    images.save_animation(out, frames, fps=fps)
    where = f", frames in {args.frames_dir}" if args.frames_dir is not None else ""
    print(f"wrote {out} ({args.frames} frames at {fps:g} fps, {'orbit' if args.orbit else 'turntable'}{where})")
    return 0


def _checkout(path: str) -> Path:
    """The checkout named by --repo: a folder with benches/ (its scripts are run by path, as its own)."""
    root = Path(path)
    if not (root / "benches" / "bench_texcoords.py").is_file():
        raise FileNotFoundError(f"--repo {path} is not a checkout of the spheremap repository (no benches/ there)")
    return root


# What each table needs besides the package: a script of a checkout (None: it ships with the package).
_BENCHES = {"package": None, "kernel": "bench_texcoords.py", "render": "bench_render.py", "scene": "bench_scene.py",
            "envmap": "bench_envmap.py"}
# Not part of the default set (it reruns the kernel table): `spheremap bench --pareto`.
_PARETO = {"pareto": "bench_pareto.py"}
# The exit status of a checkout's bench script that cannot run here for want of a peer (Mesa, say), after one
# line "skipped: why" on stdout: benches/harness.py's SKIPPED (EX_TEMPFAIL). The script finds that out itself;
# the package never imports the checkout's code.
_SKIPPED = 75


def _missing_module(name: str) -> Optional[str]:
    """Why a table cannot run in this interpreter (one line), or None: a Python module it needs is absent."""
    import importlib.util

    if name == "pareto" and importlib.util.find_spec("matplotlib") is None:
        return "needs matplotlib (pip install matplotlib, or '.[bench]' from the clone)"
    if name == "render" and importlib.util.find_spec("OpenGL") is None:
        return "needs PyOpenGL and Mesa's EGL (pip install PyOpenGL; apt-get install libegl-mesa0 libgl1-mesa-dri)"
    return None


def _bench_out(args: argparse.Namespace) -> Path:
    """The folder --pareto writes pareto.png, .svg and .json into, checked before the run."""
    folder = Path(args.out) if args.out is not None else Path.cwd()
    if not folder.is_dir():
        raise FileNotFoundError(f"--out {folder} is not a folder (make it first)")
    from ._frames import probe_folder

    probe_folder(folder)
    return folder


def _cmd_bench(args: argparse.Namespace) -> int:
    root = _checkout(args.repo) if args.repo else None
    if args.pareto and args.only:
        raise UsageError("--pareto draws one picture of its own; it does not combine with --only")
    if args.out is not None and not args.pareto:
        raise UsageError("--out is where --pareto writes its picture; the tables go to stdout")
    asked = bool(args.only or args.pareto)  # a table asked for by name that cannot run is an error
    wanted = [w.strip() for w in (args.only or ",".join(_BENCHES)).split(",") if w.strip()]
    for name in wanted:
        if name not in _BENCHES:
            raise UsageError(f"--only takes a comma list of {', '.join(_BENCHES)}, got {name!r}")
    out_dir = None
    if args.pareto:
        wanted = list(_PARETO)
        out_dir = _bench_out(args)
    status = 0

    def cannot(name: str, why: str) -> None:
        nonlocal status
        if asked:
            print(f"spheremap bench: error: the {name} benchmark cannot run: {why}", file=sys.stderr)
            status = 1
        else:
            print(f"({name} benchmark skipped: {why})", flush=True)

    for number, name in enumerate(wanted, 1):
        script_name = {**_BENCHES, **_PARETO}[name]
        if script_name is None:  # ships with the package
            command = [sys.executable, "-m", "spheremap"] + (["--vertices", "200000"] if args.quick else [])
            where: Optional[Path] = None
        else:
            if root is None:
                cannot(name, f"it needs a checkout of the repository (benches/{script_name}): "
                             "give --repo DIR, a clone")
                continue
            script = root / "benches" / script_name
            if not script.is_file():
                cannot(name, f"benches/{script_name} is not in this checkout")
                continue
            why = _missing_module(name)
            if why:
                cannot(name, why)
                continue
            command = [sys.executable, str(script.resolve())] + (["--quick"] if args.quick else [])
            if out_dir is not None:
                command += ["--out", str((out_dir / "pareto").resolve())]
            where = root
        shown = " ".join([Path(command[0]).name] + command[1:])
        print(f"== {name} ({number}/{len(wanted)}): {shown}", flush=True)
        quiet = args.quiet or not sys.stderr.isatty()
        started = time.time()  # a file older than this was not written by this run
        done = subprocess.run(command, cwd=where, stdout=subprocess.PIPE, stderr=subprocess.PIPE if quiet else None,
                              text=True)
        if done.returncode == _SKIPPED:
            lines = [line for line in done.stdout.splitlines() if line.strip()]
            cannot(name, (lines[-1] if lines else "a peer it needs is missing").removeprefix("skipped: "))
            continue
        sys.stdout.write(done.stdout)
        sys.stdout.flush()
        if done.returncode != 0:
            if quiet and done.stderr:
                sys.stderr.write("\n".join(done.stderr.rstrip().splitlines()[-5:]) + "\n")
            print(f"spheremap bench: error: the {name} benchmark exited with status {done.returncode}", file=sys.stderr)
            status = 1
        elif out_dir is not None:
            files = [out_dir / f"pareto{suffix}" for suffix in (".png", ".svg", ".json")]
            missing = [f.name for f in files if not (f.is_file() and f.stat().st_mtime >= started - 1.0)]
            if missing:
                print(f"spheremap bench: error: the {name} benchmark wrote no {', '.join(missing)} in {out_dir}",
                      file=sys.stderr)
                status = 1
            else:
                print(f"wrote {', '.join(str(f) for f in files)}")
    return status


# ---------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="spheremap", description="Sphere-mapped rendering on the CPU: scenes, environment maps, benchmarks.")
    parser.add_argument("--version", action="version", version=f"spheremap {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("render", help="render a scene to an image (no arguments: the built-in scene)",
                       description="Render a sphere-mapped mesh to an image. With no arguments: the built-in "
                                   "trefoil knot in the built-in sky, written to spheremap.png.")
    _add_scene_options(p, (512, 512))
    p.add_argument("-o", "--output", default="spheremap.png", metavar="FILE", help="image to write (default: spheremap.png)")
    p.set_defaults(run=_cmd_render)

    p = sub.add_parser("envmap", help="convert between panoramas, cube maps and sphere maps",
                       description="Convert an environment map: equirectangular panorama, cube map (six files "
                                   "+x,-x,+y,-y,+z,-z, or one 6:1 strip) or sphere map, to another kind. Filtered.")
    p.add_argument("input", metavar="INPUT", help="the map, or six comma-separated cube faces")
    p.add_argument("output", metavar="OUTPUT",
                   help="the file to write: .hdr or .exr get the linear radiance, .png, .jpg and the rest "
                        "the picture through --exposure and --tone; a cube map is a 6:1 strip")
    p.add_argument("--from", dest="source", choices=_ENV_KINDS, default="auto",
                   help="what INPUT is (default: auto, from its aspect ratio)")
    p.add_argument("--to", choices=_core.ENVMAP_TARGETS,
                   help="what to make (default: sphere, or equirect from a sphere map)")
    p.add_argument("--size", type=_int_range(2, _core.ENVMAP_MAX_SIZE), metavar="N",
                   help="output size: sphere-map side (512), panorama width (1024), cube face (256)")
    p.add_argument("--samples", type=_int_range(1, _core.ENVMAP_MAX_SAMPLES), default=4, metavar="K",
                   help="samples per output texel side (default: 4)")
    _add_tone_options(p, "the map's radiance")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_envmap)

    p = sub.add_parser("turntable", help="render a turning model or an orbit to an animated GIF or MP4",
                       description="Render frames of the model turning on the spot (or, with --orbit, of the "
                                   "camera circling it) into an animated GIF, or an MP4 with imageio-ffmpeg.")
    _add_scene_options(p, (256, 256))
    p.add_argument("--frames", type=_int_range(1, 3600), default=36, metavar="N", help="frames (default: 36)")
    p.add_argument("--fps", type=_positive_float, default=20.0,
                   help="frames per second (default: 20; a GIF holds 100/N, at most 50)")
    p.add_argument("--orbit", action="store_true", help="move the camera around the model instead of turning it")
    d = p.add_argument_group("dask (needs spheremap[dask])")
    d.add_argument("--frames-dir", metavar="DIR",
                   help="render the frames on a dask cluster as numbered PNGs in DIR, then assemble them")
    where = d.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_int_range(1, 1024), metavar="N",
                       help="worker processes of the local cluster started for it (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="use the running dask cluster at ADDRESS instead")
    d.add_argument("--resume", action="store_true",
                   help="keep the complete frames already in DIR and render only the missing or partial ones")
    p.add_argument("-o", "--output", default="turntable.gif", metavar="FILE",
                   help="animation to write, .gif or .mp4 (default: turntable.gif)")
    p.set_defaults(run=_cmd_turntable)

    p = sub.add_parser("bench", help="run the benchmarks and print their tables",
                       description="Run the package's own benchmark (python -m spheremap) and, with --repo "
                                   "CLONE, the kernel (benches/bench_texcoords.py), rasterizer against Mesa "
                                   "(bench_render.py), scene-cache (bench_scene.py) and environment-map "
                                   "against FFmpeg (bench_envmap.py) benchmarks. A table "
                                   "of the default set that needs a checkout or a missing peer (Mesa, numba, gcc) "
                                   "is skipped with one line saying why; one asked for by --only or --pareto "
                                   "that cannot run is an error (exit status 1).")
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats, for a quick look")
    p.add_argument("--only", metavar="LIST", help=f"comma list of {', '.join(_BENCHES)} (default: all)")
    p.add_argument("--pareto", action="store_true",
                   help="instead: the speed-against-error picture (benches/bench_pareto.py, so it needs --repo, "
                        "and matplotlib): pareto.png, pareto.svg and pareto.json in --out")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="the folder --pareto writes into (default: the current folder; the repository's own "
                        "picture is refreshed only when asked: --out docs/images)")
    p.add_argument("--repo", metavar="DIR",
                   help="a clone of the repository: its benches/ scripts are run too, by path (without it, "
                        "only the package's own table)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="keep the benchmarks' progress lines off stderr (shown if one fails)")
    p.set_defaults(run=_cmd_bench)
    return parser


def _version() -> str:
    from . import __version__

    return __version__


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    prog = f"spheremap {args.command}"
    if hasattr(args, "mesh_file"):  # the mesh as a positional argument or --mesh, not both
        if args.mesh_file is not None and args.mesh is not None:
            parser.exit(2, f"{prog}: error: give the mesh once: {args.mesh_file} or --mesh {args.mesh}\n")
        args.mesh = args.mesh_file or args.mesh or "knot"
    try:
        return int(args.run(args))
    except UsageError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one line, never a traceback
        if os.environ.get("SPHEREMAP_DEBUG"):
            raise
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if not isinstance(exc, (OSError, ValueError, TypeError, NotImplementedError, IndexError, ImportError)):
            message = f"{type(exc).__name__}: {message} (set SPHEREMAP_DEBUG=1 for the traceback)"
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
