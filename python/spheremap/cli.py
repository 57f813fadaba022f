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
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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
    return tuple(int(round(v)) for v in values)  # type: ignore[return-value]


# ---------------------------------------------------------------------------
# Building the scene from options


_DEFAULT_VIEW = (0.0, 0.9, 4.2)  # from the front and a little above, as the default scene
_BACKGROUNDS = "environment, R,G,B or #rrggbb"


def _background_option(text: str):
    if text.strip().lower() in ("environment", "env"):
        return "environment"
    try:
        return _colour(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"background must be {_BACKGROUNDS}, got {text!r}") from None


def _add_scene_options(p: argparse.ArgumentParser, size: Tuple[int, int]) -> None:
    g = p.add_argument_group("scene")
    g.add_argument("--mesh", default="knot", metavar="FILE|knot|sphere|torus",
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
    r.add_argument("--filter", choices=("bilinear", "nearest"), default="bilinear", help="texture filter (default: bilinear)")
    r.add_argument("--supersample", type=_int_range(1, _core.MAX_SUPERSAMPLE), metavar="K",
                   help="K x K samples per pixel (default: 2, or 1 where 2 would exceed the "
                        f"rasterizer's {_MAX_SIDE} samples a side or {_MAX_SAMPLES} in all)")
    r.add_argument("--background", type=_background_option, default="environment", metavar="COLOUR",
                   help=f"what shows where no surface is: {_BACKGROUNDS} (default: environment, the world "
                        "the model reflects, as a viewer draws it)")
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
    for name in inputs:
        if Path(name).exists() and out.exists() and out.resolve() == Path(name).resolve():
            raise UsageError(f"the output {out} is the input {name}: give another output file")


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
        return Environment.from_cube([images.load_image(f) for f in files])
    if len(files) != 1:
        raise UsageError(f"--env takes one file or six (a cube map), got {len(files)}")
    image = images.load_image(files[0])
    kind = _map_kind(image, files[0], kind, "--env-kind")
    if kind == "equirect":
        return Environment.from_equirect(image)
    if kind == "cube":
        return Environment.from_cube(_split_strip(image, files[0]))
    if image.dtype.kind == "f":  # an HDR sphere map: GL clamps it on upload to an 8-bit texture
        image = np.clip(image, 0.0, 1.0)
    return image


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


# The file's axes into the scene's (y up): Blender's Z-up front (-y) faces the default camera (+z).
_UP_AXES = {"y": np.eye(3), "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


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
    axes[:3, :3] = _UP_AXES[args.up_axis]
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
    axes = _UP_AXES[args.up_axis]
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
                background=args.background, supersample=_supersample(args), refine=args.refine)


def _check_output(path: str, suffixes: Sequence[str]) -> Path:
    out = Path(path)
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"output {path} must end in {' or '.join(suffixes)}")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: no such folder {out.parent}")
    return out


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
            width = os.get_terminal_size(sys.stderr.fileno()).columns
        except (OSError, ValueError):
            width = 0
        # A terminal that reports no width (a bare pseudo-terminal) gets 80 columns.
        sizing = dict(dynamic_ncols=True) if width > 0 else dict(ncols=80)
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


def _cmd_envmap(args: argparse.Namespace) -> int:
    from . import images
    from .envmap import Environment

    out = _check_output(args.output, (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".hdr"))
    files = _split_files(args.input)
    _not_the_input(out, files)
    kind = args.source
    if len(files) == 6:
        if kind not in ("auto", "cube"):
            raise UsageError(f"six input files make a cube map, not --from {kind}")
        kind = "cube"
        env = Environment.from_cube([images.load_image(f) for f in files])
    elif len(files) == 1:
        image = images.load_image(files[0])
        kind = _map_kind(image, files[0], kind, "--from")
        if kind == "equirect":
            env = Environment.from_equirect(image)
        elif kind == "cube":
            env = Environment.from_cube(_split_strip(image, files[0]))
        else:
            env = Environment.from_sphere_map(image)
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
    images.save_image(out, result)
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


def _repository(path: Optional[str]) -> Optional[Path]:
    """The checkout whose benches/ to run: --repo (which must be one), else the package's or the current folder's."""
    if path:
        if not (Path(path) / "benches" / "bench_texcoords.py").is_file():
            raise FileNotFoundError(f"--repo {path} is not a checkout of the spheremap repository (no benches/ there)")
        return Path(path)
    for root in (Path(__file__).resolve().parents[2], Path.cwd()):
        if (root / "benches" / "bench_texcoords.py").is_file():
            return root
    return None


# What each table needs besides the package: a script of a checkout, and peers it cannot do without.
_BENCHES = {"package": None, "kernel": "bench_texcoords.py", "render": "bench_render.py", "scene": "bench_scene.py",
            "envmap": "bench_envmap.py"}
# Not part of the default set (it reruns the kernel table): `spheremap bench --pareto`.
_PARETO = {"pareto": "bench_pareto.py"}

