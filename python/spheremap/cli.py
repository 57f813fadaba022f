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

import numpy as np

__all__ = ["main"]

_MESHES = ("knot", "sphere", "torus")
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
    if len(values) != 2 or not all(1 <= v <= 16384 for v in values):
        raise argparse.ArgumentTypeError(f"size must be N or WxH with each in 1..16384, got {text!r}")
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


def _add_scene_options(p: argparse.ArgumentParser, size: Tuple[int, int]) -> None:
    g = p.add_argument_group("scene")
    g.add_argument("--mesh", default="knot", metavar="FILE|knot|sphere|torus",
                   help="a mesh file (OBJ, PLY, STL, glTF/GLB, OFF) or a built-in mesh (default: knot)")
    g.add_argument("--env", metavar="FILE[,FILE...]",
                   help="environment: an equirectangular panorama, a sphere map, a cube map as one 6:1 strip "
                        "or six files +x,-x,+y,-y,+z,-z (default: the built-in sky)")
    g.add_argument("--env-kind", choices=_ENV_KINDS, default="auto",
                   help="what --env is; auto: 2:1 panorama, 1:1 sphere map, 6:1 or six files cube (default: auto)")
    g.add_argument("--envmap-size", type=_int_range(8, 4096), default=512, metavar="N",
                   help="side of the sphere map made from a panorama or cube map (default: 512)")
    c = p.add_argument_group("camera")
    c.add_argument("--eye", type=_vec3("eye"), metavar="X,Y,Z", help="camera position (default: 0,0.9,3.6)")
    c.add_argument("--target", type=_vec3("target"), default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                   help="point looked at (default: 0,0,0)")
    c.add_argument("--up", type=_vec3("up"), default=(0.0, 1.0, 0.0), metavar="X,Y,Z", help="up direction (default: 0,1,0)")
    c.add_argument("--fov", type=_positive_float, default=35.0, metavar="DEGREES",
                   help="vertical field of view (default: 35)")
    c.add_argument("--ortho", type=_positive_float, metavar="HEIGHT",
                   help="orthographic view this many units tall, instead of perspective")
    r = p.add_argument_group("rendering")
    r.add_argument("--size", type=_size, default=size, metavar="WxH", help=f"image size (default: {size[0]}x{size[1]})")
    r.add_argument("--mode", choices=("vertex", "pixel"), default="vertex",
                   help="texture coordinates per vertex, as GL, or reflections per pixel (default: vertex)")
    r.add_argument("--mapping", choices=("sphere", "normal", "matcap"), default="sphere",
                   help="GL_SPHERE_MAP, or a cheaper fake: normal-only or matcap (default: sphere)")
    r.add_argument("--filter", choices=("bilinear", "nearest"), default="bilinear", help="texture filter (default: bilinear)")
    r.add_argument("--supersample", type=_int_range(1, 16), default=2, metavar="K",
                   help="K x K samples per pixel (default: 2)")
    r.add_argument("--background", type=_colour, default=(255, 255, 255), metavar="R,G,B",
                   help="colour where no surface is (default: 255,255,255)")
    r.add_argument("--refine", type=_refine_option, default=None, metavar="auto|N",
                   help="draw the mesh's curved refinement (PN triangles): 'auto' cuts edges to a few pixels "
                        "on screen, N cuts every edge into N pieces (1..64); default: the mesh as it is")


def _load_env(args: argparse.Namespace):
    """An Environment (world-fixed) or a sphere-map array (eye-fixed), or None for the built-in sky."""
    from . import images
    from .envmap import Environment

    if args.env is None:
        return None
    files = [f for f in args.env.split(",") if f]
    kind = args.env_kind
    if len(files) == 6:
        if kind not in ("auto", "cube"):
            raise UsageError(f"six --env files make a cube map, not --env-kind {kind}")
        return Environment.from_cube([images.load_image(f) for f in files])
    if len(files) != 1:
        raise UsageError(f"--env takes one file or six (a cube map), got {len(files)}")
    image = images.load_image(files[0])
    h, w = image.shape[:2]
    if kind == "auto":
        if w == 2 * h:
            kind = "equirect"
        elif w == h:
            kind = "sphere"
        elif w == 6 * h or h == 6 * w:
            kind = "cube"
        else:
            raise UsageError(f"cannot tell what kind of environment {files[0]} is ({w}x{h}); give --env-kind")
    if kind == "equirect":
        return Environment.from_equirect(image)
    if kind == "cube":
        return Environment.from_cube(_split_strip(image, files[0]))
    return image


