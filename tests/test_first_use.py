"""What a newcomer and an adversarial tester met (issue #27): each finding, as a test.

The command is run as a user runs it, in a subprocess (``spheremap.cli``),
and the API is called with the mistakes the issue lists: a float 0..255
image saved, a bool where a count goes, a huge vector sampled, a texture's
array written to, a hard link as the output, a read-only folder.
"""

from __future__ import annotations

import os
import pickle
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import spheremap

REPO = Path(__file__).resolve().parents[1]


def cli(*args, cwd=None, env=None, timeout=300):
    environ = {k: v for k, v in os.environ.items() if k != "SPHEREMAP_DEBUG"}
    environ.update(env or {})
    return subprocess.run([sys.executable, "-m", "spheremap.cli", *[str(a) for a in args]], capture_output=True,
                          text=True, cwd=cwd, env=environ, timeout=timeout)


def one_line_error(done, *words, status=None):
    assert done.returncode != 0, done.stdout
    if status is not None:
        assert done.returncode == status, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr and "Warning" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ---------------------------------------------------------------------------
# 24: bools are not counts, strings are not numbers (the common checkers, _arrays.index and _arrays.number)


@pytest.mark.parametrize("call, name", [
    (lambda: spheremap.choose_precision(True), "map_size"),
    (lambda: spheremap.set_num_threads(True), "n"),
    (lambda: spheremap.Environment.from_function(lambda d: d * 0 + 0.5).sphere_map(8, samples=True), "samples"),
    (lambda: _render_quad(supersample=True), "supersample"),
    (lambda: spheremap.choose_precision(512, tolerance_texels="1"), "tolerance_texels"),
    (lambda: spheremap.choose_precision(512, tolerance_texels=np.True_), "tolerance_texels"),
    (lambda: spheremap.Camera(fovy="40"), "fovy"),
    (lambda: spheremap.Camera().hug([0, 0, 0], "1"), "radius"),
    (lambda: spheremap.images.gif_frame_rate("20"), "fps"),
    (lambda: spheremap.mesh.crease_normals([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "45"), "crease_angle"),
])
def test_bools_and_strings_are_refused_where_numbers_go(call, name):
    with pytest.raises(TypeError, match=rf"^{name} must be "):
        call()


def test_numbers_of_every_numeric_type_still_pass():
    assert spheremap.choose_precision(np.int64(512), tolerance_texels=np.float32(0.5)).precision
    assert spheremap.choose_precision(512, tolerance_texels=np.array(2.0)).precision
    spheremap.set_num_threads(np.int32(1))
    spheremap.set_num_threads(0)


def _quad(**kw):
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    n = np.tile(np.float32([0, 0, 1]), (4, 1))
    t = np.array([[0, 1, 2], [0, 2, 3]])
    env = np.full((8, 8, 3), 100, np.uint8)
    from spheremap.camera import frustum, look_at

    return v, n, t, env, dict(modelview=look_at([0, 0, 3], [0, 0, 0]), projection=frustum(-1, 1, -1, 1, 1, 10),
                              size=(8, 8), **kw)


def _render_quad(**kw):
    v, n, t, env, options = _quad(**kw)
    return spheremap.render(v, n, t, env, **options)


# ---------------------------------------------------------------------------
# 20: huge (and tiny) vectors keep their direction


@pytest.mark.parametrize("scale", [1e200, 1e-200, 1e300, 3e-310])
def test_environment_sample_of_huge_and_tiny_vectors_reads_their_direction(scale):
    env = spheremap.Environment.from_function(lambda d: 0.5 + 0.5 * d)
    want = env.sample([[1.0, 1.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = env.sample([[scale, scale, 0.0]])
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert not np.allclose(got, env.sample([[0.0, 0.0, -1.0]]), atol=1e-3)


def test_unit_rows_rescales_before_normalising():
    from spheremap import _arrays

    v = np.array([[1e200, 1e200, 0.0], [1e-200, 0.0, 1e-200], [0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = _arrays.unit_rows(v, [9.0, 9.0, 9.0])
    r = np.sqrt(0.5)
    np.testing.assert_allclose(u, [[r, r, 0], [r, 0, r], [9, 9, 9], [0.6, 0.8, 0]], rtol=1e-15)


def test_camera_helpers_keep_the_direction_of_huge_vectors():
    from spheremap.camera import look_at

    big = look_at([0, 0, 1e300], [0, 0, 0], up=[0, 1e300, 0])
    np.testing.assert_allclose(big[:3, :3], np.eye(3))
    turn = spheremap.Transform.rotation(90, [0, 0, 1e300]).matrix
    np.testing.assert_allclose(turn[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    with pytest.raises(ValueError, match="too far apart"):
        look_at([1e308, 0, 0], [-1e308, 0, 0])


def test_eye_1e300_gives_the_right_error_without_a_numpy_warning(tmp_path):
    done = cli("render", "--eye", "1e300,0,0", "--size", "16", "-o", tmp_path / "o.png")
    line = one_line_error(done)
    assert "RuntimeWarning" not in done.stderr and "overflow" not in done.stderr.lower(), done.stderr
    assert "eye" in line, line


# ---------------------------------------------------------------------------
# 9: save_image checks values as render and Texture read them


def test_save_image_refuses_float_0_to_255_with_the_hint_render_gives(tmp_path):
    env = spheremap.Environment.from_function(lambda d: 0.5 + 0.5 * d).sphere_map(16)
    with pytest.raises(ValueError, match="divide by 255") as saved:
        spheremap.save_image(tmp_path / "f.png", env * 255)
    with pytest.raises(ValueError, match="divide by 255"):
        spheremap.Texture(env * 255)
    assert "0..255" in str(saved.value)
    assert not (tmp_path / "f.png").exists()
    for suffix in (".png", ".jpg", ".hdr"):
        bad = env.copy()
        bad[3, 4, 1] = np.nan
        with pytest.raises(ValueError, match="NaN or infinite"):
            spheremap.save_image(tmp_path / f"n{suffix}", bad)
    spheremap.save_image(tmp_path / "hdr.png", env * 4)  # HDR values above 1: clipped, as documented
    spheremap.save_image(tmp_path / "hdr.hdr", env * 255)  # a float format stores any finite value
    with pytest.raises(ValueError, match="divide by 255"):
        spheremap.save_animation(tmp_path / "a.gif", [env * 255])


# ---------------------------------------------------------------------------
# 7: the output is checked before any work, by every command


def _unwritable_folder() -> Path:
    for folder in (Path("/sys"), Path("/proc/1")):
        try:
            import tempfile

            handle, probe = tempfile.mkstemp(dir=folder)
        except OSError:
            return folder
        os.close(handle)
        os.unlink(probe)
    pytest.skip("no folder here refuses new files (root on a writable /sys)")


@pytest.mark.parametrize("command", [
    ["render", "--size", "2048", "--supersample", "4"],
    ["turntable", "--frames", "200", "--size", "512x512"],
    ["envmap", "{pano}", "--size", "4096"],
])
def test_an_unwritable_output_fails_before_any_work(tmp_path, command):
    import time

    pano = tmp_path / "pano.png"
    spheremap.save_image(pano, np.full((16, 32, 3), 90, np.uint8))
    folder = _unwritable_folder()
    suffix = ".gif" if command[0] == "turntable" else ".png"
    args = [a.replace("{pano}", str(pano)) for a in command]
    out = folder / f"t{suffix}"
    args = args[:2] + [str(out)] + args[2:] if command[0] == "envmap" else args + ["-o", str(out)]
    start = time.perf_counter()
    line = one_line_error(cli(*args), "cannot write", str(folder))
    assert time.perf_counter() - start < 20, "the work was done first"
    assert "not writable" in line
    # a folder as the output, for every command
    target = tmp_path / f"dir{suffix}"
    target.mkdir()
    args = [a.replace("{pano}", str(pano)) for a in command]
    args = args[:2] + [str(target)] + args[2:] if command[0] == "envmap" else args + ["-o", str(target)]
    one_line_error(cli(*args), "is a folder")


def test_frames_dir_that_is_a_file_fails_first(tmp_path):
    (tmp_path / "fd").write_text("")
    one_line_error(cli("turntable", "--frames-dir", tmp_path / "fd", "-o", tmp_path / "t.gif"), "--frames-dir",
                   "is a file")


def test_check_writable_names_the_reason(tmp_path):
    from spheremap.images import check_writable

    assert check_writable(tmp_path / "ok.png") == tmp_path / "ok.png"
    assert list(tmp_path.iterdir()) == []  # the probe is gone
    with pytest.raises(FileNotFoundError, match="no such folder"):
        check_writable(tmp_path / "missing" / "x.png")
    with pytest.raises(ValueError, match="it is a folder"):
        check_writable(tmp_path)


# ---------------------------------------------------------------------------
# 24: a hard link to the input is the input


def test_a_hard_link_to_the_input_is_refused_as_the_output(tmp_path):
    pano = tmp_path / "pano.png"
    spheremap.save_image(pano, np.full((16, 32, 3), 90, np.uint8))
    before = pano.read_bytes()
    os.link(pano, tmp_path / "hard.png")
    one_line_error(cli("envmap", pano, tmp_path / "hard.png"), "is the input", status=2)
    assert pano.read_bytes() == before
    os.symlink(pano, tmp_path / "soft.png")
    one_line_error(cli("envmap", pano, tmp_path / "soft.png"), "is the input", status=2)
    one_line_error(cli("render", "--env", pano, "--size", "8", "-o", tmp_path / "hard.png"), "is the input", status=2)


# ---------------------------------------------------------------------------
# 21: --background colours as the API reads them


@pytest.mark.parametrize("colour", ["0.5,0.5,0.5", "1.0,1.0,1.0", "0.2,0.3,1e-1"])
def test_background_in_0_to_1_is_refused_as_the_api_refuses_it(tmp_path, colour):
    line = one_line_error(cli("render", "--background", colour, "--size", "8", "-o", tmp_path / "o.png"),
                          "--background", "0..255", status=2)
    assert "looks like a colour in [0, 1]" in line
    with pytest.raises(ValueError, match=r"looks like a colour in \[0, 1\]"):
        _render_quad(background=tuple(float(c) for c in colour.split(",")))


def test_background_of_integers_and_black_still_pass():
    from spheremap.cli import _background_option

    assert _background_option("1,1,1") == (1, 1, 1)
    assert _background_option("0.0,0.0,0.0") == (0, 0, 0)
    assert _background_option("128,64.0,255") == (128, 64, 255)
    assert _background_option("#ff8000") == (255, 128, 0)


# ---------------------------------------------------------------------------
# 12: a positional mesh, and a size that starts with '-'


def test_render_takes_the_mesh_as_a_positional_argument(tmp_path):
    obj = tmp_path / "tet.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    from spheremap import cli as module

    args = module._parser().parse_args(["render", str(obj)])
    assert args.mesh_file == str(obj)
    args = module._parser().parse_args(["turntable", "torus", "--frames", "2"])
    assert args.mesh_file == "torus"
    one_line_error(cli("render", obj, "--mesh", "knot", "-o", tmp_path / "o.png"), "give the mesh once", status=2)


def test_a_negative_size_gets_a_hint(tmp_path):
    line = one_line_error(cli("render", "--size", "-5x5", "-o", tmp_path / "o.png"), "--size", status=2)
    assert "--size=-5x5" in line and "positive" in line, line
    line = one_line_error(cli("render", "--size=-5x5", "-o", tmp_path / "o.png"), "--size", status=2)
    assert "must be positive" in line, line
    line = one_line_error(cli("render", "--eye", "-1,0,4", "-o", tmp_path / "o.png"), "--eye", status=2)
    assert "--eye=-1,0,4" in line, line


# ---------------------------------------------------------------------------
# 11: one normals default


def _box():
    import itertools

    corners = np.array(list(itertools.product([0, 1], repeat=3)), np.float64)
    faces = []
    for axis in range(3):
        for side in (0, 1):
            quad = [i for i, c in enumerate(corners) if c[axis] == side]
            a, b, c, d = sorted(quad, key=lambda i: np.arctan2(*(corners[i] - 0.5)[[j for j in range(3) if j != axis]]))
            for tri in ([a, b, c], [a, c, d]):
                e = np.cross(corners[tri[1]] - corners[tri[0]], corners[tri[2]] - corners[tri[0]])
                outward = (corners[tri].mean(axis=0) - 0.5) @ e > 0
                faces.append(tri if outward else tri[::-1])
    return corners, np.array(faces)


def test_a_box_built_through_the_api_keeps_flat_faces_as_mesh_load_does(tmp_path):
    v, t = _box()
    mesh = spheremap.Mesh(v, None, t)
    assert len(mesh) == 24  # each corner split into one vertex per face
    np.testing.assert_array_equal(mesh.vertices[:8], v.astype(np.float32))  # the given vertices keep their index
    for tri in mesh.triangles:  # every corner's normal is its face's normal
        e = np.cross(*(mesh.vertices[tri[1:]] - mesh.vertices[tri[0]]))
        for k in tri:
            np.testing.assert_allclose(mesh.normals[k], e / np.linalg.norm(e), atol=1e-6)
    trimesh = pytest.importorskip("trimesh")
    trimesh.Trimesh(v, t, process=False).export(tmp_path / "box.obj")
    loaded = spheremap.Mesh.load(tmp_path / "box.obj")
    assert len(loaded) == len(mesh)
    assert sorted(map(tuple, np.round(loaded.normals, 6))) == sorted(map(tuple, np.round(mesh.normals, 6)))
    smooth = spheremap.Mesh(v, None, t, crease_angle=180)
    assert len(smooth) == 8


def test_a_smooth_mesh_and_unused_vertices_keep_their_indices():
    mesh = spheremap.Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [7, 7, 7]], None, [[0, 1, 2], [0, 2, 3]])
    assert len(mesh) == 5
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mesh.normals, [[0, 0, 1]] * 4 + [[0, 0, 0]])
    mesh.normals = [[1, 0, 0]] * 5
    mesh.normals = None
    np.testing.assert_array_equal(mesh.normals[:4], [[0, 0, 1]] * 4)
    v, t = _box()
    box = spheremap.Mesh(v, [[0, 0, 1]] * 8, t)
    with pytest.raises(ValueError, match="make a new Mesh"):
        box.normals = None


def test_mesh_load_turns_a_z_up_file_as_the_command_does(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "z.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 0 2\nvn 0 -1 0\nvn 0 -1 0\nvn 0 -1 0\nf 1//1 2//2 3//3\n")
    up = spheremap.Mesh.load(tmp_path / "z.obj", up_axis="z")
    np.testing.assert_allclose(up.vertices, [[0, 0, 0], [1, 0, 0], [0, 2, 0]])
    np.testing.assert_allclose(up.normals, [[0, 0, 1]] * 3)  # the file's front (-y) faces +z
    same = spheremap.Mesh.load(tmp_path / "z.obj")
    np.testing.assert_allclose(same.vertices, [[0, 0, 0], [1, 0, 0], [0, 0, 2]])
    with pytest.raises(ValueError, match="up_axis must be one of 'y', 'z'"):
        spheremap.Mesh.load(tmp_path / "z.obj", up_axis="x")


# ---------------------------------------------------------------------------
# 8: mesh parse errors name the file's kind and the line


@pytest.mark.parametrize("name, text, words", [
    ("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n", ["an OBJ file", "line 3", "'v 0 1 x'"]),
    ("faces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", ["an OBJ file", "line 4", "vertex 9"]),
    ("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n", ["an OFF file", "line 5", "vertex 2"]),
    ("head.off", "FOO\n3 1 0\n", ["an OFF file", "line 1", "'OFF'"]),
])
def test_mesh_parse_errors_name_the_kind_and_the_line(tmp_path, name, text, words):
    pytest.importorskip("trimesh")
    (tmp_path / name).write_text(text)
    try:
        spheremap.Mesh.load(tmp_path / name)
    except ValueError as exc:
        message = str(exc)
    else:
        pytest.fail(f"{name} was read")
    assert message.startswith(f"cannot read {tmp_path / name} as a mesh: "), message
    for w in words:
        assert w in message, message
    assert "\n" not in message


def test_a_binary_mesh_error_names_the_kind(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "b.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n"
                                     b"property float x\nend_header\n\x00\x01")
    with pytest.raises(ValueError, match="a PLY file"):
        spheremap.Mesh.load(tmp_path / "b.ply")


# ---------------------------------------------------------------------------
# 22: a Texture's texels cannot change under it


def test_texture_image_cannot_be_made_writeable():
    env = np.full((8, 8, 3), 40, np.uint8)
    tx = spheremap.Texture(env)
    with pytest.raises(ValueError):
        tx.image.flags.writeable = True
    base = tx.image
    while isinstance(base.base, np.ndarray):
        base = base.base
        with pytest.raises(ValueError):
            base.flags.writeable = True
    with pytest.raises(ValueError):
        tx.image[:] = 255
    copy = pickle.loads(pickle.dumps(tx))
    np.testing.assert_array_equal(copy.image, env)
    env[:] = 255  # the caller's array is not the texture's
    np.testing.assert_array_equal(tx.image, 40)


def test_mesh_and_cached_arrays_cannot_be_made_writeable():
    mesh = spheremap.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], None, [[0, 1, 2]])
    for a in (mesh.vertices, mesh.normals, mesh.triangles, spheremap.Transform().matrix,
              spheremap.default_environment(16)):
        with pytest.raises(ValueError):
            a.flags.writeable = True
    again = pickle.loads(pickle.dumps(mesh))
    with pytest.raises(ValueError):
        again.vertices.flags.writeable = True


# ---------------------------------------------------------------------------
# 23: a 1x1 map renders with either background


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 3, 3), (3, 1, 4)])
def test_a_one_texel_map_renders_with_the_environment_background(shape):
    env = np.zeros(shape, np.uint8)
    env[...] = 123
    v, n, t, _, options = _quad()
    options["size"] = (16, 16)
    options["projection"] = spheremap.camera.frustum(-2, 2, -2, 2, 1, 10)  # the quad leaves a margin
    plain = spheremap.render(v, n, t, env, background=(123, 123, 123), **options)
    behind = spheremap.render(v, n, t, env, background="environment", **options)
    np.testing.assert_array_equal(behind, plain)
    np.testing.assert_array_equal(spheremap.Environment.from_sphere_map(env).sample([[0, 0, -1]])[0],
                                  env[0, 0].astype(np.float32) / 255)


# ---------------------------------------------------------------------------
# 16: the main job's output is ignored by git


def test_the_main_jobs_outputs_are_git_ignored():
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    for name in ("spheremap.png", "turntable.gif"):
        done = subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", name])
        assert done.returncode == 0, f"{name} is not ignored"


def test_the_sky_of_huge_and_tiny_directions_is_the_sky_of_their_direction():
    from spheremap import reference

    want = spheremap.default_sky([[1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
    for scale in (1e200, 1e-200):
        d = np.array([[1.0, 1.0, 0.0], [0.0, -1.0, 1.0]]) * scale
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            np.testing.assert_allclose(spheremap.default_sky(d), want, atol=1e-6)
            np.testing.assert_allclose(reference.default_sky(d), want, atol=1e-6)


# ---------------------------------------------------------------------------
# 13: a photograph or a matcap as --env: a plain background, said in a note


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    d = tmp_path_factory.mktemp("maps")
    rng = np.random.default_rng(27)
    spheremap.save_image(d / "photo.png", rng.integers(0, 256, (128, 128, 3), dtype=np.uint8))
    g = np.linspace(0, 1, 128)
    a, b = np.meshgrid(g, g)
    spheremap.save_image(d / "gradient.png", np.stack([a, b, a * b], -1))
    spheremap.save_image(d / "sky.png", spheremap.default_environment(1024))
    x, y = np.meshgrid(np.linspace(-1, 1, 128), np.linspace(1, -1, 128))
    lit = np.clip(0.2 + 0.8 * np.sqrt(np.clip(1 - x ** 2 - y ** 2, 0, 1)) * (0.6 + 0.4 * y), 0, 1)
    matcap = np.where((x ** 2 + y ** 2 <= 1)[..., None], lit[..., None] * [0.9, 0.6, 0.4], 0.1)
    spheremap.save_image(d / "matcap.png", matcap)
    return d


@pytest.mark.parametrize("name, why", [
    ("photo.png", "not a mirror-ball image"),
    ("gradient.png", "not a mirror-ball image"),
    ("matcap.png", "stretched over"),
    ("sky.png", "stretched over"),  # 1024 texels across: its outer 11 behind a 512 picture
])
def test_a_sphere_map_that_cannot_show_its_world_gets_a_plain_background(maps, tmp_path, name, why):
    out = tmp_path / "o.png"
    size = "512" if name == "sky.png" else "96"
    done = cli("render", "--env", maps / name, "--size", size, "-o", out)
    assert done.returncode == 0, done.stderr
    note = done.stderr.strip().splitlines()
    assert len(note) == 1 and note[0].startswith("spheremap render: note: ") and why in note[0], done.stderr
    colour = tuple(int(c) for c in re.search(r"mean colour \((\d+),(\d+),(\d+)\)", note[0]).groups())
    image = spheremap.load_image(out)
    assert tuple(image[0, 0]) == colour and tuple(image[-1, -1]) == colour
    done = cli("render", "--env", maps / name, "--size", size, "--background", "environment", "-o", out)
    assert done.returncode == 0 and done.stderr == "", done.stderr


def test_a_wide_view_of_a_large_mirror_ball_map_keeps_the_environment_behind(maps, tmp_path):
    done = cli("render", "--env", maps / "sky.png", "--size", "128", "--fov", "150", "-o", tmp_path / "o.png")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    image = spheremap.load_image(tmp_path / "o.png")
    assert len(np.unique(image[:8, :8].reshape(-1, 3), axis=0)) > 1  # the sky, not one colour


def test_the_background_rule_on_maps_made_by_spheremap():
    from spheremap.cli import _plain_background_reason

    camera = spheremap.Camera(fovy=35)
    ball = spheremap.Environment.from_function(lambda d: 0.5 + 0.5 * d).sphere_map(512)
    assert "stretched over" in _plain_background_reason(ball, camera, (512, 512))
    assert _plain_background_reason(ball, spheremap.Camera(fovy=150), (256, 256)) is None
    assert "orthographic" in _plain_background_reason(ball, spheremap.Camera(orthographic=True), (64, 64))


# ---------------------------------------------------------------------------
# 5: Ctrl-C during a dask turntable: one line, status 130, and --resume goes on


def test_ctrl_c_during_a_dask_turntable_is_one_line_and_resume_finishes(tmp_path):
    pytest.importorskip("distributed")
    import signal
    import time

    frames = tmp_path / "fd"
    command = [sys.executable, "-m", "spheremap.cli", "turntable", "--frames", "40", "--size", "96",
               "--frames-dir", str(frames), "--workers", "2", "-o", str(tmp_path / "spin.gif")]
    env = {k: v for k, v in os.environ.items() if k != "SPHEREMAP_DEBUG"}
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and not list(frames.glob("frame-*.png")):
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole foreground group
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["spheremap turntable: interrupted"], err
    done = subprocess.run(command + ["--resume"], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    assert len(list(frames.glob("frame-*.png"))) == 40 and (tmp_path / "spin.gif").stat().st_size > 0


# ---------------------------------------------------------------------------
# Fuzzing: the profiles, and the nightly run's 1e6 cases


def test_the_hypothesis_profiles_are_registered_as_documented():
    from hypothesis import settings

    import fuzzing

    ci = settings.get_profile("ci")
    assert ci.derandomize and ci.database is None and ci.max_examples == fuzzing.CI_EXAMPLES
    long = settings.get_profile("long")
    assert not long.derandomize and long.max_examples == fuzzing.LONG_EXAMPLES
    import test_fuzz_api
    import test_render_fuzz

    fuzz = [name for module in (test_fuzz_api, test_render_fuzz) for name, f in vars(module).items()
            if name.startswith("test_") and hasattr(f, "hypothesis")]
    assert len(fuzz) == fuzzing.FUZZ_TESTS, fuzz
    assert fuzzing.FUZZ_TESTS * fuzzing.LONG_EXAMPLES >= 1_000_000


def test_the_long_profile_gives_each_fuzz_test_its_share_of_1e6(monkeypatch):
    import fuzzing

    monkeypatch.delenv("SPHEREMAP_FUZZ_EXAMPLES", raising=False)
    monkeypatch.setenv("HYPOTHESIS_PROFILE", "long")
    assert fuzzing.examples(150) == fuzzing.LONG_EXAMPLES == 111_112
    monkeypatch.setenv("HYPOTHESIS_PROFILE", "ci")
    assert fuzzing.examples(150) == 150
    monkeypatch.setenv("SPHEREMAP_FUZZ_EXAMPLES", "7")
    assert fuzzing.examples(150) == 7
