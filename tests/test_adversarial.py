"""Reproducers from an adversarial pass over the API (issue 14), each in a child process.

Every case runs in a fresh interpreter with a time limit, so that a hang
(after fork, on a signal, on a huge thread count) fails its test instead of
stalling the run, and an abort (a failed allocation) is seen as the child's
exit status. Each child prints one JSON line with what it measured; the
assertions are made here.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

# Code every child starts with: a scene helper and the slivers of the memory
# and signal cases.
PRELUDE = """
import json, os, sys, time
import numpy as np
import spheremap

def quad_scene(n=2):
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    nrm = np.array([[0.3, 0.1, 1], [-0.2, 0.4, 1], [0.1, -0.5, 1], [0.4, 0.3, 1]], np.float32)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    yy, xx = np.mgrid[0:32, 0:32]
    env = np.stack([xx * 8, yy * 8, (xx + yy) * 4], axis=-1).astype(np.uint8)
    mv = np.eye(4); mv[2, 3] = -3.0
    near, far = 1.0, 10.0
    proj = np.array([[near, 0, 0, 0], [0, near, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    return v, nrm, t, env, mv, proj

def slivers(count):
    # Thin triangles along the frame's diagonal: each one's box spans the
    # whole frame, and it covers a few pixels of every tile on the diagonal.
    i = np.arange(count, dtype=np.float64)
    shift = (i / count - 0.5) * 0.01
    a = np.stack([-1 + shift, -1 - shift, np.zeros(count)], axis=1)
    b = np.stack([1 + shift, 1 - shift, np.zeros(count)], axis=1)
    c = b + [[-1e-3, 1e-3, 0]]
    v = np.stack([a, b, c], axis=1).reshape(-1, 3).astype(np.float32)
    nrm = np.tile(np.float32([0, 0, 1]), (3 * count, 1))
    t = np.arange(3 * count).reshape(count, 3)
    return v, nrm, t

def ortho_render(v, nrm, t, size, **kw):
    env = np.full((8, 8, 3), 200, np.uint8)
    return spheremap.render(v, nrm, t, env, modelview=np.eye(4), projection=np.eye(4), size=size, **kw)

def peak_rss_mb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

def done(**result):
    print(json.dumps(result), flush=True)
"""


def run_child(body: str, timeout: float, env: dict | None = None) -> dict:
    """Run PRELUDE + body in a fresh interpreter; the JSON it printed last.

    A child still running after ``timeout`` seconds is killed and fails the
    test as a hang; a child that dies fails it with its exit status.
    """
    code = PRELUDE + textwrap.dedent(body)
    child_env = dict(os.environ if env is None else env)
    # Its own process group, so that a hung child's own children (fork pool
    # workers) go with it.
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env,
        start_new_session=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        pytest.fail(f"the child hung: still running after {timeout} s\n{stdout[-2000:]}\n{stderr[-4000:]}")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # anything the child left behind
        except ProcessLookupError:
            pass
    if proc.returncode != 0:
        status = proc.returncode
        if status < 0:
            status = f"killed by {signal.Signals(-status).name}"
        pytest.fail(f"the child failed ({status}):\n{stdout[-2000:]}\n{stderr[-4000:]}")
    lines = [line for line in stdout.splitlines() if line.startswith("{")]
    assert lines, f"the child printed no result:\n{stdout}\n{stderr}"
    return json.loads(lines[-1])


# ---------------------------------------------------------------------------
# 1. fork


def test_fork_pool_after_the_parent_used_the_thread_pool():
    """A fork pool's workers render and run a large kernel call, and get the parent's results."""
    result = run_child(
        """
        import multiprocessing

        def work(k):
            v, nrm, t, env, mv, proj = quad_scene()
            image = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=(96 + k, 80))
            rng = np.random.default_rng(k)
            p = rng.standard_normal((1 << 17, 3)).astype(np.float32)
            n = rng.standard_normal((1 << 17, 3)).astype(np.float32)
            st = spheremap.sphere_texcoords(p, n)
            return image.tobytes().hex(), st.tobytes().hex(), spheremap.get_num_threads()

        spheremap.set_num_threads(2)
        parent = [work(k) for k in range(3)]  # uses the pool: a render and 2^17 rows
        with multiprocessing.get_context("fork").Pool(2) as pool:
            children = pool.map(work, range(3))
        done(same=[p[:2] == c[:2] for p, c in zip(parent, children)], threads=[c[2] for c in children])
        """,
        timeout=120,
    )
    assert result["same"] == [True, True, True]
    assert all(n == 2 for n in result["threads"])


def test_fork_child_can_resize_the_pool():
    """After os.fork the child gets a pool of the parent's size and can resize it; the parent's pool still works."""
    result = run_child(
        """
        spheremap.set_num_threads(3)
        x = np.linspace(0.5, 4.0, 1 << 18).astype(np.float32)
        want = spheremap.rsqrt(x)
        pid = os.fork()
        if pid == 0:
            # The child's pool has the parent's size.
            ok = bool((spheremap.rsqrt(x) == want).all()) and spheremap.get_num_threads() == 3
            spheremap.set_num_threads(2)
            ok = ok and bool((spheremap.rsqrt(x) == want).all()) and spheremap.get_num_threads() == 2
            os._exit(0 if ok else 1)
        _, status = os.waitpid(pid, 0)
        done(child_status=status, parent_ok=bool((spheremap.rsqrt(x) == want).all()))
        """,
        timeout=60,
    )
    assert result == {"child_status": 0, "parent_ok": True}


def test_fork_child_splits_small_calls_as_the_parent_does():
    """Calls under the pool's threshold but split over it (16384-65535 float32 vertices) work in a forked child."""
    result = run_child(
        """
        spheremap.set_num_threads(2)
        rng = np.random.default_rng(3)
        sizes = [8191, 16384, 20001, 65535]
        inputs = [(rng.standard_normal((k, 3)).astype(np.float32), rng.standard_normal((k, 3)).astype(np.float32))
                  for k in sizes]
        want = [spheremap.sphere_texcoords(p, n, precision="fast").tobytes() for p, n in inputs]
        pid = os.fork()
        if pid == 0:
            ok = all(spheremap.sphere_texcoords(p, n, precision="fast").tobytes() == w for (p, n), w in zip(inputs, want))
            spheremap.set_num_threads(1)
            ok = ok and all(spheremap.sphere_texcoords(p, n, precision="fast").tobytes() == w
                            for (p, n), w in zip(inputs, want))
            os._exit(0 if ok else 1)
        _, status = os.waitpid(pid, 0)
        parent_ok = all(spheremap.sphere_texcoords(p, n, precision="fast").tobytes() == w for (p, n), w in zip(inputs, want))
        done(child_status=status, parent_ok=parent_ok)
        """,
        timeout=60,
    )
    assert result == {"child_status": 0, "parent_ok": True}


# ---------------------------------------------------------------------------
# 2. allocation failure


@pytest.mark.parametrize("limit_mb", [600, 700, 800, 1600])
def test_failed_allocation_raises_memory_error(limit_mb):
    """Under an address-space limit a large render raises MemoryError, and the process goes on."""
    result = run_child(
        f"""
        import resource
        v, nrm, t, env, mv, proj = quad_scene()
        small = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=64)
        limit = {limit_mb} * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))
        try:
            spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=(8192, 8192),
                             return_depth=True)
            outcome = "rendered"
        except MemoryError as exc:
            outcome = "MemoryError: " + str(exc)
        again = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=64)
        done(outcome=outcome, usable=bool((again == small).all()))
        """,
        timeout=300,
    )
    assert result["usable"]
    # 8192^2 with depth needs 470 MB of frame buffers (the image and the
    # depth, which the tiles write in place), beside the process's own
    # address space (about 350 MB here); 900 MB was enough once the tiles
    # stopped keeping copies of their own, and 700-750 MB since the frame is
    # no longer cut into 128 MB of row slices before the tiles, so 700 MB
    # may go either way.
    if limit_mb <= 600:
        assert result["outcome"].startswith("MemoryError"), result


def test_a_conversion_too_large_for_memory_raises_memory_error():
    """A panorama or cube-map target larger than the address space allows is a
    MemoryError at once (the output is allocated fallibly before any work),
    not an abort after minutes of resampling; the process goes on."""
    result = run_child(
        """
        import resource
        env = spheremap.Environment.from_equirect(np.ones((32, 64, 3), np.float32))
        small = env.cube(8)
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, resource.getrlimit(resource.RLIMIT_AS)[1]))
        outcomes = []
        for make in (lambda: env.cube(16384), lambda: env.equirect(16384)):
            try:
                make()
                outcomes.append("made")
            except MemoryError as exc:
                outcomes.append("MemoryError: " + str(exc))
        done(outcomes=outcomes, usable=bool(np.allclose(env.cube(8), small)))
        """,
        timeout=120,
    )
    assert result["usable"]
    assert all(o.startswith("MemoryError") for o in result["outcomes"]), result


# ---------------------------------------------------------------------------
# 3. memory per triangle


def test_frame_spanning_slivers_take_bounded_memory():
    """8192 slivers whose boxes span an 8192^2 frame: at most 256 MB over the bare frame's peak."""
    body = """
        spheremap.set_num_threads(2)
        v, nrm, t = slivers({count})
        if {count} == 0:
            v, nrm, t = v[:0], nrm[:0], t[:0]
        before = peak_rss_mb()
        image = ortho_render(v, nrm, t, (8192, 8192))
        done(peak=peak_rss_mb(), before=before, covered=int((image[..., 0] > 0).sum()))
        """
    bare = run_child(body.format(count=0), timeout=300)
    many = run_child(body.format(count=8192), timeout=600)
    growth = many["peak"] - bare["peak"]
    assert many["covered"] > 8192, "the slivers must cover pixels"
    assert growth <= 256, f"peak RSS {many['peak']:.0f} MB, {growth:.0f} MB over the bare frame's"


# ---------------------------------------------------------------------------
# 5. Ctrl-C


def test_sigint_stops_a_long_render():
    """SIGINT from a timer thread 1.5 s into a render of tens of seconds:
    KeyboardInterrupt well before the render could have ended (before a
    quarter of sixteen times a sixteenth of it; how late the interrupt lands
    is measured by ``benches/bench_robustness.py --latency``, not here)."""
    result = run_child(
        """
        import threading
        spheremap.set_num_threads(2)
        v, nrm, t = slivers(1 << 15)
        part = time.perf_counter()
        ortho_render(v[: 3 << 11], nrm[: 3 << 11], t[: 1 << 11], (8192, 8192), supersample=1)
        whole_estimate = 16 * (time.perf_counter() - part)
        sent = []

        def interrupt():
            sent.append(time.perf_counter())
            os.kill(os.getpid(), __import__("signal").SIGINT)

        threading.Timer(1.5, interrupt).start()
        start = time.perf_counter()
        try:
            ortho_render(v, nrm, t, (8192, 8192), supersample=1)
            outcome, took = "finished", time.perf_counter() - start
        except KeyboardInterrupt:
            outcome, took = "interrupted", time.perf_counter() - start
        # The process is still usable: a small render and a pool call.
        qv, qn, qt, env, mv, proj = quad_scene()
        small = spheremap.render(qv, qn, qt, env, modelview=mv, projection=proj, size=64)
        x = spheremap.rsqrt(np.full(1 << 20, 4.0, np.float32))
        done(outcome=outcome, took=took, whole_estimate=whole_estimate,
             usable=bool(small.any()) and bool((x == 0.5).all()))
        """,
        timeout=240,
    )
    assert result["outcome"] == "interrupted", result
    assert result["took"] < result["whole_estimate"] / 4, result
    assert result["usable"]


# ---------------------------------------------------------------------------
# 6. thread counts


def test_huge_thread_count_from_the_environment_is_capped():
    env = dict(os.environ, SPHEREMAP_NUM_THREADS="20000")
    result = run_child(
        """
        t0 = time.perf_counter()
        threads = spheremap.get_num_threads()
        x = spheremap.rsqrt(np.full(1 << 17, 4.0, np.float32))
        done(threads=threads, seconds=time.perf_counter() - t0, cores=len(os.sched_getaffinity(0)),
             ok=bool((x == 0.5).all()))
        """,
        timeout=60,
        env=env,
    )
    assert result["ok"]
    assert 1 <= result["threads"] <= 8 * os.cpu_count()
    # How long the capped pool takes to start is not asserted (issue 24:
    # no wall-clock limits in tests); a hang is caught by the child's time
    # limit.


def test_set_num_threads_refuses_absurd_counts():
    result = run_child(
        """
        try:
            spheremap.set_num_threads(4096)
            outcome = "accepted"
        except ValueError as exc:
            outcome = str(exc)
        done(outcome=outcome, threads=spheremap.get_num_threads())
        """,
        timeout=60,
    )
    assert "n must be at most" in result["outcome"], result
    assert result["threads"] <= 8 * os.cpu_count()


def test_failed_thread_start_keeps_the_old_pool_and_its_count():
    """With no address space left for thread stacks a resize fails; the old pool keeps working."""
    result = run_child(
        """
        import resource
        spheremap.set_num_threads(2)
        x = np.full(1 << 18, 4.0, np.float32)
        spheremap.rsqrt(x)

        def pool_threads():
            names = []
            for tid in os.listdir("/proc/self/task"):
                with open(f"/proc/self/task/{tid}/comm") as f:
                    names.append(f.read().strip())
            return sum(n.startswith("spheremap") for n in names)

        with open("/proc/self/statm") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        # Room for about one more thread stack, not for sixteen.
        resource.setrlimit(resource.RLIMIT_AS, (size + (3 << 20), resource.getrlimit(resource.RLIMIT_AS)[1]))
        try:
            spheremap.set_num_threads(16)
            outcome = "started"
        except (RuntimeError, ValueError) as exc:
            outcome = type(exc).__name__ + ": " + str(exc)
        resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
        ok = bool((spheremap.rsqrt(x) == 0.5).all())
        # A worker names itself when it first runs, and one the scheduler has
        # not run yet still bears the creator's name (seen once in ten runs on a
        # busy 2-core machine): wait up to a second for the names to settle.
        import time
        alive = pool_threads()
        for _ in range(50):
            if alive == 2:
                break
            time.sleep(0.02)
            alive = pool_threads()
        done(outcome=outcome, threads=spheremap.get_num_threads(), alive=alive, ok=ok)
        """,
        timeout=60,
    )
    assert result["ok"]
    if result["outcome"] == "started":
        pytest.skip("the address-space limit did not stop the threads from starting here")
    assert result["outcome"].startswith("RuntimeError"), result
    assert result["threads"] == 2 and result["alive"] == 2, result


# ---------------------------------------------------------------------------
# 4 and 8. out= overlapping an input, and out shared by two threads


def test_out_overlapping_an_input_through_two_memoryviews_is_refused():
    result = run_child(
        """
        count = 1000
        buf = bytearray(3 * 4 * count)
        normals = np.frombuffer(memoryview(buf), np.float32).reshape(count, 3)
        normals[:] = np.random.default_rng(1).standard_normal((count, 3))
        out = np.frombuffer(memoryview(buf), np.float32)[: 2 * count].reshape(count, 2)
        positions = np.tile(np.float32([0.1, 0.2, -3.0]), (count, 1))
        want = spheremap.sphere_texcoords(positions, normals.copy())
        messages = []
        for call in (
            lambda: spheremap.sphere_texcoords(positions, normals, out=out),
            lambda: spheremap.normalize(normals, out=np.frombuffer(memoryview(buf), np.float32).reshape(count, 3)),
            lambda: spheremap.rsqrt(np.abs(normals[:, 0]) + 1,  # a copy: no overlap
                                    out=np.frombuffer(memoryview(buf), np.float32)[:count]),
        ):
            try:
                call()
                messages.append(None)
            except ValueError as exc:
                messages.append(str(exc))
        done(messages=messages, intact=bool((normals[:, :] == normals).all()), want_finite=bool(np.isfinite(want).all()))
        """,
        timeout=60,
    )
    first, second, third = result["messages"]
    assert first is not None and "out" in first and "normals" in first, first
    assert second is not None and "out" in second and "v" in second, second
    assert third is None, third


def test_two_threads_sharing_one_out_are_told_so():
    """Concurrent calls writing one out: the loser's message says out is in use, not that it overlaps."""
    result = run_child(
        """
        import threading
        spheremap.set_num_threads(1)
        count = 1 << 21
        p = np.random.default_rng(2).standard_normal((count, 3)).astype(np.float32)
        n = np.random.default_rng(3).standard_normal((count, 3)).astype(np.float32)
        out = np.empty((count, 2), np.float32)
        errors, stop = [], time.perf_counter() + 20

        def hammer():
            while time.perf_counter() < stop and len(errors) < 5:
                try:
                    spheremap.sphere_texcoords(p, n, out=out)
                except ValueError as exc:
                    errors.append(str(exc))

        threads = [threading.Thread(target=hammer) for _ in range(3)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        done(errors=errors)
        """,
        timeout=120,
    )
    assert result["errors"], "no two calls ever ran at once"
    for message in result["errors"]:
        assert "out is already in use" in message, message
        assert "does not overlap" not in message


# ---------------------------------------------------------------------------
# 7. valid input that was refused


def test_unaligned_arrays_are_accepted():
    result = run_child(
        """
        count = 257
        rng = np.random.default_rng(4)
        p = rng.standard_normal((count, 3)).astype(np.float32)
        n = rng.standard_normal((count, 3)).astype(np.float32)

        def unaligned(a):
            raw = bytearray(a.nbytes + 1)
            u = np.frombuffer(memoryview(raw)[1:], a.dtype).reshape(a.shape)
            u[...] = a
            assert u.flags.c_contiguous and (a.itemsize == 1 or not u.flags.aligned)
            return u

        same = {}
        st = spheremap.sphere_texcoords(p, n)
        same["texcoords_in"] = bool((spheremap.sphere_texcoords(unaligned(p), unaligned(n)) == st).all())
        o = unaligned(np.zeros((count, 2), np.float32))
        r = spheremap.sphere_texcoords(p, n, out=o)
        same["texcoords_out"] = r is o and bool((o == st).all())
        same["normalize"] = bool((spheremap.normalize(unaligned(n)) == spheremap.normalize(n)).all())
        o3 = unaligned(np.zeros((count, 3), np.float32))
        same["normalize_out"] = bool((spheremap.normalize(n, out=o3) == spheremap.normalize(n)).all())
        x = np.abs(p[:, 0]) + 0.5
        same["rsqrt"] = bool((spheremap.rsqrt(unaligned(x)) == spheremap.rsqrt(x)).all())
        same["reflect"] = bool((spheremap.reflect(unaligned(p), unaligned(n)) == spheremap.reflect(p, n)).all())
        m = np.eye(4); m[0, 3] = 2.0
        same["points"] = bool((spheremap.transform_points(m, unaligned(p)) == spheremap.transform_points(m, p)).all())
        v, nrm, t, env, mv, proj = quad_scene()
        image = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=48)
        image_u = spheremap.render(unaligned(v), unaligned(nrm), unaligned(t), unaligned(env),
                                   modelview=mv, projection=proj, size=48)
        same["render"] = bool((image == image_u).all())
        done(**same)
        """,
        timeout=60,
    )
    assert all(result.values()), result


def test_material_light_of_extreme_length_is_accepted():
    result = run_child(
        """
        v, nrm, t, env, mv, proj = quad_scene()
        images = {}
        for name, light in [("unit", (1.0, 0.0, 0.0)), ("huge", (1.9e19, 0, 0)), ("tiny", (1e-23, 0, 0))]:
            m = spheremap.Material(color=(0.2, 0.6, 0.9), reflectivity=0.3, light=light, ambient=0.1)
            try:
                images[name] = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=32, material=m)
            except ValueError as exc:
                images[name] = str(exc)
        done(huge=not isinstance(images["huge"], str) and bool((images["huge"] == images["unit"]).all()),
             tiny=not isinstance(images["tiny"], str) and bool((images["tiny"] == images["unit"]).all()),
             messages=[x for x in images.values() if isinstance(x, str)])
        """,
        timeout=60,
    )
    assert result["huge"] and result["tiny"], result


def test_longdouble_input_is_computed_in_float64():
    result = run_child(
        """
        rng = np.random.default_rng(5)
        p = rng.standard_normal((100, 3))
        n = rng.standard_normal((100, 3))
        out = {}
        for name, f in [("texcoords", lambda a, b: spheremap.sphere_texcoords(a, b)),
                        ("normalize", lambda a, b: spheremap.normalize(a)),
                        ("reflect", lambda a, b: spheremap.reflect(a, b))]:
            got = f(p.astype(np.longdouble), n.astype(np.longdouble))
            out[name] = [str(got.dtype), bool((got == f(p, n)).all())]
        done(**out)
        """,
        timeout=60,
    )
    for name, (dtype, same) in result.items():
        assert dtype == "float64" and same, (name, dtype, same)


# ---------------------------------------------------------------------------
# 8. the smaller ones


def test_scratch_buffers_of_a_large_render_are_released():
    """After a 6M-vertex render the kept buffers are bounded: resident memory returns."""
    result = run_child(
        """
        count = 6_000_000
        rng = np.random.default_rng(6)
        v = rng.uniform(-1, 1, (count, 3)).astype(np.float32)
        nrm = np.tile(np.float32([0, 0, 1]), (count, 1))
        t = np.arange(30).reshape(10, 3)
        v, nrm, t = np.ascontiguousarray(v), np.ascontiguousarray(nrm), t
        ortho_render(v[:100], nrm[:100], t, (32, 32))
        before = rss_mb()
        image = ortho_render(v, nrm, t, (32, 32))
        del image
        done(growth=rss_mb() - before)
        """,
        timeout=120,
    )
    # The buffers of 6M vertices are about 170 MB; what stays is what the
    # allocator keeps of smaller ones.
    assert result["growth"] < 64, result


def test_huge_float64_positions_through_a_rotation_give_finite_texcoords():
    result = run_child(
        """
        rng = np.random.default_rng(7)
        d = rng.standard_normal((1000, 3))
        d /= np.abs(d).max(axis=1, keepdims=True)
        p = d * 1.79e308
        n = rng.standard_normal((1000, 3))
        c, s = np.cos(0.7), np.sin(0.7)
        mv = np.array([[c, -s, 0, 1.0], [s, c, 0, 2.0], [0, 0, 1, -3.0], [0, 0, 0, 1]])
        got = spheremap.sphere_texcoords(p, n, modelview=mv)
        linear = mv.copy(); linear[:3, 3] = 0
        want = spheremap.sphere_texcoords(d, n, modelview=linear)
        done(finite=bool(np.isfinite(got).all()), err=float(np.abs(got - want).max()))
        """,
        timeout=60,
    )
    assert result["finite"], result
    assert result["err"] < 1e-12, result


@pytest.mark.parametrize("exponent", [-997, -100, 100, 997])
def test_projection_scale_does_not_change_the_image(exponent):
    """Clip coordinates are homogeneous: a projection scaled by 2**exponent draws the same image."""
    result = run_child(
        f"""
        v, nrm, t, env, mv, proj = quad_scene()
        image, depth = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj, size=40, return_depth=True)
        scaled = proj * 2.0 ** {exponent}
        image_s, depth_s = spheremap.render(v, nrm, t, env, modelview=mv, projection=scaled,
                                            size=40, return_depth=True)
        # A factor that is not a power of two rounds the entries: nearly the same image.
        image_d = spheremap.render(v, nrm, t, env, modelview=mv, projection=proj * 10.0 ** {round(exponent * 0.30103)},
                                   size=40)
        done(covered=int((depth < 1).sum()), same=bool((image == image_s).all() and (depth == depth_s).all()),
             near=float((image_d == image).all(axis=-1).mean()))
        """,
        timeout=60,
    )
    assert result["covered"] > 0 and result["same"], result
    assert result["near"] > 0.99, result