def _split_strip(image: np.ndarray, name: str) -> List[np.ndarray]:
    h, w = image.shape[:2]
    if w == 6 * h:
        return [image[:, k * h:(k + 1) * h] for k in range(6)]
    if h == 6 * w:
        return [image[k * w:(k + 1) * w] for k in range(6)]
    raise UsageError(f"a cube map in one file must be a 6:1 or 1:6 strip of faces +x,-x,+y,-y,+z,-z, {name} is {w}x{h}")


def _scene(args: argparse.Namespace):
    from . import builtin
    from .scene import Camera, Mesh, Scene, Transform

    default = builtin.default_scene()
    if args.mesh in _MESHES:
        makers: Dict[str, Callable[[], Mesh]] = {
            "knot": builtin.knot_mesh, "sphere": builtin.sphere_mesh, "torus": builtin.torus_mesh,
        }
        mesh = makers[args.mesh]()
        # The knot as the default scene turns it; the torus tipped towards the eye to show its hole.
        transform = {"knot": default.transform,
                     "torus": Transform.fit(mesh, 1.1).then(Transform.rotation(55, [1.0, 0.0, 0.0])),
                     "sphere": Transform()}[args.mesh]
    else:
        if not Path(args.mesh).exists():
            raise FileNotFoundError(f"no such mesh file: {args.mesh} (or give a built-in: {', '.join(_MESHES)})")
        mesh = Mesh.load(args.mesh)
        transform = Transform.fit(mesh)
    eye = args.eye if args.eye is not None else tuple(default.camera.eye)
    try:
        camera = Camera(eye, args.target, args.up, fovy=args.fov, near=0.05, far=100.0,
                        orthographic=args.ortho is not None, height=args.ortho or 2.0)
    except ValueError as exc:
        raise UsageError(f"bad camera: {exc}") from None
    return Scene(mesh, camera, transform, envmap=_load_env(args), envmap_size=args.envmap_size)


def _render_options(args: argparse.Namespace) -> dict:
    return dict(mode=args.mode, mapping=args.mapping, filter=args.filter,
                background=args.background, supersample=args.supersample, refine=args.refine)


def _check_output(path: str, suffixes: Sequence[str]) -> Path:
    out = Path(path)
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"output {path} must end in {' or '.join(suffixes)}")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: no such folder {out.parent}")
    return out


# ---------------------------------------------------------------------------
# Commands


