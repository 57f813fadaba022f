"""spheremap.dask on dask arrays: lazy, chunked, bit-identical to the numpy API, safe under threads.

The cluster tests (frames, killed workers) are in test_dask_cluster.py.
"""

from __future__ import annotations

import importlib
import os
import threading
import time

import numpy as np
import pytest


def _need(module):
    """Import ``module``; outside CI a missing optional dependency skips, in CI it fails."""
    if os.environ.get("CI"):
        return importlib.import_module(module)
    return pytest.importorskip(module)


da = _need("dask.array")
dask = _need("dask")
import spheremap  # noqa: E402
import spheremap.dask as smd  # noqa: E402


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.view(np.uint32 if a.dtype == np.float32 else np.uint64)


def _vertices(count, dtype, seed):
    """Random vertices with the special values the kernels treat apart mixed in."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(count, 3)) + [0.0, 0.0, -4.0]
    n = rng.normal(size=(count, 3))
    # silhouettes (n . p = 0 within rounding), zero normals, a vertex at the eye,
    # infinities, NaN, subnormals, huge values
    k = count // 10
    n[:k] = np.cross(p[:k], rng.normal(size=(k, 3)))
    n[k:k + 3] = 0.0
    p[k + 3] = 0.0
    p[k + 4] = [np.inf, 1.0, -2.0]
    n[k + 5] = [np.nan, 0.0, 1.0]
    p[k + 6] = [1e-40, -1e-41, -1e-39]
    n[k + 7] = [3e38, -3e38, 1e38]
    return p.astype(dtype), n.astype(dtype)


MODELVIEW = np.array([[0.8, -0.6, 0.0, 0.3], [0.6, 0.8, 0.0, -0.2], [0.0, 0.0, 1.0, -3.0], [0, 0, 0, 1.0]])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("precision", ["exact", "fast", "approx"])
@pytest.mark.parametrize("modelview", [None, MODELVIEW])
def test_texcoords_bit_identical_to_numpy_under_any_chunking(dtype, precision, modelview):
    p, n = _vertices(20_000, dtype, seed=1)
    want = spheremap.sphere_texcoords(p, n, modelview, precision=precision)
    for pc, nc in [((20_000, 3), (20_000, 3)), ((4096, 3), (3000, 3)), ((777, 1), (5000, 2)), ((1, 3), (20_000, 3))]:
        if pc[0] == 1:  # one vertex a block: too many tasks; a short slice of it
            got = smd.sphere_texcoords(da.from_array(p[:300], chunks=pc), da.from_array(n[:300], chunks=(64, 3)),
                                       modelview, precision=precision)
            np.testing.assert_array_equal(_bits(got.compute()), _bits(want[:300]))
            continue
        got = smd.sphere_texcoords(da.from_array(p, chunks=pc), da.from_array(n, chunks=nc), modelview, precision=precision)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert got.chunks[-1] == (2,)  # the trailing axis is whole
        np.testing.assert_array_equal(_bits(got.compute()), _bits(want))


def test_trailing_axis_is_rechunked_and_leading_axes_keep_their_chunks():
    p, n = _vertices(6000, np.float32, seed=2)
    pd = da.from_array(p.reshape(20, 300, 3), chunks=(5, 100, 2))
    nd = da.from_array(n.reshape(20, 300, 3), chunks=(5, 100, 1))
    got = smd.sphere_texcoords(pd, nd)
    assert got.chunks == ((5,) * 4, (100,) * 3, (2,))
    np.testing.assert_array_equal(_bits(got.compute()), _bits(spheremap.sphere_texcoords(p, n).reshape(20, 300, 2)))


def test_leading_shapes_broadcast_as_in_numpy():
    p, n = _vertices(4000, np.float64, seed=3)
    p = p.reshape(40, 100, 3)
    one_normal = n[:100]  # (100, 3) broadcasts against (40, 100, 3)
    got = smd.sphere_texcoords(da.from_array(p, chunks=(8, 50, 3)), da.from_array(one_normal, chunks=(25, 3)))
    want = spheremap.sphere_texcoords(p, one_normal)
    assert got.shape == (40, 100, 2)
    np.testing.assert_array_equal(_bits(got.compute()), _bits(want))
    with pytest.raises(ValueError, match="positions and normals do not broadcast"):
        smd.sphere_texcoords(da.zeros((10, 3), chunks=5), da.zeros((7, 3), chunks=5))


@pytest.mark.parametrize("dtype, want", [(np.float16, np.float32), (np.int16, np.float32), (np.int64, np.float64), (np.bool_, np.float32)])
def test_dtypes_as_in_numpy(dtype, want):
    p = (np.arange(60).reshape(20, 3) % 5 - 2).astype(dtype)
    n = (np.arange(60).reshape(20, 3) % 3).astype(dtype)
    got = smd.sphere_texcoords(da.from_array(p, chunks=(7, 3)), da.from_array(n, chunks=(7, 3)))
    assert got.dtype == want
    np.testing.assert_array_equal(got.compute(), spheremap.sphere_texcoords(p, n))


def test_fakes_and_directions_bit_identical_to_numpy():
    p, n = _vertices(10_000, np.float32, seed=4)
    ok = np.isfinite(p).all(axis=1) & np.isfinite(n).all(axis=1) & (np.abs(n).max(axis=1) < 1e30)
    p, n = p[ok], n[ok]
    pd, nd = da.from_array(p, chunks=(999, 3)), da.from_array(n, chunks=(1500, 3))
    for lazy, eager in [
        (smd.normal_texcoords(pd, nd, MODELVIEW), spheremap.normal_texcoords(p, n, MODELVIEW)),
        (smd.matcap_texcoords(pd, nd, scale=0.495), spheremap.matcap_texcoords(p, n, scale=0.495)),
    ]:
        assert lazy.dtype == eager.dtype
        np.testing.assert_array_equal(_bits(lazy.compute()), _bits(eager))
    st = np.random.default_rng(5).uniform(-0.1, 1.1, size=(7000, 2))
    got = smd.sphere_directions(da.from_array(st, chunks=(1000, 1)))
    assert got.chunks[-1] == (3,)
    np.testing.assert_array_equal(_bits(got.compute()), _bits(spheremap.sphere_directions(st)))


def test_nothing_is_computed_until_asked():
    calls = []

    def source(block):
        calls.append(block.shape)
        return block

    p = da.ones((1000, 3), chunks=(100, 3)).map_blocks(source, dtype=np.float64, meta=np.empty((0, 0)))
    st = smd.sphere_texcoords(p, da.ones((1000, 3), chunks=(100, 3)))
    assert calls == [] and isinstance(st, da.Array) and st.npartitions == 10
    assert st[:100].compute().shape == (100, 2)
    assert len(calls) == 1  # only the block asked for


def test_empty_and_single_vertex_arrays():
    empty = smd.sphere_texcoords(da.zeros((0, 3), dtype=np.float32, chunks=1), da.zeros((0, 3), dtype=np.float32, chunks=1))
    assert empty.compute().shape == (0, 2) and empty.dtype == np.float32
    one = smd.sphere_texcoords([0.0, 0.0, -5.0], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(one.compute(), [0.5, 0.5])


def test_bad_arguments_are_reported_when_the_graph_is_built():
    good = da.zeros((10, 3), chunks=5)
    with pytest.raises(ValueError, match=r"positions must have shape \(\.\.\., 3\), got shape \(10, 4\)"):
        smd.sphere_texcoords(da.zeros((10, 4), chunks=5), good)
    with pytest.raises(ValueError, match=r"normals must have shape \(\.\.\., 3\)"):
        smd.sphere_texcoords(good, da.zeros((10,), chunks=5))
    with pytest.raises(TypeError, match="positions must have a real numeric dtype, got complex128"):
        smd.sphere_texcoords(da.zeros((10, 3), chunks=5, dtype=complex), good)
    with pytest.raises(TypeError, match="normals must have a real numeric dtype"):
        smd.sphere_texcoords(good, np.array([["a", "b", "c"]]))
    with pytest.raises(ValueError, match="precision must be one of"):
        smd.sphere_texcoords(good, good, precision="quick")
    with pytest.raises(ValueError, match="modelview must be a 4x4 matrix"):
        smd.sphere_texcoords(good, good, np.eye(3))
    singular = np.eye(4)
    singular[0, 0] = 0.0
    with pytest.raises(ValueError, match="singular|invertible"):
        smd.sphere_texcoords(good, good, singular)
    with pytest.raises(ValueError, match="modelview has a NaN"):
        smd.normal_texcoords(good, good, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="scale must be positive"):
        smd.matcap_texcoords(good, good, scale=-1)
    with pytest.raises(ValueError, match=r"st must have shape \(\.\.\., 2\)"):
        smd.sphere_directions(good)
    unknown = good[good[:, 0] > 0]  # a boolean mask leaves chunk sizes unknown
    with pytest.raises(ValueError, match="positions has unknown chunk sizes.*compute_chunk_sizes"):
        smd.sphere_texcoords(unknown, good)


def _os_threads():
    return len(os.listdir("/proc/self/task"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads through /proc")
def test_threaded_scheduler_shares_the_kernel_pool_and_adds_no_threads():
    """Dask threads and spheremap's pool do not multiply: no thread is started per block or per dask thread."""
    p, n = _vertices(1 << 20, np.float32, seed=6)
    want = spheremap.sphere_texcoords(p, n)
    pd, nd = da.from_array(p, chunks=(1 << 17, 3)), da.from_array(n, chunks=(1 << 17, 3))  # blocks big enough for the pool
    st = smd.sphere_texcoords(pd, nd)
    with dask.config.set(scheduler="threads", num_workers=4):
        np.testing.assert_array_equal(st.compute(), want)  # starts dask's 4 threads and the kernels' pool
        before = _os_threads()
        peak = [before]
        stop = threading.Event()

        def watch():
            while not stop.is_set():
                peak[0] = max(peak[0], _os_threads())
                time.sleep(0.0005)

        watcher = threading.Thread(target=watch)
        watcher.start()
        try:
            for _ in range(3):
                np.testing.assert_array_equal(st.compute(), want)
        finally:
            stop.set()
            watcher.join()
    # the watcher itself is the one extra thread
    assert peak[0] <= before + 1, (before, peak[0])
    assert before <= threading.active_count() + spheremap.get_num_threads() + 2