_MESA_PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
try:
    import mesa_gl
    ok, why = mesa_gl.available()
except Exception as exc:
    ok, why = False, f"{type(exc).__name__}: {exc}"
print(why.strip().splitlines()[0] if why.strip() else "")
sys.exit(0 if ok else 3)
"""


def _missing_peer(name: str, root: Path) -> Optional[str]:
    """Why a table cannot run here (one line), or None."""
    import importlib.util

    if name == "pareto" and importlib.util.find_spec("matplotlib") is None:
        return "needs matplotlib (pip install matplotlib, or '.[bench]' from the clone)"
    if name == "render":
        if importlib.util.find_spec("OpenGL") is None:
            return "needs PyOpenGL and Mesa's EGL (pip install PyOpenGL; apt-get install libegl-mesa0 libgl1-mesa-dri)"
        probe = subprocess.run([sys.executable, "-c", _MESA_PROBE, str(root / "tests")],
                               capture_output=True, text=True, timeout=120)
        if probe.returncode != 0:
            return f"needs a Mesa OpenGL context: {probe.stdout.strip() or probe.stderr.strip()[-200:]}"
    return None


def _cmd_bench(args: argparse.Namespace) -> int:
    root = _repository(args.repo)
    if args.pareto and args.only:
        raise UsageError("--pareto draws one picture of its own; it does not combine with --only")
    wanted = [w.strip() for w in (args.only or ",".join(_BENCHES)).split(",") if w.strip()]
    for name in wanted:
        if name not in _BENCHES:
            raise UsageError(f"--only takes a comma list of {', '.join(_BENCHES)}, got {name!r}")
    if args.pareto:
        wanted = list(_PARETO)
    status = 0
    for number, name in enumerate(wanted, 1):
        script_name = {**_BENCHES, **_PARETO}[name]
        if script_name is None:  # ships with the package
            command = [sys.executable, "-m", "spheremap"] + (["--vertices", "200000"] if args.quick else [])
            where: Optional[Path] = None
        else:
            if root is None:
                print(f"({name} benchmark skipped: it needs a checkout of the spheremap repository "
                      f"(benches/{script_name}); run from a clone or give --repo)", flush=True)
                continue
            script = root / "benches" / script_name
            if not script.is_file():
                print(f"({name} benchmark skipped: benches/{script_name} is not in this checkout)", flush=True)
                continue
            why = _missing_peer(name, root)
            if why:
                print(f"({name} benchmark skipped: {why})", flush=True)
                continue
            command = [sys.executable, str(script)] + (["--quick"] if args.quick else [])
            where = root
        shown = " ".join([Path(command[0]).name] + command[1:])
        print(f"== {name} ({number}/{len(wanted)}): {shown}", flush=True)
        quiet = args.quiet or not sys.stderr.isatty()
        done = subprocess.run(command, cwd=where, stderr=subprocess.PIPE if quiet else None, text=True)
        if done.returncode != 0:
            if quiet and done.stderr:
                sys.stderr.write("\n".join(done.stderr.rstrip().splitlines()[-5:]) + "\n")
            print(f"spheremap bench: error: the {name} benchmark exited with status {done.returncode}", file=sys.stderr)
            status = 1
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
    p.add_argument("output", metavar="OUTPUT", help="the file to write (.png, .hdr, ...); a cube map is a 6:1 strip")
    p.add_argument("--from", dest="source", choices=_ENV_KINDS, default="auto",
                   help="what INPUT is (default: auto, from its aspect ratio)")
    p.add_argument("--to", choices=_core.ENVMAP_TARGETS,
                   help="what to make (default: sphere, or equirect from a sphere map)")
    p.add_argument("--size", type=_int_range(2, _core.ENVMAP_MAX_SIZE), metavar="N",
                   help="output size: sphere-map side (512), panorama width (1024), cube face (256)")
    p.add_argument("--samples", type=_int_range(1, _core.ENVMAP_MAX_SAMPLES), default=4, metavar="K",
                   help="samples per output texel side (default: 4)")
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
                       description="Run the package's own benchmark (python -m spheremap) and, from a checkout, "
                                   "the kernel (benches/bench_texcoords.py), rasterizer against Mesa "
                                   "(bench_render.py), scene-cache (bench_scene.py) and environment-map "
                                   "against FFmpeg (bench_envmap.py) benchmarks. A table "
                                   "that needs a checkout or a missing peer (Mesa, numba, gcc) is skipped with "
                                   "one line saying why.")
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats, for a quick look")
    p.add_argument("--only", metavar="LIST", help=f"comma list of {', '.join(_BENCHES)} (default: all)")
    p.add_argument("--pareto", action="store_true",
                   help="instead: the speed-against-error picture (benches/bench_pareto.py: PNG, SVG and JSON "
                        "in docs/images/pareto.*; needs matplotlib)")
    p.add_argument("--repo", metavar="DIR", help="the repository checkout (default: found from the package)")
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