def _cmd_render(args: argparse.Namespace) -> int:
    from . import images

    out = _check_output(args.output, (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"))
    scene = _scene(args)  # reads and checks the input files first
    start = time.perf_counter()
    image = scene.render(args.size, **_render_options(args))
    images.save_image(out, image)
    w, h = args.size
    print(f"wrote {out} ({w}x{h}, {scene.mesh.name or 'mesh'}, {len(scene.mesh)} vertices, "
          f"{args.mode} mode, {time.perf_counter() - start:.2f} s)")
    return 0


def _cmd_envmap(args: argparse.Namespace) -> int:
    from . import images
    from .envmap import Environment

    out = _check_output(args.output, (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".hdr"))
    files = [f for f in args.input.split(",") if f]
    kind = args.source
    if len(files) == 6:
        kind = "cube"
        env = Environment.from_cube([images.load_image(f) for f in files])
    elif len(files) == 1:
        image = images.load_image(files[0])
        h, w = image.shape[:2]
        if kind == "auto":
            kind = {2 * h: "equirect", h: "sphere", 6 * h: "cube"}.get(w) or ("cube" if h == 6 * w else "")
            if not kind:
                raise UsageError(f"cannot tell what kind of map {files[0]} is ({w}x{h}); give --from")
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
    if target == "sphere":
        result = env.sphere_map(size or 512, samples=args.samples)
    elif target == "equirect":
        result = env.equirect(size or 1024, samples=args.samples)
    else:
        faces = env.cube(size or 256, samples=args.samples)
        result = np.concatenate(list(faces), axis=1)  # a 6:1 strip, +x,-x,+y,-y,+z,-z
    images.save_image(out, result)
    h, w = result.shape[:2]
    print(f"wrote {out}: {kind} -> {target}, {w}x{h} ({time.perf_counter() - start:.2f} s)")
    return 0


class _Progress:
    """A text progress bar on stderr: redrawn in place on a terminal, a line per 10% otherwise."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label = total, label
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self.shown = -1

    def update(self, done: int) -> None:
        fraction = done / self.total
        width = 30
        bar = "#" * int(round(fraction * width))
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (self.total - done) if done else 0.0
        line = f"{self.label} [{bar:<{width}}] {done}/{self.total} frames, {elapsed:.1f} s, {eta:.1f} s left"
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if done == self.total else ""))
            sys.stderr.flush()
        elif int(fraction * 10) > self.shown:
            self.shown = int(fraction * 10)
            sys.stderr.write(line + "\n")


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
    if out.suffix.lower() == ".mp4":
        images.check_mp4_support()
    if args.frames_dir is None:
        for flag, given in (("--workers", args.workers is not None), ("--scheduler", args.scheduler is not None),
                            ("--resume", args.resume)):
            if given:
                raise UsageError(f"{flag} needs --frames-dir DIR (the frames are rendered on a dask cluster)")
    scene = _scene(args)
    cameras, transforms = _turntable_views(args, scene)
    progress = _Progress(args.frames, "turntable")
    if args.frames_dir is not None:
        from . import dask as sm_dask  # ModuleNotFoundError names the extra to install

        paths = sm_dask.render_frames(
            scene, cameras, args.frames_dir, client=args.scheduler, workers=args.workers,
            overwrite=not args.resume, transforms=transforms, progress=lambda done, total: progress.update(done),
            size=args.size, **_render_options(args),
        )
        frames = [images.load_image(p) for p in paths]
    else:
        frames = []
        for k in range(args.frames):
            scene.camera, scene.transform = cameras[k], transforms[k]
            frames.append(scene.render(args.size, **_render_options(args)))
            progress.update(k + 1)
    images.save_animation(out, frames, fps=args.fps)
    where = f", frames in {args.frames_dir}" if args.frames_dir is not None else ""
    print(f"wrote {out} ({args.frames} frames at {args.fps:g} fps, {'orbit' if args.orbit else 'turntable'}{where})")
    return 0


def _repository(path: Optional[str]) -> Path:
    candidates = [Path(path)] if path else [Path(__file__).resolve().parents[2], Path.cwd()]
    for root in candidates:
        if (root / "benches" / "bench_texcoords.py").is_file():
            return root
    where = path or "the installed package's checkout or the current folder"
    raise FileNotFoundError(
        f"the benchmarks live in a checkout of the spheremap repository (benches/), not found in {where}; "
        "run from a clone or give --repo"
    )


_BENCHES = {"kernel": "bench_texcoords.py", "render": "bench_render.py", "scene": "bench_scene.py"}


def _cmd_bench(args: argparse.Namespace) -> int:
    root = _repository(args.repo)
    wanted = [w for w in (args.only or "kernel,render,scene").split(",") if w]
    for name in wanted:
        if name not in _BENCHES:
            raise UsageError(f"--only takes a comma list of {', '.join(_BENCHES)}, got {name!r}")
    status = 0
    for name in wanted:
        script = root / "benches" / _BENCHES[name]
        if not script.is_file():
            print(f"({name} benchmark: {script.relative_to(root)} is not in this checkout, skipped)")
            continue
        command = [sys.executable, str(script)] + (["--quick"] if args.quick else [])
        print(f"== {name}: {' '.join([Path(command[0]).name] + command[1:])}", flush=True)
        done = subprocess.run(command, cwd=root)
        if done.returncode != 0:
            print(f"spheremap bench: error: {script.name} exited with status {done.returncode}", file=sys.stderr)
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
    p.add_argument("--to", choices=("sphere", "equirect", "cube"),
                   help="what to make (default: sphere, or equirect from a sphere map)")
    p.add_argument("--size", type=_int_range(2, 16384), metavar="N",
                   help="output size: sphere-map side (512), panorama width (1024), cube face (256)")
    p.add_argument("--samples", type=_int_range(1, 16), default=4, metavar="K",
                   help="samples per output texel side (default: 4)")
    p.set_defaults(run=_cmd_envmap)

    p = sub.add_parser("turntable", help="render a turning model or an orbit to an animated GIF or MP4",
                       description="Render frames of the model turning on the spot (or, with --orbit, of the "
                                   "camera circling it) into an animated GIF, or an MP4 with imageio-ffmpeg.")
    _add_scene_options(p, (256, 256))
    p.add_argument("--frames", type=_int_range(1, 3600), default=36, metavar="N", help="frames (default: 36)")
    p.add_argument("--fps", type=_positive_float, default=18.0, help="frames per second (default: 18)")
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

    p = sub.add_parser("bench", help="run the benchmarks in benches/ and print their tables",
                       description="Run the kernel (benches/bench_texcoords.py), rasterizer (bench_render.py, "
                                   "when present) and scene-cache (bench_scene.py) benchmarks from a checkout.")
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats, for a quick look")
    p.add_argument("--only", metavar="LIST", help="comma list of kernel, render, scene (default: all)")
    p.add_argument("--repo", metavar="DIR", help="the repository checkout (default: found from the package)")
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