def test_many_python_threads_give_the_serial_results():
    from concurrent.futures import ThreadPoolExecutor

    inputs = [_vertices(70_000 + 1000 * k, np.float32, seed=10 + k) for k in range(8)]
    serial = [spheremap.sphere_texcoords(p, n, MODELVIEW, precision="fast") for p, n in inputs]
    scene = spheremap.default_scene()
    scene.envmap = scene.sphere_map()
    frames = [scene.camera.orbited(30.0 * k) for k in range(4)]

    def picture(k):
        s = spheremap.Scene(scene.mesh, frames[k], scene.transform, envmap=scene.envmap)
        return s.render(64, supersample=2)

    serial_images = [picture(k) for k in range(4)]
    with ThreadPoolExecutor(8) as pool:
        for _ in range(3):
            got = list(pool.map(lambda pn: spheremap.sphere_texcoords(pn[0], pn[1], MODELVIEW, precision="fast"), inputs))
            images = list(pool.map(picture, range(4)))
            for a, b in zip(got, serial):
                np.testing.assert_array_equal(_bits(a), _bits(b))
            for a, b in zip(images, serial_images):
                np.testing.assert_array_equal(a, b)


def test_unaligned_blocks_are_computed():
    """Blocks that come over the network can sit at odd byte offsets."""
    raw = np.zeros(3 * 4 * 1000 + 1, np.uint8)
    p = raw[1:].view(np.float32).reshape(1000, 3)
    assert not p.flags.aligned
    p[:] = np.random.default_rng(9).normal(size=(1000, 3))
    n = p[::-1].copy()
    got = smd.sphere_texcoords(da.from_array(p, chunks=(250, 3)), da.from_array(n, chunks=(250, 3))).compute()
    np.testing.assert_array_equal(got, spheremap.sphere_texcoords(p.copy(), n))


def test_docstring_examples():
    import doctest

    result = doctest.testmod(smd, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
