"""Allocation failures in the compiled core are MemoryError, never an abort; PNG bombs are refused.

Issue 27, items 17 and 18. Each case runs in a child interpreter under an
address-space limit (``RLIMIT_AS``) set relative to what the child has
mapped already, so that the limit falls where the case needs it on any
machine: an abort (exit 134) fails the test with the child's status. The
big buffers are address space only (zeroed pages or reservations that
fail), so the cases need little real memory.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest

import spheremap

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="address-space limit through RLIMIT_AS")

PRELUDE = """
import json, resource, sys
import numpy as np
import spheremap

MB = 1 << 20

def mapped():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * resource.getpagesize()

def limit_to(extra):
    # What is mapped now plus `extra` bytes.
    limit = mapped() + int(extra)
    resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))

def unlimit():
    resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))

def attempt(call):
    try:
        call()
        return "made"
    except MemoryError as exc:
        return "MemoryError: " + str(exc)

def done(**result):
    print(json.dumps(result), flush=True)
"""


def run_child(body: str, timeout: float = 300) -> dict:
    """PRELUDE + body in a fresh interpreter; the JSON line it printed last.

    glibc's allocator is told to map every block of 64 kB or more on its
    own, so that each buffer counts against the limit when it is made
    (blocks carved from a thread's arena, reserved earlier, would not)."""
    env = dict(os.environ, MALLOC_MMAP_THRESHOLD_="65536")
    done = subprocess.run(
        [sys.executable, "-c", PRELUDE + textwrap.dedent(body)], capture_output=True, text=True, timeout=timeout,
        env=env,
    )
    assert done.returncode == 0, f"the child died with status {done.returncode}: {done.stderr[-800:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_refine_whose_output_cannot_be_allocated_raises_memory_error():
    """refine(level=40) of a 64x128 sphere makes 26M triangles (about 1.9 GB
    with the tasks' own buffers): under 1 GB more it is a MemoryError, from
    `refine` and from `render(refine=40)`, and the process goes on."""
    result = run_child(
        """
        m = spheremap.sphere_mesh(stacks=64, slices=128)
        mv = np.eye(4); mv[2, 3] = -3.0
        proj = spheremap.camera.frustum(-0.5, 0.5, -0.5, 0.5, 1.0, 10.0)
        small = spheremap.refine(m.vertices, m.normals, m.triangles, level=2)
        limit_to(1000 * MB)
        outcomes = [
            attempt(lambda: spheremap.refine(m.vertices, m.normals, m.triangles, level=40)),
            attempt(lambda: spheremap.render(m.vertices, m.normals, m.triangles, np.zeros((8, 8, 3), np.uint8),
                                             modelview=mv, projection=proj, size=64, refine=40)),
        ]
        again = spheremap.refine(m.vertices, m.normals, m.triangles, level=2)
        done(outcomes=outcomes, usable=all(np.array_equal(a, b) for a, b in zip(small, again)))
        """
    )
    assert result["usable"]
    assert all(o.startswith("MemoryError") for o in result["outcomes"]), result


def test_prepared_mesh_whose_copy_cannot_be_allocated_raises_memory_error():
    """PreparedMesh copies its arrays: 40M vertices (960 MB of positions and
    normals) under 400 MB more is a MemoryError naming what was copied."""
    result = run_child(
        """
        count = 40_000_000
        v = np.zeros((count, 3), np.float32)  # zeroed pages: address space, not memory
        n = np.zeros((count, 3), np.float32)
        t = np.zeros((1, 3), np.int64)
        limit_to(400 * MB)
        outcome = attempt(lambda: spheremap.PreparedMesh(v, n, t))
        unlimit()
        ok = spheremap.PreparedMesh(v[:3], n[:3], np.array([[0, 1, 2]])).vertex_count == 3
        done(outcome=outcome, usable=bool(ok))
        """
    )
    assert result["usable"]
    assert result["outcome"].startswith("MemoryError") and "mesh" in result["outcome"], result


# The sphere map of a 16384 size: 3.2 GB of output (float32 RGB), then 1 GiB
# of sample counts per texel, then each task's row of samples (about a
# million samples at 16 a side in the middle rows, 15 MB at the top).
OUTPUT = 16384 * 16384 * 3 * 4
COUNTS = 16384 * 16384 * 4


@pytest.mark.parametrize(
    "extra, where",
    [
        pytest.param(1000 << 20, "the output", id="1 GB: the output"),
        pytest.param(OUTPUT + (500 << 20), "the sample counts", id="output + 0.5 GB: the sample counts"),
        pytest.param(OUTPUT + COUNTS + (4 << 20), "a row's samples", id="output + counts + 4 MB: the rows"),
    ],
)
@pytest.mark.parametrize("source", ["equirect", "function"])
def test_sphere_map_whose_buffers_cannot_be_allocated_raises_memory_error(source, extra, where):
    """Every buffer of a 16384 sphere map is allocated fallibly, whichever fails first.

    Were a limit to leave room for the whole conversion (hours of work), the
    child interrupts itself after 60 s and the test fails at once."""
    make = {
        "equirect": "lambda: spheremap.sphere_map_from_equirect(pano, size=16384, samples=16)",
        "function": "lambda: spheremap.Environment.from_function(lambda d: (0.5 + 0.5 * d).astype(np.float32))"
        ".sphere_map(16384, samples=16)",
    }[source]
    result = run_child(
        f"""
        spheremap.set_num_threads(2)
        pano = np.full((32, 64, 3), 0.5, np.float32)
        small = spheremap.sphere_map_from_equirect(pano, size=64)
        import os, signal, threading
        guard = threading.Timer(60, lambda: os.kill(os.getpid(), signal.SIGINT))
        guard.start()
        limit_to({extra})
        try:
            outcome = attempt({make})
        except KeyboardInterrupt:
            outcome = "still running after 60 s: the limit left room for the work"
        guard.cancel()
        unlimit()
        done(outcome=outcome, usable=bool(np.array_equal(spheremap.sphere_map_from_equirect(pano, size=64), small)))
        """,
        timeout=600,
    )
    assert result["usable"]
    assert result["outcome"].startswith("MemoryError"), (where, result)


def _png(width: int, height: int, rows: int) -> bytes:
    """An 8-bit RGB PNG header declaring width x height, over `rows` rows of zeros."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    z = zlib.compressobj(9)
    row = bytes(1 + 3 * width)  # filter byte 0, then the samples
    data = b"".join(z.compress(row) for _ in range(rows)) + z.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def test_png_too_large_for_memory_raises_memory_error(tmp_path):
    """A valid 12000x12000 PNG (432 MB decoded, under the pixel cap) under 600 MB more."""
    path = tmp_path / "large.png"
    path.write_bytes(_png(12000, 12000, 12000))
    result = run_child(
        f"""
        limit_to(600 * MB)
        outcome = attempt(lambda: spheremap.load_image({str(path)!r}))
        unlimit()
        done(outcome=outcome)
        """
    )
    assert result["outcome"].startswith("MemoryError"), result


def test_png_bomb_is_refused_from_its_header(tmp_path):
    """A 1 kB PNG declaring 20000x20000 is refused before anything is
    allocated, naming its size and how to raise the cap; raising it lets the
    decoder try (and fail on the missing rows, with Pillow's message)."""
    path = tmp_path / "bomb.png"
    path.write_bytes(_png(20000, 20000, 1))
    assert path.stat().st_size < 4096
    with pytest.raises(ValueError) as e:
        spheremap.load_image(path)
    message = str(e.value)
    assert "20000x20000" in message and "400000000 pixels" in message, message
    assert "max_pixels" in message and "SPHEREMAP_MAX_IMAGE_PIXELS" in message, message
    assert str(spheremap.images.MAX_IMAGE_PIXELS) in message
    # Pillow's DecompressionBombError threshold, twice its MAX_IMAGE_PIXELS.
    assert spheremap.images.MAX_IMAGE_PIXELS == 178_956_970
    with pytest.raises(ValueError) as e:
        spheremap.load_image(path, max_pixels=400_000_000)
    assert "max_pixels" not in str(e.value), "a raised cap lets the decoder read the file"


def test_pixel_cap_is_exact_and_settable(tmp_path, monkeypatch):
    path = tmp_path / "small.png"
    spheremap.save_image(path, np.zeros((30, 40, 3), np.uint8))
    assert spheremap.load_image(path, max_pixels=1200).shape == (30, 40, 3)
    with pytest.raises(ValueError, match="40x30 = 1200 pixels, more than max_pixels = 1199"):
        spheremap.load_image(path, max_pixels=1199)
    monkeypatch.setenv("SPHEREMAP_MAX_IMAGE_PIXELS", "1000")
    with pytest.raises(ValueError, match="more than max_pixels = 1000"):
        spheremap.load_image(path)
    assert spheremap.load_image(path, max_pixels=5000).shape == (30, 40, 3)
    monkeypatch.setenv("SPHEREMAP_MAX_IMAGE_PIXELS", "many")
    with pytest.raises(ValueError, match="SPHEREMAP_MAX_IMAGE_PIXELS must be a positive integer"):
        spheremap.load_image(path)
    for bad in (0, -1, True, 2.5, "10"):
        with pytest.raises(ValueError, match="max_pixels must be a positive integer"):
            spheremap.load_image(path, max_pixels=bad)


def test_pixel_cap_applies_to_files_pillow_reads(tmp_path):
    pytest.importorskip("PIL")
    path = tmp_path / "small.bmp"
    spheremap.save_image(path, np.zeros((30, 40, 3), np.uint8))
    with pytest.raises(ValueError, match="40x30 = 1200 pixels"):
        spheremap.load_image(path, max_pixels=1000)
    assert spheremap.load_image(path).shape == (30, 40, 3)


# Issue 27, item 17's neighbours: the paths that aborted (or panicked)
# after the first round. Each case makes its input from zeroed pages
# (address space, not memory) and leaves the limit little room above it.


def test_mip_levels_that_cannot_be_allocated_raise_memory_error():
    """An 8192x16384 float32 panorama's first mip level is 400 MB: under
    200 MB more, making the levels (`envmap_mip_levels`, and
    `envmap_resample` without kept levels) is a MemoryError naming them;
    the levels were made by a helper that panicked."""
    result = run_child(
        """
        from spheremap import _core
        pano = np.zeros((8192, 16384, 3), np.float32)
        small = np.full((8, 16, 3), 0.5, np.float32)
        limit_to(200 * MB)
        outcomes = [
            attempt(lambda: _core.envmap_mip_levels((pano, None), True)),
            attempt(lambda: _core.envmap_resample("equirect", [(pano, None)], "sphere", 16, 16, 1)),
        ]
        levels = _core.envmap_mip_levels((small, None), True)
        unlimit()
        done(outcomes=outcomes, usable=[l[0].shape for l in levels] == [(4, 8, 3), (2, 4, 3), (1, 2, 3)])
        """
    )
    assert result["usable"]
    assert all(o.startswith("MemoryError") and "mip levels" in o for o in result["outcomes"]), result


def test_sample_envmap_whose_output_cannot_be_allocated_raises_memory_error():
    """100M (s, t) pairs make 1.2 GB of colours: under 600 MB more it is a
    MemoryError before any sample is read (the colours were collected into
    a growing vector, whose failed growth aborted)."""
    result = run_child(
        """
        from spheremap import _core
        env = np.full((4, 4, 3), 200, np.uint8)
        st = np.zeros((100_000_000, 2), np.float32)
        limit_to(600 * MB)
        outcome = attempt(lambda: _core.sample_envmap(env, st, "nearest"))
        ok = _core.sample_envmap(env, st[:2], "bilinear").shape == (2, 3)
        done(outcome=outcome, usable=bool(ok))
        """
    )
    assert result["usable"]
    assert result["outcome"].startswith("MemoryError") and "(s, t) pairs" in result["outcome"], result


@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_png_encode_whose_buffers_cannot_be_allocated_raises_memory_error(dtype):
    """A stored (level 0) PNG of a 10000x10000 RGB image is 300 MB; under
    100 MB more it is a MemoryError, from the file's growth (uint8) or the
    quantised copy of a float32 image (300 MB), and `save_image` of the
    uint8 image raises it too (of the float32 one, numpy's own checks fail
    first). (The png crate compressed the whole image into a vector of its
    own, and the quantised copy was a `vec!`: both aborted.)"""
    result = run_child(
        f"""
        import os, tempfile
        from spheremap import _core
        image = np.zeros((10000, 10000, 3), np.{dtype})
        path = os.path.join(tempfile.mkdtemp(), "big.png")
        limit_to(100 * MB)
        outcomes = [attempt(lambda: _core.png_encode(image, 0))]
        if image.dtype == np.uint8:
            outcomes.append(attempt(lambda: spheremap.save_image(path, image, png_compression=0)))
        small = _core.png_encode(np.ascontiguousarray(image[:2, :3]), 0)
        unlimit()
        done(outcomes=outcomes, usable=small.startswith(b"\\x89PNG"), written=os.path.exists(path))
        """
    )
    assert result["usable"]
    assert not result["written"], "no partial file is left"
    assert all(o.startswith("MemoryError") and "PNG" in o for o in result["outcomes"]), result


def test_prepared_mesh_arrays_that_cannot_be_copied_raise_memory_error():
    """`PreparedMesh.arrays()` copies 8M vertices (96 MB of positions):
    under 50 MB more it is a MemoryError naming the copy (numpy's failed
    allocation was a panic in `PyArray::from_slice`)."""
    result = run_child(
        """
        count = 8_000_000
        v = np.zeros((count, 3), np.float32)
        t = np.zeros((1, 3), np.int64)
        mesh = spheremap.PreparedMesh(v, v, t)
        del v
        limit_to(50 * MB)
        outcome = attempt(mesh.arrays)
        unlimit()
        ok = [a.shape for a in mesh.arrays()] == [(count, 3), (count, 3), (1, 3)]
        done(outcome=outcome, usable=bool(ok))
        """
    )
    assert result["usable"]
    assert result["outcome"].startswith("MemoryError") and "prepared mesh" in result["outcome"], result
