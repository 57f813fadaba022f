"""The spheremap command, run as a user runs it: in a subprocess, checking output, files and exit status.

``spheremap.render`` (the rasterizer) is not on this branch. The commands
that need it are run twice: as they are (they must say so in one line) and
through a small launcher that first installs a fake ``spheremap.render``
returning a flat image, which tests the plumbing around it.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import spheremap

REPO = Path(__file__).resolve().parents[1]

FAKE_RENDER = """
import sys
import numpy as np
import spheremap

def render(vertices, normals, triangles, envmap, *, modelview, projection, size, mode="vertex",
           filter="bilinear", background=(0, 0, 0), **options):
    width, height = size
    image = np.zeros((height, width, 3), np.uint8)
    image[...] = background
    image[height // 4: 3 * height // 4, width // 4: 3 * width // 4] = (np.asarray(envmap)[0, 0, :3] * 255).astype(np.uint8) if envmap.dtype.kind == "f" else envmap[0, 0, :3]
    # a band whose shade follows the model's turn, so turntable frames differ
    image[: height // 4] = int(round(127.5 + 127.5 * np.asarray(modelview)[0, 2]))
    return image

spheremap.render = render
from spheremap.cli import main
sys.exit(main(sys.argv[1:]))
"""


# Prepended to the launcher to make the process behave as if imageio-ffmpeg were not installed.
WITHOUT_FFMPEG = """
import importlib.util as _util
_find_spec = _util.find_spec
_util.find_spec = lambda name, *a, **k: None if name == "imageio_ffmpeg" else _find_spec(name, *a, **k)
"""


def run(*args, fake=False, cwd=None, without_ffmpeg=False):
    launcher = (WITHOUT_FFMPEG if without_ffmpeg else "") + FAKE_RENDER
    command = [sys.executable, "-c", launcher] if fake else [sys.executable, "-m", "spheremap.cli"]
    env = {k: v for k, v in os.environ.items() if k != "SPHEREMAP_DEBUG"}
    return subprocess.run(command + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, env=env, timeout=120)


def one_line_error(done, *words, status=None):
    assert done.returncode != 0, done.stdout
    if status is not None:
        assert done.returncode == status
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    env = spheremap.Environment.from_function(lambda v: 0.5 + 0.5 * v)
    spheremap.save_image(d / "pano.png", env.equirect(64))
    spheremap.save_image(d / "pano.hdr", env.equirect(64) * 4)
    spheremap.save_image(d / "sphere.png", env.sphere_map(32))
    faces = env.cube(16)
    spheremap.save_image(d / "strip.png", np.concatenate(list(faces), axis=1))
    for k, name in enumerate(("px", "nx", "py", "ny", "pz", "nz")):
        spheremap.save_image(d / f"{name}.png", faces[k])
    spheremap.save_image(d / "odd.png", np.zeros((10, 30, 3), np.uint8))
    (d / "junk.png").write_bytes(b"this is not an image")
    (d / "tet.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    return d


@pytest.mark.parametrize("command", [[], ["render"], ["envmap"], ["turntable"], ["bench"]])
def test_help(command):
    done = run(*command, "--help")
    assert done.returncode == 0 and done.stdout.startswith("usage: spheremap")
    assert done.stderr == ""


def test_no_command_prints_help():
    done = run()
    assert done.returncode == 2 and "render" in done.stdout and "turntable" in done.stdout


@pytest.mark.parametrize(
    "args, words, status",
    [
        (["render", "--mesh", "missing.obj"], ["no such mesh file: missing.obj"], 1),
        (["render", "--env", "{d}/junk.png"], ["cannot read", "junk.png"], 1),
        (["render", "--env", "{d}/none.hdr"], ["no such image file"], 1),
        (["render", "--env", "{d}/odd.png"], ["cannot tell what kind", "--env-kind"], 2),
        (["render", "--env", "{d}/pano.png,{d}/pano.png"], ["one file or six"], 2),
        (["render", "--size", "0x10"], ["--size"], 2),
        (["render", "--eye", "1,2"], ["--eye", "3 numbers"], 2),
        (["render", "--mode", "wire"], ["--mode", "invalid choice"], 2),
        (["render", "--fov", "-3"], ["--fov", "positive"], 2),
        (["render", "--eye", "0,0,0"], ["bad camera", "eye and target must differ"], 2),
        (["render", "-o", "{d}/nowhere/a.png"], ["no such folder"], 1),
        (["render", "-o", "{d}/a.txt"], ["must end in"], 2),
        (["envmap", "{d}/junk.png", "{d}/x.png"], ["cannot read", "junk.png"], 1),
        (["envmap", "{d}/missing.png", "{d}/x.png"], ["no such image file"], 1),
        (["envmap", "{d}/odd.png", "{d}/x.png"], ["cannot tell what kind", "--from"], 2),
        (["envmap", "{d}/pano.png", "{d}/x.png", "--samples", "99"], ["--samples", "1..16"], 2),
        (["envmap", "{d}/pano.png", "{d}/x.png", "--to", "dome"], ["--to", "invalid choice"], 2),
        (["turntable", "-o", "{d}/a.avi"], ["must end in .gif or .mp4"], 2),
        (["turntable", "--frames", "0"], ["--frames"], 2),
        (["bench", "--repo", "{d}"], ["checkout", "--repo"], 1),
        (["bench", "--repo", str(REPO), "--only", "gpu"], ["--only"], 2),
        (["frobnicate"], ["invalid choice"], 2),
    ],
)
def test_errors_are_one_line(files, args, words, status):
    args = [a.format(d=files) for a in args]
    one_line_error(run(*args), *words, status=status)


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
def test_render_default_scene_for_real(tmp_path, mode):
    done = run("render", "--size", "64", "--envmap-size", "64", "--mode", mode, "-o", tmp_path / "a.png")
    assert done.returncode == 0, done.stderr
    image = spheremap.load_image(tmp_path / "a.png").astype(int)
    drawn = (image != 255).any(axis=2)
    assert 0.2 < drawn.mean() < 0.9  # the knot covers part of the picture
    assert image[drawn][:, 2].mean() > image[drawn][:, 0].mean()  # and reflects a mostly blue sky


def test_mp4_needs_imageio_ffmpeg(tmp_path):
    done = run("turntable", "-o", tmp_path / "a.mp4", fake=True, without_ffmpeg=True)
    one_line_error(done, "imageio-ffmpeg", status=1)
    assert not (tmp_path / "a.mp4").exists()


def test_render_default_scene_with_a_fake_rasterizer(tmp_path):
    done = run("render", "--size", "48x32", "--envmap-size", "32", fake=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "wrote spheremap.png (48x32, trefoil" in done.stdout
    image = spheremap.load_image(tmp_path / "spheremap.png")
    assert image.shape == (32, 48, 3)
    assert (image[-1, 0] == 255).all()  # the default white background went through


@pytest.mark.parametrize(
    "args",
    [
        ["--mesh", "{d}/tet.obj", "--env", "{d}/pano.hdr", "--mode", "pixel", "--ortho", "3"],
        ["--mesh", "torus", "--env", "{d}/sphere.png", "--mapping", "matcap", "--background", "#102030"],
        ["--mesh", "sphere", "--env", "{d}/strip.png", "--eye", "1,2,4", "--fov", "50"],
        ["--env", ",".join("{d}/%s.png" % f for f in ("px", "nx", "py", "ny", "pz", "nz")), "--mapping", "normal"],
    ],
)
def test_render_options_with_a_fake_rasterizer(files, tmp_path, args):
    args = [a.format(d=files) for a in args]
    done = run("render", "--size", "16", "--envmap-size", "16", *args, "-o", tmp_path / "out.png", fake=True)
    assert done.returncode == 0, done.stderr
    assert spheremap.load_image(tmp_path / "out.png").shape == (16, 16, 3)


def test_fake_mapping_in_pixel_mode_renders(tmp_path):
    done = run("render", "--mapping", "matcap", "--mode", "pixel", "--size", "64", "--envmap-size", "32",
               "-o", tmp_path / "a.png")
    assert done.returncode == 0, done.stderr
    assert spheremap.load_image(tmp_path / "a.png").shape == (64, 64, 3)


def test_turntable_gif_with_progress(tmp_path):
    done = run("turntable", "--frames", "3", "--size", "24", "--envmap-size", "16", "-o", tmp_path / "t.gif", fake=True)
    assert done.returncode == 0, done.stderr
    assert "3/3 frames" in done.stderr and "wrote" in done.stdout
    from PIL import Image

    with Image.open(tmp_path / "t.gif") as gif:
        assert gif.n_frames == 3 and gif.size == (24, 24)
    done = run("turntable", "--orbit", "--frames", "2", "--size", "16", "--envmap-size", "16",
               "-o", tmp_path / "o.gif", fake=True)
    assert done.returncode == 0, done.stderr


def test_envmap_conversions(files, tmp_path):
    cases = [
        (["{d}/pano.png", "{t}/s.png", "--size", "32"], "equirect -> sphere", (32, 32)),
        (["{d}/sphere.png", "{t}/e.png", "--size", "64"], "sphere -> equirect", (32, 64)),
        (["{d}/pano.png", "{t}/c.png", "--to", "cube", "--size", "8"], "equirect -> cube", (8, 48)),
        (["{d}/strip.png", "{t}/s2.hdr", "--size", "16", "--samples", "2"], "cube -> sphere", (16, 16)),
        ([",".join("{d}/%s.png" % f for f in ("px", "nx", "py", "ny", "pz", "nz")), "{t}/s3.png", "--size", "16"],
         "cube -> sphere", (16, 16)),
    ]
    for args, says, shape in cases:
        args = [a.format(d=files, t=tmp_path) for a in args]
        done = run("envmap", *args)
        assert done.returncode == 0, done.stderr
        assert says in done.stdout
        assert spheremap.load_image(args[1]).shape[:2] == shape


def test_bench_runs_the_scripts_of_a_checkout(tmp_path):
    (tmp_path / "benches").mkdir()
    (tmp_path / "benches" / "bench_texcoords.py").write_text("import sys; print('| kernel table |', sys.argv[1:])")
    (tmp_path / "benches" / "bench_scene.py").write_text("print('| scene table |')")
    done = run("bench", "--repo", tmp_path, "--quick")
    assert done.returncode == 0, done.stderr
    assert "| kernel table | ['--quick']" in done.stdout and "| scene table |" in done.stdout
    assert "bench_render.py is not in this checkout" in done.stdout
    (tmp_path / "benches" / "bench_scene.py").write_text("raise SystemExit(3)")
    done = run("bench", "--repo", tmp_path, "--only", "scene")
    assert done.returncode == 1 and "exited with status 3" in done.stderr


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "spheremap"
    if not script.exists():
        pytest.skip("the spheremap console script is not installed in this environment")
    done = subprocess.run([str(script), "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("spheremap ")


def test_missing_pillow_says_how_to_install(files, tmp_path):
    launcher = "import sys; sys.modules['PIL'] = None\nfrom spheremap.cli import main\nsys.exit(main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", launcher, "envmap", str(files / "pano.png"), str(tmp_path / "s.png")],
                          capture_output=True, text=True, timeout=60)
    one_line_error(done, "needs Pillow", "pip install", status=1)


def test_missing_trimesh_says_how_to_install(files):
    launcher = ("import sys; sys.modules['trimesh'] = None\n" + FAKE_RENDER.split("from spheremap.cli import main")[0]
                + "from spheremap.cli import main\nsys.exit(main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", launcher, "render", "--mesh", str(files / "tet.obj")],
                          capture_output=True, text=True, timeout=60)
    one_line_error(done, "needs trimesh", "pip install '.[scene]'", status=1)
    assert "spheremap[scene]" in done.stderr
