"""spheremap.dask on a real cluster started here: worker processes on this machine, killed on purpose.

Every test that kills something checks the end result against the
single-process answer: each frame present, decoding, equal to
``Scene.render`` in this process and written once; no temporary file left.
The full-disk and read-only tests mount a small tmpfs, which needs root;
elsewhere they skip.
"""

from __future__ import annotations

import importlib
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest


def _need(module):
    """Import ``module``; outside CI a missing optional dependency skips, in CI it fails."""
    if os.environ.get("CI"):
        return importlib.import_module(module)
    return pytest.importorskip(module)


da = _need("dask.array")
distributed = _need("distributed")
import spheremap  # noqa: E402
import spheremap.dask as smd  # noqa: E402
from spheremap import _frames  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SIZE = 48


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        env={"SPHEREMAP_NUM_THREADS": "1"},
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _scene():
    """The built-in knot in an eye-fixed sphere map: each frame costs a render, not a map build."""
    scene = spheremap.default_scene()
    scene.envmap = scene.sphere_map()
    return scene


def _cameras(scene, count):
    return [scene.camera.orbited(360.0 * k / count) for k in range(count)]


def _expected(scene, cameras, **options):
    out = []
    for cam in cameras:
        s = spheremap.Scene(scene.mesh, cam, scene.transform, envmap=scene.envmap)
        out.append(s.render(**options))
    return out


def _check_batch(folder, paths, expected):
    names = sorted(os.listdir(folder))
    assert names == sorted(p.name for p in paths), names  # every frame once, nothing else (no temporary file)
    for path, want in zip(paths, expected):
        got = spheremap.load_image(path)
        np.testing.assert_array_equal(got, want)


def _worker_pids(client):
    return sorted(client.run(os.getpid).values())


def _wait_for_workers(client, count, timeout=60):
    deadline = time.monotonic() + timeout
    while len(client.scheduler_info()["workers"]) < count:
        assert time.monotonic() < deadline, "the nanny did not restart the killed worker"
        time.sleep(0.2)


def _wait_for_files(folder, count, timeout=120, pattern="frame-*.png"):
    deadline = time.monotonic() + timeout
    while len(list(Path(folder).glob(pattern))) < count:
        assert time.monotonic() < deadline, f"fewer than {count} frames after {timeout} s"
        time.sleep(0.05)


# ---------------------------------------------------------------------------
# Pickling: arrays once, caches never


def _nbytes(*arrays):
    return sum(np.asarray(a).nbytes for a in arrays)


def test_scene_camera_environment_pickle_small_and_fresh():
    scene = _scene()
    arrays = _nbytes(scene.mesh.vertices, scene.mesh.normals, scene.mesh.triangles, scene.envmap)
    before = len(pickle.dumps(scene))
    assert before <= arrays + 4096, (before, arrays)
    scene.render(SIZE)
    scene.texcoords()
    scene.texcoords(mapping="matcap")
    assert len(pickle.dumps(scene)) == before  # the caches stay behind
    loaded = pickle.loads(pickle.dumps(scene))
    assert loaded.stats == {"texcoords": 0, "sphere_maps": 0}
    assert loaded.mesh.version != scene.mesh.version and loaded.camera.version != scene.camera.version
    assert not loaded.mesh.vertices.flags.writeable
    np.testing.assert_array_equal(loaded.render(SIZE), scene.render(SIZE))
    assert len(pickle.dumps(scene.camera)) < 1024 and len(pickle.dumps(scene.transform)) < 1024

    panorama = np.random.default_rng(0).random((64, 128, 3), dtype=np.float32)
    env = spheremap.Environment.from_equirect(panorama)
    size = len(pickle.dumps(env))
    assert size <= panorama.nbytes + 2048, (size, panorama.nbytes)  # not its mip levels
    back = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(back.sphere_map(32), env.sphere_map(32))
    faces = np.random.default_rng(1).random((6, 16, 16, 3), dtype=np.float32)
    cube = spheremap.Environment.from_cube(faces)
    assert len(pickle.dumps(cube)) <= faces.nbytes + 4096
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(cube)).equirect(32), cube.equirect(32))


