"""The spheremap command, run as a user runs it: in a subprocess, checking output, files and exit status.

``spheremap.render`` (the rasterizer) is not on this branch. The commands
that need it are run twice: as they are (they must say so in one line) and
through a small launcher that first puts a fake rasterizer where
``Scene.render`` finds it (``spheremap.scene._rasterizer``), returning a
flat image, which tests the plumbing around it.
"""

import os
import re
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

spheremap.scene._rasterizer = render  # what Scene.render draws with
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
    (d / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    import trimesh

    trimesh.creation.box().export(d / "box.stl")
    whole = (d / "box.stl").read_bytes()
    (d / "trunc.stl").write_bytes(whole[: len(whole) // 2])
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
        (["render", "--eye", "1,2,3", "--target", "1,2,3"], ["bad camera", "eye and target must differ"], 2),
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
        (["render", "--mesh", "{d}"], ["is a folder, not a mesh file"], 1),
        (["render", "--mesh", "{d}/bad.obj"], ["bad.obj", "line 4", "vertex 9", "1..3"], 1),
        (["render", "--mesh", "{d}/trunc.stl"], ["trunc.stl", "STL"], 1),
        (["render", "--env", "{d}/pano.png", "--env-kind", "sphere"], ["--env-kind sphere", "equirect"], 2),
        (["render", "--size", "2000", "--supersample", "16"], ["--supersample 16", "--supersample 4 or less"], 2),
        (["render", "--size", "16384x16384"], ["--size", "pixels"], 2),
        (["render", "--background", "0.5"], ["--background", "environment"], 2),
        (["render", "--crease-angle", "200"], ["--crease-angle", "0..180"], 2),
        (["envmap", "{d}/pano.png", "{d}/pano.png"], ["is the input", "another output"], 2),
        (["envmap", "{d}/pano.png", "{d}/x.png", "--from", "sphere"], ["--from sphere", "2:1", "equirect"], 2),
        (["frobnicate"], ["invalid choice"], 2),
    ],
)
def test_errors_are_one_line(files, args, words, status):
    args = [a.format(d=files) for a in args]
    one_line_error(run(*args), *words, status=status)


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
def test_render_default_scene_for_real(tmp_path, mode):
    done = run("render", "--size", "64", "--envmap-size", "64", "--mode", mode, "--background", "255,255,255",
               "-o", tmp_path / "a.png")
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
    done = run("render", "--size", "48x32", "--envmap-size", "32", "--background", "#ffffff", fake=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "wrote spheremap.png (48x32, trefoil" in done.stdout
    image = spheremap.load_image(tmp_path / "spheremap.png")
    assert image.shape == (32, 48, 3)
    assert (image[-1, 0] == 255).all()  # the white background went through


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


def test_turntable_gif(tmp_path):
    done = run("turntable", "--frames", "3", "--size", "24", "--envmap-size", "16", "-o", tmp_path / "t.gif", fake=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # no progress bar when stderr is not a terminal
    assert "wrote" in done.stdout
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
    assert "benches/bench_render.py is not in this checkout" in done.stdout
    (tmp_path / "benches" / "bench_scene.py").write_text("raise SystemExit(3)")
    done = run("bench", "--repo", tmp_path, "--only", "scene")
    assert done.returncode == 1 and "exited with status 3" in done.stderr


PARETO_STUB = """
import sys
from pathlib import Path
print('| pareto |', sys.argv[1:])
out = Path(sys.argv[sys.argv.index('--out') + 1])
for suffix in ('.png', '.svg', '.json'):
    out.with_suffix(suffix).write_text('x')
"""


def test_bench_pareto_runs_the_picture_script_alone_and_writes_where_asked(tmp_path):
    repo = tmp_path / "clone"
    (repo / "benches").mkdir(parents=True)
    (repo / "docs" / "images").mkdir(parents=True)
    (repo / "benches" / "bench_pareto.py").write_text(PARETO_STUB)
    (repo / "benches" / "bench_texcoords.py").write_text("print('| kernel table |')")
    work = tmp_path / "work"
    work.mkdir()
    done = run("bench", "--repo", repo, "--pareto", "--quick", cwd=work)
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:  # the bench extra is not installed here
        one_line_error(done, "pareto benchmark cannot run", "needs matplotlib", status=1)
        return
    assert done.returncode == 0, done.stderr
    assert "kernel table" not in done.stdout
    assert f"| pareto | ['--quick', '--out', '{work.resolve() / 'pareto'}']" in done.stdout, done.stdout
    assert f"wrote {work / 'pareto.png'}, {work / 'pareto.svg'}, {work / 'pareto.json'}" in done.stdout
    assert list((repo / "docs" / "images").iterdir()) == []  # the repository's picture is left alone
    out = tmp_path / "elsewhere"
    out.mkdir()
    done = run("bench", "--repo", repo, "--pareto", "-o", out, cwd=work)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["pareto.json", "pareto.png", "pareto.svg"]
    assert f"wrote {out / 'pareto.png'}" in done.stdout
    one_line_error(run("bench", "--repo", repo, "--pareto", "-o", tmp_path / "none"), "--out", "not a folder",
                   status=1)
    one_line_error(run("bench", "--repo", repo, "--pareto", "--only", "kernel"), "--pareto", "--only", status=2)
    one_line_error(run("bench", "--repo", repo, "--out", out), "--out", "--pareto", status=2)
    (repo / "benches" / "bench_pareto.py").write_text("print('drew nothing')")
    one_line_error(run("bench", "--repo", repo, "--pareto", "-o", tmp_path / "work"), "wrote no pareto.png",
                   status=1)


def test_bench_pareto_outside_a_clone_fails_in_one_line(tmp_path):
    done = run("bench", "--pareto", cwd=tmp_path)
    one_line_error(done, "pareto benchmark cannot run", "--repo", status=1)
    assert list(tmp_path.iterdir()) == []


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "spheremap"
    if not script.exists():
        pytest.skip("the spheremap console script is not installed in this environment")
    done = subprocess.run([str(script), "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("spheremap ")


WITHOUT_PILLOW = "import sys; sys.modules['PIL'] = None\nfrom spheremap.cli import main\nsys.exit(main(sys.argv[1:]))"


def test_missing_pillow_says_how_to_install(files, tmp_path):
    from PIL import Image

    jpeg = tmp_path / "pano.jpg"
    Image.open(files / "pano.png").convert("RGB").save(jpeg)
    done = subprocess.run([sys.executable, "-c", WITHOUT_PILLOW, "envmap", str(jpeg), str(tmp_path / "s.png")],
                          capture_output=True, text=True, timeout=60)
    one_line_error(done, "needs Pillow", "pip install", status=1)


def test_png_files_need_no_pillow(files, tmp_path):
    # PNGs are read and written by the compiled core.
    done = subprocess.run([sys.executable, "-c", WITHOUT_PILLOW, "envmap", str(files / "pano.png"), str(tmp_path / "s.png"),
                           "--size", "64"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert spheremap.load_image(tmp_path / "s.png").shape == (64, 64, 3)


def test_missing_trimesh_says_how_to_install(files):
    launcher = ("import sys; sys.modules['trimesh'] = None\n" + FAKE_RENDER.split("from spheremap.cli import main")[0]
                + "from spheremap.cli import main\nsys.exit(main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", launcher, "render", "--mesh", str(files / "tet.obj")],
                          capture_output=True, text=True, timeout=60)
    one_line_error(done, "needs trimesh", "pip install '.[scene]'", status=1)
    assert "spheremap[scene]" in done.stderr


# ---------------------------------------------------------------------------
# Framing in model units, the model's orientation, and a warning for an empty frame


def coverage(path, background=(255, 0, 255)):
    image = spheremap.load_image(path).astype(int)
    return (np.abs(image - background).sum(axis=2) > 30)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    trimesh = pytest.importorskip("trimesh")
    d = tmp_path_factory.mktemp("models")
    ico = trimesh.creation.icosphere(subdivisions=3)
    ico.apply_scale(50.0)
    ico.apply_translation([100.0, 0.0, 0.0])
    ico.export(d / "ico.stl")
    trimesh.creation.capsule(height=3.0, radius=0.5).export(d / "capsule.obj")  # along z
    return d


def render_real(tmp_path, *args, name="a.png"):
    done = run("render", "--size", "64", "--envmap-size", "32", "--background", "255,0,255",
               *args, "-o", tmp_path / name)
    assert done.returncode == 0, done.stderr
    return done, coverage(tmp_path / name)


def test_a_large_model_far_from_the_origin_is_framed(models, tmp_path):
    done, drawn = render_real(tmp_path, "--mesh", models / "ico.stl")
    assert "warning" not in done.stderr
    assert 0.3 < drawn.mean() < 0.8  # the sphere fills much of the view, with a margin
    assert not drawn[0].any() and not drawn[-1].any() and not drawn[:, 0].any() and not drawn[:, -1].any()


def test_camera_options_are_in_the_model_units(models, tmp_path):
    done, drawn = render_real(tmp_path, "--mesh", models / "ico.stl", "--eye", "100,0,200", "--target", "100,0,0")
    assert "warning" not in done.stderr
    # radius 50 at distance 200 with a 35-degree view
    rows = np.nonzero(drawn.any(axis=1))[0]
    assert 0.7 < (rows.max() - rows.min() + 1) / 64 < 0.9  # tan(asin(50/200)) / tan(17.5 degrees) = 0.82
    assert abs(rows.mean() - 31.5) < 2  # centred


def test_nothing_in_view_is_a_warning_with_bounds_and_camera(models, tmp_path):
    done, drawn = render_real(tmp_path, "--mesh", models / "ico.stl", "--eye", "0,0,5", "--target", "0,0,0")
    assert not drawn.any()
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "warning: nothing of the mesh is in view" in lines[0]
    assert "x 50..150" in lines[0] and "camera is at 0,0,5" in lines[0]


def test_with_eye_and_fit_the_direction_is_kept(models, tmp_path):
    done, drawn = render_real(tmp_path, "--mesh", models / "ico.stl", "--eye", "100,0,100000", "--fit")
    assert "warning" not in done.stderr and 0.3 < drawn.mean() < 0.8


def extent(drawn):
    rows, cols = np.nonzero(drawn.any(axis=1))[0], np.nonzero(drawn.any(axis=0))[0]
    return rows.max() - rows.min() + 1, cols.max() - cols.min() + 1


def test_up_axis_z_stands_a_z_up_model_up(models, tmp_path):
    _, end_on = render_real(tmp_path, "--mesh", models / "capsule.obj", name="y.png")
    _, upright = render_real(tmp_path, "--mesh", models / "capsule.obj", "--up-axis", "z", name="z.png")
    h, w = extent(upright)
    assert h > 2 * w  # seen from the side: tall and thin
    h, w = extent(end_on)
    assert h < 1.5 * w  # seen from the end (well, from a little above): not tall


def test_rotate_turns_the_model(models, tmp_path):
    _, turned = render_real(tmp_path, "--mesh", models / "capsule.obj", "--rotate=-90,0,0")
    h, w = extent(turned)
    assert h > 2 * w
    _, across = render_real(tmp_path, "--mesh", models / "capsule.obj", "--rotate", "0,90,0", name="x.png")
    h, w = extent(across)
    assert w > 2 * h


def test_up_axis_z_reads_the_camera_in_file_coordinates(models, tmp_path):
    # A camera on the file's -y axis (Blender's front view) with z up sees the capsule from the side.
    done, drawn = render_real(tmp_path, "--mesh", models / "capsule.obj", "--up-axis", "z", "--eye", "0,-10,0",
                              "--target", "0,0,0")
    assert "warning" not in done.stderr
    h, w = extent(drawn)
    assert h > 2 * w


def test_default_background_is_the_environment(tmp_path):
    done = run("render", "--size", "64", "--envmap-size", "32", "-o", tmp_path / "a.png")
    assert done.returncode == 0, done.stderr
    image = spheremap.load_image(tmp_path / "a.png").astype(int)
    # the built-in sky above (blue over red), its ground below; no flat colour anywhere
    assert image[0, :, 2].mean() > image[0, :, 0].mean() + 20
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50


def test_default_supersampling_steps_down_to_fit_the_rasterizer():
    from argparse import Namespace

    from spheremap import cli

    assert cli._supersample(Namespace(size=(512, 512), supersample=None)) == 2
    assert cli._supersample(Namespace(size=(5000, 5000), supersample=None)) == 1
    assert cli._supersample(Namespace(size=(5000, 5000), supersample=1)) == 1
    with pytest.raises(cli.UsageError, match="--supersample 1 or less"):
        cli._supersample(Namespace(size=(5000, 5000), supersample=2))


def test_cube_face_lists_may_have_spaces(files, tmp_path):
    faces = ", ".join(str(files / f"{f}.png") for f in ("px", "nx", "py", "ny", "pz", "nz"))
    done = run("envmap", faces, tmp_path / "s.png", "--size", "16")
    assert done.returncode == 0, done.stderr
    assert "cube -> sphere" in done.stdout


def test_render_output_onto_its_environment_is_refused(files, tmp_path):
    import shutil

    shutil.copy(files / "sphere.png", tmp_path / "s.png")
    before = (tmp_path / "s.png").read_bytes()
    one_line_error(run("render", "--env", tmp_path / "s.png", "-o", tmp_path / "s.png", fake=True),
                   "is the input", status=2)
    assert (tmp_path / "s.png").read_bytes() == before


def test_gif_fps_reported_is_what_the_file_holds(tmp_path):
    from PIL import Image

    done = run("turntable", "--frames", "3", "--size", "16", "--envmap-size", "16", "--fps", "1000",
               "-o", tmp_path / "t.gif", fake=True)
    assert done.returncode == 0, done.stderr
    assert "at 50 fps" in done.stdout and "1000 fps is written as 50" in done.stderr
    with Image.open(tmp_path / "t.gif") as gif:
        assert gif.info["duration"] == 20


# ---------------------------------------------------------------------------
# Progress bars: on a terminal only, and not with --quiet


def run_on_terminal(*args, rows=24, columns=100):
    """Run the command with stderr on a pseudo-terminal; (status, stdout, what the terminal showed)."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    env = {k: v for k, v in os.environ.items() if k != "SPHEREMAP_DEBUG"}
    proc = subprocess.Popen([sys.executable, "-m", "spheremap.cli", *[str(a) for a in args]],
                            stdout=subprocess.PIPE, stderr=slave, text=True, env=env)
    os.close(slave)
    shown = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the other end closed
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    out, _ = proc.communicate(timeout=300)
    return proc.returncode, out, shown.decode(errors="replace")


def test_conversion_shows_progress_on_a_terminal(files, tmp_path):
    # Bars appear after half a second: a 2048 map takes several seconds, and
    # the compiled conversion reports its progress while it runs, so the bar
    # shows a share done short of the end.
    status, out, shown = run_on_terminal("envmap", files / "pano.png", tmp_path / "s.png", "--size", "2048")
    assert status == 0 and "wrote" in out
    assert "equirect -> sphere" in shown and "%|" in shown and "/100" in shown
    shares = [int(m) for m in re.findall(r"(\d+)%\|", shown)]
    assert any(0 < p < 100 for p in shares), shares
    status, out, shown = run_on_terminal("envmap", files / "pano.png", tmp_path / "s.png", "--size", "512", "--quiet")
    assert status == 0 and shown == ""


def test_a_terminal_that_reports_no_size_gets_an_80_column_bar(files, tmp_path):
    # `script -qec ...` gives the command a pseudo-terminal of 0x0; tqdm drew nothing there.
    status, out, shown = run_on_terminal("envmap", files / "pano.png", tmp_path / "s.png", "--size", "2048",
                                         rows=0, columns=0)
    assert status == 0 and "wrote" in out
    bars = [line for line in re.split(r"[\r\n]", shown) if "%|" in line]
    assert bars, shown
    assert all(len(line) <= 80 for line in bars) and max(len(line) for line in bars) >= 70, bars


def test_turntable_shows_frames_on_a_terminal(tmp_path):
    # Enough frames to outlast the bar's half-second delay (about 3 s here;
    # 48 orbit frames of 64x64 took under half a second once orbit maps reused their samples).
    status, out, shown = run_on_terminal("turntable", "--orbit", "--frames", "96", "--size", "128", "--envmap-size",
                                         "512", "-o", tmp_path / "t.gif")
    assert status == 0, shown
    assert "turntable" in shown and "/96" in shown


# ---------------------------------------------------------------------------
# spheremap bench outside a checkout, and without Mesa


OUTSIDE_CHECKOUT = """
import sys
import spheremap.cli as cli
cli.__file__ = "/nonexistent/python/spheremap/cli.py"  # as from an installed wheel
sys.exit(cli.main(sys.argv[1:]))
"""


def test_bench_outside_a_checkout_runs_the_package_benchmark(tmp_path):
    done = subprocess.run([sys.executable, "-c", OUTSIDE_CHECKOUT, "bench", "--quick"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "== package (1/5)" in done.stdout and "Mvert/s" in done.stdout
    for name in ("kernel", "render", "scene", "envmap"):
        skipped = [line for line in done.stdout.splitlines() if line.startswith(f"({name} benchmark skipped")]
        assert len(skipped) == 1 and "checkout" in skipped[0]
    assert "Traceback" not in done.stderr


WITHOUT_OPENGL = """
import importlib.util as _util, sys
_find_spec = _util.find_spec
_util.find_spec = lambda name, *a, **k: None if name == "OpenGL" else _find_spec(name, *a, **k)
from spheremap.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_bench_without_pyopengl_fails_the_render_table_asked_for_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-c", WITHOUT_OPENGL, "bench", "--repo", REPO, "--only", "render"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    assert done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        "spheremap bench: error: the render benchmark cannot run: needs PyOpenGL and Mesa's EGL (pip install "
        "PyOpenGL; apt-get install libegl-mesa0 libgl1-mesa-dri)"]


SKIPPING_SCRIPT = """
import sys
sys.path.insert(0, {benches!r})
import harness
harness.skip("needs a Mesa OpenGL context: no EGL device")
"""


def test_a_bench_script_that_cannot_run_here_is_skipped_in_the_default_set(tmp_path):
    (tmp_path / "benches").mkdir()
    (tmp_path / "benches" / "bench_texcoords.py").write_text("print('| kernel table |')")
    (tmp_path / "benches" / "bench_render.py").write_text(SKIPPING_SCRIPT.format(benches=str(REPO / "benches")))
    done = run("bench", "--repo", tmp_path, "--quick")
    assert done.returncode == 0, done.stderr
    assert "(render benchmark skipped: needs a Mesa OpenGL context: no EGL device)" in done.stdout, done.stdout
    one_line_error(run("bench", "--repo", tmp_path, "--only", "render"),
                   "render benchmark cannot run: needs a Mesa OpenGL context", status=1)
