"""Ctrl-C stops every long call (issue 27, items 6 and 19).

No wall-clock latency is asserted here (issue 24): how late Ctrl-C lands
is measured by ``benches/bench_robustness.py --latency``. Each case runs in
a child interpreter: it times the call on a sixteenth of the work (its
``part``), starts the whole call, sends itself SIGINT from a timer thread
a moment later, and reports when the KeyboardInterrupt came. The call must
have been interrupted well before it could have finished: before a
quarter of sixteen parts' time. A call that ignored the signal would run to
its end (the interrupt is only raised once it returns) and take all of it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

PRELUDE = """
import json, os, signal, threading, time
import numpy as np
import spheremap
from spheremap import builtin

spheremap.set_num_threads(2)
mv = np.eye(4); mv[2, 3] = -3.0
proj = spheremap.camera.frustum(-0.5, 0.5, -0.5, 0.5, 1.0, 10.0)
env = np.full((64, 64, 3), 180, np.uint8)

def interrupted(call, delay=0.3):
    # Seconds from the call's start to its KeyboardInterrupt (None if it finished).
    timer = threading.Timer(delay, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        call()
    except KeyboardInterrupt:
        return time.perf_counter() - start
    finally:
        timer.cancel()
    return None

def timed(call):
    start = time.perf_counter()
    call()
    return time.perf_counter() - start
"""

# Each case: set-up code defining part() (a sixteenth of the work) and whole().
CASES = {
    "refine(level=60)": """
        m = builtin.sphere_mesh(stacks=64, slices=128)
        v, n, t = m.vertices, m.normals, m.triangles
        part = lambda: spheremap.refine(v, n, t[: len(t) // 16], level=60)
        whole = lambda: spheremap.refine(v, n, t, level=60)
        """,
    "refine(max_edge_pixels)": """
        m = builtin.sphere_mesh(stacks=64, slices=128)
        v, n, t = m.vertices, m.normals, m.triangles
        kw = dict(max_edge_pixels=0.05, modelview=mv, projection=proj, size=4096)
        part = lambda: spheremap.refine(v, n, t[: len(t) // 16], **kw)
        whole = lambda: spheremap.refine(v, n, t, **kw)
        """,
    "render(refine=40)": """
        m = builtin.sphere_mesh(stacks=96, slices=192)
        v, n, t = m.vertices, m.normals, m.triangles
        part = lambda: spheremap.render(v, n, t[: len(t) // 16], env, modelview=mv, projection=proj, size=256,
                                        refine=40)
        whole = lambda: spheremap.render(v, n, t, env, modelview=mv, projection=proj, size=256, refine=40)
        """,
    "Environment.view": """
        e = spheremap.Environment.from_sphere_map(env)
        part = lambda: e.view(proj, 2048)
        whole = lambda: e.view(proj, 8192)
        """,
    "render(background='environment')": """
        m = builtin.sphere_mesh(stacks=4, slices=8)
        r = lambda size: spheremap.render(m.vertices, m.normals, m.triangles, env, modelview=mv, projection=proj,
                                          size=size, background="environment")
        part = lambda: r(2048)
        whole = lambda: r(8192)
        """,
    "default_sky": """
        d = np.random.default_rng(0).standard_normal((24 << 20, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        part = lambda: spheremap.default_sky(d[: 3 << 19])
        whole = lambda: spheremap.default_sky(d)
        """,
    # The command line's render of issue 27's item 6: pixel mode with the
    # environment behind (alone, the pixel render of this mesh finishes in
    # about 1.5 s on an idle machine, too short to tell an interrupt apart).
    "render(mode='pixel') 8000^2": """
        m = builtin.sphere_mesh(stacks=128, slices=512)
        r = lambda size: spheremap.render(m.vertices, m.normals, m.triangles, env, modelview=mv, projection=proj,
                                          size=size, mode="pixel", background="environment")
        part = lambda: r(2000)
        whole = lambda: r(8000)
        """,
}


@pytest.mark.parametrize("case", list(CASES))
def test_long_call_is_interrupted_before_it_could_finish(case):
    body = CASES[case] + """
        part()  # warm: caches, the pool, page faults of the buffers
        sixteenth = min(timed(part) for _ in range(2))
        took = interrupted(whole)
        # The process is still usable: a pool call.
        x = spheremap.rsqrt(np.full(1 << 20, 4.0, np.float32))
        print(json.dumps({"whole_estimate": 16 * sixteenth, "interrupted_after": took,
                          "usable": bool((x == 0.5).all())}), flush=True)
        """
    done = subprocess.run(
        [sys.executable, "-c", PRELUDE + textwrap.dedent(body)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-800:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["usable"]
    assert result["interrupted_after"] is not None, f"{case} was not interrupted: {result}"
    assert result["whole_estimate"] > 2.0, f"{case} is too short to tell an interrupt from its end: {result}"
    assert result["interrupted_after"] < result["whole_estimate"] / 4, f"{case} ran on after SIGINT: {result}"
