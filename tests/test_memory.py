"""Memory: the numpy path copies no large input whole, and failed allocations are MemoryError.

tracemalloc sees numpy's array allocations, so the peak it reports during a
call is what the call allocated on top of what existed.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

import spheremap

N = 1 << 21  # 2M vertices: a float32 copy of one input is 24 MiB, far beyond any cache


def _peak(call):
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        result = call()
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    return result, peak


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda p, n: (p.astype(np.float16), n.astype(np.float16)), id="float16, converted"),
        pytest.param(lambda p, n: (np.asfortranarray(p), np.asfortranarray(n)), id="Fortran order"),
        pytest.param(lambda p, n: (np.repeat(p, 2, axis=0)[::2], n), id="strided positions"),
        pytest.param(lambda p, n: (p.reshape(64, -1, 3), n[: N // 64]), id="broadcast normals, 3-d"),
    ],
)
def test_sphere_texcoords_makes_no_full_copy_of_its_inputs(make):
    rng = np.random.default_rng(0)
    p = (rng.normal(size=(N, 3)) - [0, 0, 4]).astype(np.float32)
    n = rng.normal(size=(N, 3)).astype(np.float32)
    pi, ni = make(p, n)
    want = spheremap.sphere_texcoords(np.ascontiguousarray(np.broadcast_to(pi, np.broadcast_shapes(pi.shape, ni.shape)), np.float32),
                                      np.ascontiguousarray(np.broadcast_to(ni, np.broadcast_shapes(pi.shape, ni.shape)), np.float32))
    got, peak = _peak(lambda: spheremap.sphere_texcoords(pi, ni))
    result = got.nbytes  # the output itself: 16 MiB
    one_copy = N * 3 * 4  # what a full float32 copy of one input would take: 24 MiB
    # two converted slabs (2**18 rows each of positions and normals, 6 MiB) at most
    assert peak < result + one_copy / 2, (peak, result)
    np.testing.assert_array_equal(got.reshape(-1, 2).view(np.uint32), want.reshape(-1, 2).view(np.uint32))


def test_broadcast_of_one_vertex_to_many_allocates_only_the_result():
    p = np.broadcast_to(np.float32([0.1, 0.2, -3.0]), (N, 3))
    got, peak = _peak(lambda: spheremap.sphere_texcoords(p, np.float32([0.0, 0.0, 1.0])))
    assert got.dtype == np.float32
    assert peak < got.nbytes + (8 << 20)  # the result and two 3 MiB slabs, not 2 x 24 MiB of copies
    assert (got == got[0]).all()


RENDER_UNDER_LIMIT = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    import spheremap
    scene = spheremap.default_scene()
    scene.envmap = np.zeros((8, 8, 3), np.uint8)
    used = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
    limit = used + (256 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    try:
        scene.render((16384, 4096))  # 2**26 samples: colour, depth and attributes need far more than 256 MiB
    except MemoryError as exc:
        print("MemoryError", exc)
        sys.exit(0)
    print("rendered")
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="address-space limit through RLIMIT_AS")
def test_render_whose_buffers_cannot_be_allocated_raises_memory_error():
    done = subprocess.run([sys.executable, "-c", RENDER_UNDER_LIMIT], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.startswith("MemoryError"), (done.returncode, done.stdout, done.stderr[-500:])