# ---------------------------------------------------------------------------
# Texture coordinates through the cluster


def _slow(block):
    time.sleep(0.15)
    return block


def test_texcoords_survive_a_killed_worker(client):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    rng = np.random.default_rng(7)
    p = rng.normal(size=(48_000, 3)).astype(np.float32) - [0, 0, 3]
    n = rng.normal(size=(48_000, 3)).astype(np.float32)
    want = spheremap.sphere_texcoords(p, n, precision="fast")
    pd = da.from_array(p, chunks=(1000, 3)).map_blocks(_slow, dtype=p.dtype)  # 48 tasks of 0.15 s on 2 workers
    st = smd.sphere_texcoords(pd, da.from_array(n, chunks=(1000, 3)), precision="fast")
    future = client.compute(st)
    time.sleep(1.5)
    assert not future.done()
    os.kill(_worker_pids(client)[0], signal.SIGKILL)
    got = future.result(timeout=120)
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    _wait_for_workers(client, 2)


# ---------------------------------------------------------------------------
# Frames


def test_frames_equal_single_process_renders_in_camera_order(client, tmp_path):
    scene = _scene()
    cams = _cameras(scene, 5)
    seen = []
    paths = smd.render_frames(scene, cams, tmp_path / "out", client=client, size=SIZE, supersample=2,
                              progress=lambda done, total: seen.append((done, total)))
    assert paths == [tmp_path / "out" / f"frame-{k:05d}.png" for k in range(5)]
    _check_batch(tmp_path / "out", paths, _expected(scene, cams, size=SIZE, supersample=2))
    assert seen[0] == (0, 5) and seen[-1] == (5, 5) and [d for d, _ in seen] == list(range(6))

    # Rerun: complete frames are kept as they are (same file, not rewritten) ...
    stamps = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in paths}
    seen.clear()
    again = smd.render_frames(scene, cams, tmp_path / "out", client=client, size=SIZE, supersample=2,
                              progress=lambda done, total: seen.append((done, total)))
    assert again == paths and seen == [(5, 5)]
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in paths} == stamps
    # ... a truncated frame, one of another size and a stale temporary file are redone or removed
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) // 2])
    spheremap.save_image(paths[3], np.zeros((SIZE, SIZE + 1, 3), np.uint8))
    _frames.temp_name(paths[4], "deadbeef").write_bytes(b"half")
    smd.render_frames(scene, cams, tmp_path / "out", client=client, size=SIZE, supersample=2)
    _check_batch(tmp_path / "out", paths, _expected(scene, cams, size=SIZE, supersample=2))
    for k in (0, 2, 4):
        assert (paths[k].stat().st_ino, paths[k].stat().st_mtime_ns) == stamps[paths[k]]
    # overwrite=True renders all again
    smd.render_frames(scene, cams, tmp_path / "out", client=client, size=SIZE, supersample=2, overwrite=True)
    assert all((p.stat().st_ino, p.stat().st_mtime_ns) != stamps[p] for p in paths)  # (an inode number alone can be reused)


def test_the_scene_goes_to_the_workers_once_per_batch(client, tmp_path, monkeypatch):
    scene = _scene()
    calls = {"scatter": [], "submit": []}
    real_scatter, real_submit = client.scatter, client.submit

    def scatter(data, **kw):
        calls["scatter"].append((data, kw))
        return real_scatter(data, **kw)

    def submit(fn, *args, **kw):
        calls["submit"].append(args)
        return real_submit(fn, *args, **kw)

    monkeypatch.setattr(client, "scatter", scatter)
    monkeypatch.setattr(client, "submit", submit)
    smd.render_frames(scene, _cameras(scene, 4), tmp_path, client=client, size=16)
    assert len(calls["scatter"]) == 1 and calls["scatter"][0][0] is scene and calls["scatter"][0][1]["broadcast"]
    assert len(calls["submit"]) == 4
    for args in calls["submit"]:
        assert isinstance(args[0], distributed.Future)  # the scattered scene, by reference
        assert len(pickle.dumps(args[1:])) < 4096  # a camera, a transform, a path, the options: no arrays


def test_turntable_transforms_and_names(client, tmp_path):
    scene = _scene()
    spins = [scene.transform.then(spheremap.Transform.rotation(40.0 * k, [0, 1, 0])) for k in range(3)]
    paths = smd.render_frames(scene, [scene.camera] * 3, tmp_path, client=client, name="t{index}.png",
                              transforms=spins, size=(SIZE, SIZE // 2), mode="pixel")
    assert [p.name for p in paths] == ["t0.png", "t1.png", "t2.png"]
    for path, spin in zip(paths, spins):
        want = spheremap.Scene(scene.mesh, scene.camera, spin, envmap=scene.envmap).render((SIZE, SIZE // 2), mode="pixel")
        np.testing.assert_array_equal(spheremap.load_image(path), want)


def test_world_fixed_environment_frames_equal_single_process_renders(client, tmp_path):
    env = spheremap.Environment.from_function(lambda d: 0.5 + 0.5 * d)
    scene = spheremap.Scene(spheremap.torus_mesh(), spheremap.Camera([0, 1.5, 3.5]), envmap=env, envmap_size=32)
    spins = [spheremap.Transform.rotation(30.0 * k, [0, 1, 0]) for k in range(3)]
    cams = [scene.camera, scene.camera, scene.camera.orbited(50)]  # two views share a sphere map
    paths = smd.render_frames(scene, cams, tmp_path, client=client, transforms=spins, size=40)
    for path, cam, spin in zip(paths, cams, spins):
        want = spheremap.Scene(scene.mesh, cam, spin, envmap=env, envmap_size=32).render(40)
        np.testing.assert_array_equal(spheremap.load_image(path), want)


def test_bad_arguments_fail_before_any_work(client, tmp_path):
    scene = _scene()
    cams = _cameras(scene, 2)
    with pytest.raises(TypeError, match="scene must be a spheremap.Scene"):
        smd.render_frames(object(), cams, tmp_path, client=client)
    with pytest.raises(TypeError, match=r"cameras\[1\] must be a spheremap.Camera"):
        smd.render_frames(scene, [cams[0], "x"], tmp_path, client=client)
    with pytest.raises(ValueError, match="name must give each frame its own file name"):
        smd.render_frames(scene, cams, tmp_path, client=client, name="same.png")
    with pytest.raises(ValueError, match="name must be a format string"):
        smd.render_frames(scene, cams, tmp_path, client=client, name="f-{frame}.png")
    with pytest.raises(ValueError, match="without a folder"):
        smd.render_frames(scene, cams, tmp_path, client=client, name="a/{index}.png")
    with pytest.raises(ValueError, match="Pillow knows no format"):
        smd.render_frames(scene, cams, tmp_path, client=client, name="{index}.nope")
    with pytest.raises(ValueError, match="transforms must have one entry per camera"):
        smd.render_frames(scene, cams, tmp_path, client=client, transforms=[scene.transform])
    with pytest.raises(TypeError, match="client must be None, a scheduler address"):
        smd.render_frames(scene, cams, tmp_path, client=3)
    with pytest.raises(ValueError, match="size must be positive"):
        smd.render_frames(scene, cams, tmp_path, client=client, size=0)
    with pytest.raises(ValueError, match="mode must be one of"):  # found by Scene.render on a worker
        smd.render_frames(scene, cams, tmp_path / "m", client=client, size=8, mode="wire")
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError, match="cannot make the frame folder"):
        smd.render_frames(scene, cams, tmp_path / "file" / "sub", client=client, size=8)
    assert sorted(os.listdir(tmp_path)) == ["file", "m"] and os.listdir(tmp_path / "m") == []


def test_a_worker_killed_mid_batch_is_survived(client, tmp_path):
    scene = _scene()
    cams = _cameras(scene, 16)
    options = dict(size=160, supersample=3)
    future_paths = client.submit(lambda: None)  # warm the connection
    future_paths.result()
    import threading

    result = {}

    def batch():
        result["paths"] = smd.render_frames(scene, cams, tmp_path, client=client, **options)

    runner = threading.Thread(target=batch)
    runner.start()
    _wait_for_files(tmp_path, 2)
    victim = _worker_pids(client)[0]
    os.kill(victim, signal.SIGKILL)
    runner.join(timeout=300)
    assert not runner.is_alive() and "paths" in result
    assert len(list(tmp_path.glob("frame-*.png"))) == 16
    _check_batch(tmp_path, result["paths"], _expected(scene, cams, **options))
    _wait_for_workers(client, 2)
    assert victim not in _worker_pids(client)


CLIENT_SCRIPT = textwrap.dedent(
    """
    import sys
    import spheremap, spheremap.dask
    scene = spheremap.default_scene()
    scene.envmap = scene.sphere_map()
    cams = [scene.camera.orbited(360.0 * k / 24) for k in range(24)]
    spheremap.dask.render_frames(scene, cams, sys.argv[1], workers=1, size=160, supersample=3)
    """
)


def test_a_killed_client_resumes_without_redoing_finished_frames(client, tmp_path):
    folder = tmp_path / "frames"
    env = dict(os.environ, SPHEREMAP_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-c", CLIENT_SCRIPT, str(folder)], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_files(folder, 3)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and the cluster it started
        proc.wait()
    finished = sorted(folder.glob("frame-*.png"))
    assert 3 <= len(finished) < 24
    stamps = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in finished}
    scene = _scene()
    cams = [scene.camera.orbited(360.0 * k / 24) for k in range(24)]
    seen = []
    paths = smd.render_frames(scene, cams, folder, client=client, size=160, supersample=3,
                              progress=lambda done, total: seen.append(done))
    assert seen[0] >= len(finished)  # kept, counted as done from the start
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in finished} == stamps
    _check_batch(folder, paths, _expected(scene, cams, size=160, supersample=3))


# ---------------------------------------------------------------------------
# A full disk and a read-only folder


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs of 96 KiB mounted in tmp_path (root only)."""
    where = tmp_path / "disk"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(where)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    yield where
    subprocess.run(["umount", "-l", str(where)], check=False)


def test_a_full_disk_gives_one_clear_error_and_keeps_earlier_frames(client, small_disk):
    scene = spheremap.default_scene()
    # noise compresses badly: each PNG is about 27 KiB, so three fit
    scene.envmap = np.random.default_rng(0).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    cams = _cameras(scene, 12)
    with pytest.raises(OSError, match="No space left on device") as info:
        smd.render_frames(scene, cams, small_disk, client=client, size=96, filter="nearest")
    assert str(small_disk) in str(info.value)
    time.sleep(0.5)  # cancelled frames that were already running finish or fail by now
    written = sorted(small_disk.glob("frame-*.png"))
    assert 1 <= len(written) < 12
    assert all(not n.startswith(".") for n in os.listdir(small_disk))  # no temporary file left
    for path in written:
        assert _frames.is_complete(path, (96, 96))
        k = int(path.stem.split("-")[1])
        want = _expected(scene, [cams[k]], size=96, filter="nearest")[0]
        np.testing.assert_array_equal(spheremap.load_image(path), want)


def test_a_read_only_folder_fails_before_rendering(client, small_disk):
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    scene = _scene()
    with pytest.raises(OSError, match=f"cannot write frames to {small_disk}: Read-only file system"):
        smd.render_frames(scene, _cameras(scene, 2), small_disk, client=client, size=8)


def test_partial_writes_leave_the_old_file(tmp_path, monkeypatch):
    """write_atomic: a failing write leaves neither a temporary file nor a damaged frame."""
    path = tmp_path / "f.png"
    first = np.full((4, 4, 3), 7, np.uint8)
    _frames.write_atomic(path, first)

    def fail(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match=f"cannot write {path}: No space left on device"):
        _frames.write_atomic(path, np.zeros((4, 4, 3), np.uint8))
    monkeypatch.undo()
    assert os.listdir(tmp_path) == ["f.png"]
    np.testing.assert_array_equal(spheremap.load_image(path), first)


# ---------------------------------------------------------------------------
# The command line


def _cli(*args, timeout=300):
    env = {k: v for k, v in os.environ.items() if k != "SPHEREMAP_DEBUG"}
    return subprocess.run([sys.executable, "-m", "spheremap.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout)


def test_cli_turntable_through_a_cluster_and_resume(client, tmp_path):
    address = client.scheduler.address
    frames = tmp_path / "frames"
    common = ["turntable", "--frames", "4", "--size", "24", "--envmap-size", "16", "--supersample", "1"]
    done = _cli(*common, "--frames-dir", frames, "--scheduler", address, "-o", tmp_path / "a.gif")
    assert done.returncode == 0, done.stderr
    assert "4 frames" in done.stdout and "frames in" in done.stdout
    pngs = sorted(frames.glob("frame-*.png"))
    assert [p.name for p in pngs] == [f"frame-{k:05d}.png" for k in range(4)]
    # the GIF is the frames; the same as the one-process command's
    local = _cli(*common, "-o", tmp_path / "b.gif")
    assert local.returncode == 0, local.stderr
    from PIL import Image, ImageSequence

    def gif_frames(path):
        with Image.open(path) as im:
            return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]

    a, b = gif_frames(tmp_path / "a.gif"), gif_frames(tmp_path / "b.gif")
    assert len(a) == 4 and all(np.array_equal(x, y) for x, y in zip(a, b))
    stamps = [(p.stat().st_ino, p.stat().st_mtime_ns) for p in pngs]
    pngs[2].write_bytes(pngs[2].read_bytes()[:40])
    done = _cli(*common, "--frames-dir", frames, "--scheduler", address, "--resume", "-o", tmp_path / "c.gif")
    assert done.returncode == 0, done.stderr
    assert [(p.stat().st_ino, p.stat().st_mtime_ns) == s for p, s in zip(pngs, stamps)] == [True, True, False, True]
    assert gif_frames(tmp_path / "c.gif")[2].tolist() == a[2].tolist()


def test_cli_dask_options_need_frames_dir(tmp_path):
    done = _cli("turntable", "--workers", "2", "-o", tmp_path / "a.gif")
    assert done.returncode == 2 and "--workers needs --frames-dir" in done.stderr
    done = _cli("turntable", "--workers", "2", "--scheduler", "tcp://x:1", "--frames-dir", tmp_path, "-o", tmp_path / "a.gif")
    assert done.returncode == 2 and "not allowed with" in done.stderr


def test_cli_without_dask_says_what_to_install(tmp_path):
    launcher = "import sys; sys.modules['dask'] = None; sys.modules['dask.array'] = None\n" \
               "from spheremap.cli import main; sys.exit(main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", launcher, "turntable", "--frames", "2", "--frames-dir", str(tmp_path),
                           "-o", str(tmp_path / "a.gif")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "spheremap[dask]" in lines[0], done.stderr
    # the core package itself never imports dask
    core = subprocess.run([sys.executable, "-c", "import sys, spheremap, spheremap.cli; print('dask' in sys.modules)"],
                          capture_output=True, text=True, timeout=120)
    assert core.stdout.strip() == "False", core.stderr
