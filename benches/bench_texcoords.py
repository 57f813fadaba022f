#!/usr/bin/env python3
"""Kernel benchmark: spheremap's sphere-map texcoords against the baselines that matter.

    python benches/bench_texcoords.py [--sizes 1e4,1e6,1e7] [--threads 1,2]
                                      [--repeat K] [--markdown] [--quick]

Contenders, all on the same float32 (N,3) data, eye space:

* spheremap, precision exact / fast / approx, into a preallocated out array;
* the textbook formula as a plain C loop (benches/c/textbook.c) built here with
  gcc -O3 -march=native -fopenmp -fno-math-errno: the speed an engineer gets
  for free;
* the same loop without -fno-math-errno, for information: libm's errno handling
  then keeps gcc from vectorising it;
* the loop a graphics programmer writes for unit normals (benches/c/unit_normal.c):
  no GL_NORMALIZE, reciprocals multiplied in, same flags; fast, and wrong where a
  normal is not of unit length;
* a C streaming loop with the same memory traffic and almost no arithmetic
  (benches/c/stream.c): the memory roofline;
* for information, a numba loop as a user would write it and the numpy float64
  reference.

Throughput is in Mvert/s (median of the repeats, min-max alongside). Each
contender's max abs error in (s,t) is measured against a float64 reference on
the benchmark data and on a separate set of hard cases.

Small sizes are timed from Python (per-call overhead is part of what a user
pays there, and spheremap pays it too). Large sizes time the C contenders inside
C so that ctypes overhead cannot flatter spheremap.

Progress goes to stderr, results to stdout, so `--markdown > table.md` works.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import itertools
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from harness import OtherLoad, interleaved, log, machine_info, print_markdown_table, print_text_table, wait_for_idle
import harness  # noqa: E402

BENCH_DIR = Path(__file__).resolve().parent
C_DIR = BENCH_DIR / "c"
BUILD_DIR = BENCH_DIR / "build"

# Up to this size the C contenders are called through ctypes, once per call, like
# spheremap is called from Python; above it the ~1 us call cost is noise and the
# in-C loop gives the cleaner kernel figure.
CTYPES_MAX_N = 100_000

BYTES_PER_VERTEX = 2 * 12 + 8  # two float3 in, one float2 out

TAN_HALF_FOV = math.tan(math.radians(30.0))  # 60-degree field of view

# A short pause between measurements lets the previous contender's worker threads
# (OpenMP, rayon and numba all spin for a while before sleeping) go idle, so they
# do not steal one of the two cores from the next contender.
SETTLE_S = 0.005


# --------------------------------------------------------------------------- #
# Data
# --------------------------------------------------------------------------- #

UV_STACKS = UV_SLICES = 32  # one low-poly UV sphere per 1024 vertices


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_perpendicular(rng: np.random.Generator, axis: np.ndarray) -> np.ndarray:
    """Uniformly oriented unit vectors perpendicular to the (unit) rows of axis."""
    g = rng.normal(size=axis.shape)
    g -= np.sum(g * axis, axis=1, keepdims=True) * axis
    return _unit(g)


def make_scene(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex stream of a scene made of many small tessellated spheres.

    Each run of 1024 vertices is one 32x32 UV sphere (radius 0.2..1) placed
    entirely inside the 60-degree frustum with z in [-10,-2], so any prefix of
    the stream (the smaller benchmark sizes) is itself a realistic scene. All
    vertices are kept, back-facing ones included, as a vertex stage sees them.

    Normal lengths vary per object the ways real meshes do: half the objects
    have unit normals, a quarter a uniform non-unit scale (a scaled model), a
    quarter per-vertex lengths in [0.5,1] (averaged face normals that were never
    renormalised). 2% of the vertices are replaced by silhouette vertices of
    their sphere: normal within 1e-3 rad of perpendicular to the view ray.
    """
    rng = np.random.default_rng(seed)
    per_obj = UV_STACKS * UV_SLICES
    n_obj = -(-n // per_obj)

    radius = rng.uniform(0.2, 1.0, n_obj)
    cz = rng.uniform(-10.0 + radius, -2.0 - radius)
    # |x| <= |cx| + R and |z| >= |cz| - R, so this keeps every vertex in the frustum.
    half = TAN_HALF_FOV * (-cz - radius) - radius
    centre = np.stack([rng.uniform(-half, half), rng.uniform(-half, half), cz], axis=1)
    phase = rng.uniform(0.0, 2.0 * np.pi, n_obj)
    kind = rng.integers(0, 4, n_obj)
    obj_scale = np.where(kind == 2, 10.0 ** rng.uniform(-1.0, 1.0, n_obj), 1.0)

    idx = np.arange(n)
    obj = idx // per_obj
    j = idx % per_obj
    theta = (j // UV_SLICES + 0.5) * (np.pi / UV_STACKS)  # half-step offset: no pole duplicates
    phi = (j % UV_SLICES) * (2.0 * np.pi / UV_SLICES) + phase[obj]
    sin_t = np.sin(theta)
    normal = np.stack([sin_t * np.cos(phi), np.cos(theta), sin_t * np.sin(phi)], axis=1)
    del theta, phi, sin_t, j

    # Silhouette vertices: on a sphere, n . p = 0 where n . c = -R, a circle on
    # the sphere; pick a point on it, then tilt the normal slightly toward the eye.
    sil = np.flatnonzero(rng.random(n) < 0.02)
    c = centre[obj[sil]]
    r = radius[obj[sil]][:, None]
    c_len = np.linalg.norm(c, axis=1, keepdims=True)
    c_hat = c / c_len
    cos_a = -r / c_len
    n_sil = cos_a * c_hat + np.sqrt(1.0 - cos_a**2) * _random_perpendicular(rng, c_hat)
    u_sil = _unit(c + r * n_sil)  # exactly perpendicular to n_sil
    tilt = rng.uniform(-1e-3, 1e-3, (len(sil), 1))
    normal[sil] = np.cos(tilt) * n_sil + np.sin(tilt) * u_sil
    # Position stays on the sphere; the tilt is the only departure from geometry.

    positions = centre[obj] + radius[obj][:, None] * normal
    normal *= obj_scale[obj][:, None]
    averaged = kind[obj] == 3
    normal[averaged] *= rng.uniform(0.5, 1.0, (int(averaged.sum()), 1))

    return (np.ascontiguousarray(positions, dtype=np.float32),
            np.ascontiguousarray(normal, dtype=np.float32))


def _frustum_directions(rng: np.random.Generator, k: int, min_off_axis: float = 0.0) -> np.ndarray:
    while True:
        ab = rng.uniform(-TAN_HALF_FOV, TAN_HALF_FOV, (4 * k, 2))
        ab = ab[np.hypot(ab[:, 0], ab[:, 1]) >= math.tan(min_off_axis)][:k]
        if len(ab) == k:
            return _unit(np.column_stack([ab, -np.ones(k)]))


def make_hard_cases(k: int, seed: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """k vertices per category where float32 sphere mapping gets difficult."""
    rng = np.random.default_rng(seed)
    cases = {}

    # Silhouettes: normal within 1e-4 rad of perpendicular to the view ray,
    # tilt magnitudes spread over 1e-8..1e-4 rad, both signs.
    u = _frustum_directions(rng, k)
    n = _random_perpendicular(rng, u)
    tilt = (rng.choice([-1.0, 1.0], k) * 10.0 ** rng.uniform(-8, -4, k))[:, None]
    cases["silhouette"] = (u * rng.uniform(2, 10, (k, 1)), np.cos(tilt) * n + np.sin(tilt) * u)

    # Rim: r = -z exactly when n is parallel to u + e_z (reflection of u onto -z);
    # perturb that normal by delta. Off-axis >= 1 degree keeps u + e_z well
    # defined; either sign of n reflects the same way. (s,t) error there grows
    # like float32 epsilon / delta for any float32 kernel, so the near band is
    # reported apart from the far one instead of swamping it.
    for label, lo, hi in (("rim, 1e-4..1e-2 rad", -4, -2), ("rim, 1e-7..1e-4 rad", -7, -4)):
        u = _frustum_directions(rng, k, min_off_axis=math.radians(1.0))
        n0 = _unit(u + np.array([0.0, 0.0, 1.0]))
        delta = (10.0 ** rng.uniform(lo, hi, k))[:, None]
        n = np.cos(delta) * n0 + np.sin(delta) * _random_perpendicular(rng, n0)
        cases[label] = (u * rng.uniform(2, 10, (k, 1)), n * rng.choice([-1.0, 1.0], (k, 1)))

    # Unnormalised normals, |n| from 1e-3 to 1e3.
    u = _frustum_directions(rng, k)
    n = _unit(rng.normal(size=(k, 3))) * (10.0 ** rng.uniform(-3, 3, (k, 1)))
    cases["normal length 1e-3..1e3"] = (u * rng.uniform(2, 10, (k, 1)), n)

    # Positions from 1e-3 to 1e4 from the eye.
    u = _frustum_directions(rng, k)
    cases["distance 1e-3..1e4"] = (u * (10.0 ** rng.uniform(-3, 4, (k, 1))), _unit(rng.normal(size=(k, 3))))

    return {name: (np.ascontiguousarray(p, dtype=np.float32), np.ascontiguousarray(q, dtype=np.float32))
            for name, (p, q) in cases.items()}


# --------------------------------------------------------------------------- #
# References
# --------------------------------------------------------------------------- #

def textbook_f64(positions: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The formula in vectorised float64 numpy; also returns m (to spot the rim)."""
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    u = p / np.linalg.norm(p, axis=1, keepdims=True)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    d = np.einsum("ij,ij->i", n, u)[:, None]
    r = u - 2.0 * d * n
    m = 2.0 * np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2 + (r[:, 2] + 1.0) ** 2)
    st = np.column_stack([r[:, 0] / m + 0.5, r[:, 1] / m + 0.5])
    return st, m


def numpy_texcoords(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return textbook_f64(positions, normals)[0]


# Where the textbook m is this small, float64 itself loses the (s,t) direction
# and the "reference" is no better than the contenders.
RIM_M_CUTOFF = 1e-6


@dataclass
class Reference:
    """Float64 (s,t) and the mask of points where that value can be trusted."""
    name: str
    fn: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

    @staticmethod
    def textbook() -> "Reference":
        def fn(p, n):
            st, m = textbook_f64(p, n)
            return st, np.isfinite(st).all(axis=1) & (m >= RIM_M_CUTOFF)
        return Reference(f"numpy float64 textbook (points with m < {RIM_M_CUTOFF:g} excluded)", fn)

    @staticmethod
    def from_spheremap(ref_fn) -> "Reference":
        def fn(p, n):
            st = np.asarray(ref_fn(p.astype(np.float64), n.astype(np.float64)), dtype=np.float64)
            if st.shape != (len(p), 2):
                raise ValueError(f"spheremap.reference returned shape {st.shape}")
            return st, np.isfinite(st).all(axis=1)
        return Reference("spheremap.reference.sphere_texcoords", fn)


def max_abs_err(st: np.ndarray, ref: tuple[np.ndarray, np.ndarray]) -> float:
    ref_st, trusted = ref
    st = np.asarray(st, dtype=np.float64)
    err = np.abs(st - ref_st)
    # NaN/inf where the reference is finite is the worst error, not a skipped point.
    err[~np.isfinite(st)] = np.inf
    err = err[trusted]
    return float(err.max()) if err.size else math.nan


# --------------------------------------------------------------------------- #
# Compiled C contenders
# --------------------------------------------------------------------------- #

BASE_CFLAGS = ["-O3", "-march=native", "-fopenmp"]
# Without -fno-math-errno gcc keeps a branch to libm around every sqrtf (to set
# errno) and refuses to vectorise; the flag changes no result. See textbook.c.
VEC_CFLAGS = BASE_CFLAGS + ["-fno-math-errno"]


@dataclass
class CLib:
    lib: ctypes.CDLL
    vectorised: str                          # what gcc's -fopt-info-vec said, for the header


def build_c(source: str, out_name: str, flags: list[str]) -> CLib:
    BUILD_DIR.mkdir(exist_ok=True)
    so = BUILD_DIR / f"lib{out_name}.so"
    vec_log = BUILD_DIR / f"{out_name}.vec.txt"
    cmd = ["gcc", *flags, "-fPIC", "-shared", f"-fopt-info-vec-optimized={vec_log}",
           "-o", str(so), str(C_DIR / source), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    lines = [l for l in vec_log.read_text().splitlines() if "loop vectorized" in l]
    widths = sorted({l.split("using")[-1].strip() for l in lines if "using" in l})
    vectorised = f"yes ({', '.join(widths)})" if lines else "no"

    lib = ctypes.CDLL(str(so))
    lib.kernel_run.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_ssize_t, ctypes.c_int]
    lib.kernel_run.restype = None
    lib.kernel_time_ns.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_ssize_t, ctypes.c_int, ctypes.c_int64]
    lib.kernel_time_ns.restype = ctypes.c_int64
    return CLib(lib, vectorised)


# --------------------------------------------------------------------------- #
# Contenders
# --------------------------------------------------------------------------- #

@dataclass
class Prepared:
    """A contender bound to one data set and thread count."""
    call: Callable[[], np.ndarray]           # one call, returns the (s,t) it wrote
    time_calls: Callable[[int], int]         # wall ns for k back-to-back calls
    timing: str                              # how time_calls measures


@dataclass
class Contender:
    key: str
    label: str
    prepare: Callable[[np.ndarray, np.ndarray, int], Prepared]
    threaded: bool = True
    computes: bool = True                    # False for the roofline: no error figure
    sizes: Optional[Callable[[int], bool]] = None  # restrict to some sizes
    hard_errors: dict[str, float] = field(default_factory=dict)


def python_timer(fn: Callable[[], object]) -> Callable[[int], int]:
    def time_calls(k: int) -> int:
        loop = itertools.repeat(None, k)
        start = time.perf_counter_ns()
        for _ in loop:
            fn()
        return time.perf_counter_ns() - start
    return time_calls


def c_contender(key: str, label: str, clib: CLib, *, in_c: Optional[bool], computes: bool = True) -> Contender:
    """in_c=None picks by size (ctypes up to CTYPES_MAX_N, in-C above)."""
    def prepare(pos, nrm, threads):
        out = np.empty((len(pos), 2), dtype=np.float32)
        args = (ctypes.c_void_p(pos.ctypes.data), ctypes.c_void_p(nrm.ctypes.data),
                ctypes.c_void_p(out.ctypes.data), ctypes.c_ssize_t(len(pos)), ctypes.c_int(threads))
        kernel_run = clib.lib.kernel_run
        kernel_time_ns = clib.lib.kernel_time_ns

        def run():
            kernel_run(*args)

        def call():
            run()
            return out

        use_c_loop = in_c if in_c is not None else len(pos) > CTYPES_MAX_N
        if use_c_loop:
            return Prepared(call, lambda k: int(kernel_time_ns(*args, k)), "in-C loop")
        return Prepared(call, python_timer(run), "ctypes")

    sizes = None
    if in_c is True:
        sizes = lambda n: n <= CTYPES_MAX_N  # only adds information where ctypes is the main figure
    return Contender(key, label, prepare, computes=computes, sizes=sizes)


def spheremap_contender(sm, mode: str) -> Contender:
    def prepare(pos, nrm, threads):
        sm.set_num_threads(threads)
        # A thread pool that cannot be resized would silently mislabel the row.
        if hasattr(sm, "get_num_threads") and sm.get_num_threads() != threads:
            raise RuntimeError(f"set_num_threads({threads}) left get_num_threads() = {sm.get_num_threads()}")
        out = np.empty((len(pos), 2), dtype=np.float32)
        f = sm.sphere_texcoords

        def run():
            f(pos, nrm, precision=mode, out=out)

        def call():
            run()
            return out

        return Prepared(call, python_timer(run), "py call")

    return Contender(f"sm-{mode}", f"spheremap {mode}", prepare)


def fake_contender(sm, mapping: str, label: str) -> Contender:
    """A cheaper lookup than GL_SPHERE_MAP (spheremap.fakes): its error against
    the sphere map's coordinates is the texture-coordinate error it costs."""
    def prepare(pos, nrm, threads):
        sm.set_num_threads(threads)
        out = np.empty((len(pos), 2), dtype=np.float32)

        def run():
            sm.sphere_texcoords(pos, nrm, mapping=mapping, out=out)

        def call():
            run()
            return out

        return Prepared(call, python_timer(run), "py call")

    return Contender(f"sm-{mapping}", label, prepare, threaded=False)


def numba_contender(numba) -> Contender:
    # Constants as float32 so nothing in the loop is promoted to float64, as a
    # user who asked for float32 would make sure of.
    one, two, half = np.float32(1.0), np.float32(2.0), np.float32(0.5)

    @numba.njit(fastmath=True, parallel=True)
    def texcoords(pos, nrm, out):
        for i in numba.prange(pos.shape[0]):
            px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
            nx, ny, nz = nrm[i, 0], nrm[i, 1], nrm[i, 2]
            plen = np.sqrt(px * px + py * py + pz * pz)
            ux, uy, uz = px / plen, py / plen, pz / plen
            nlen = np.sqrt(nx * nx + ny * ny + nz * nz)
            nx, ny, nz = nx / nlen, ny / nlen, nz / nlen
            d = nx * ux + ny * uy + nz * uz
            rx = ux - two * d * nx
            ry = uy - two * d * ny
            rz = uz - two * d * nz
            m = two * np.sqrt(rx * rx + ry * ry + (rz + one) * (rz + one))
            out[i, 0] = rx / m + half
            out[i, 1] = ry / m + half

    def prepare(pos, nrm, threads):
        numba.set_num_threads(threads)
        out = np.empty((len(pos), 2), dtype=np.float32)

        def run():
            texcoords(pos, nrm, out)

        def call():
            run()
            return out

        return Prepared(call, python_timer(run), "py call")

    return Contender("numba", "numba njit fastmath prange", prepare)


def numpy_contender() -> Contender:
    def prepare(pos, nrm, threads):
        return Prepared(lambda: numpy_texcoords(pos, nrm),
                        python_timer(lambda: numpy_texcoords(pos, nrm)), "py call")
    return Contender("numpy", "numpy float64 (textbook)", prepare, threaded=False)


# --------------------------------------------------------------------------- #
# Measurement
# --------------------------------------------------------------------------- #

@dataclass
class Row:
    n: int
    threads: Optional[int]
    contender: Contender
    timing: str
    mvert: list[float]
    err: Optional[float]
    group_threads: int          # rows measured together share ratio baselines
    other_load: float           # cores busy with other processes meanwhile

    @property
    def median(self) -> float:
        return statistics.median(self.mvert)


def calibrate(time_calls: Callable[[int], int], min_time_s: float) -> int:
    """Calls per measurement so that one measurement lasts >= min_time_s."""
    k = 1
    while True:
        ns = time_calls(k)
        if ns >= 0.1 * min_time_s * 1e9 or k >= 1 << 30:
            break
        k *= 4
    # 20% headroom so a slightly faster repeat still meets the minimum.
    return max(1, math.ceil(k * 1.2 * min_time_s * 1e9 / max(ns, 1)))


def run_group(n: int, threads: int, contenders: list[Contender], pos: np.ndarray, nrm: np.ndarray,
              ref: tuple[np.ndarray, np.ndarray], repeat: int, min_time_s: float,
              notes: list[str]) -> list[Row]:
    t_group = time.perf_counter()
    prepared = []
    for c in contenders:
        try:
            p = c.prepare(pos, nrm, threads)
            st = p.call()  # warm-up: page faults, JIT, thread-pool start
            err = max_abs_err(st, ref) if c.computes else None
            k = calibrate(p.time_calls, min_time_s)
        except Exception as exc:  # a contender that breaks must not sink the whole run
            notes.append(f"{c.label} skipped at N={fmt_n(n)}, {threads} thread(s): {type(exc).__name__}: {exc}")
            log(f"  ! {notes[-1]}")
            continue
        prepared.append((c, p, k, err))

    # Interleaved (A B C A B C ...), so drift on a shared machine hits all alike.
    meter = OtherLoad()
    samplers = {i: (lambda p=p, k=k: n * k * 1e3 / p.time_calls(k)) for i, (c, p, k, err) in enumerate(prepared)}
    mvert = interleaved(samplers, repeat, settle_s=SETTLE_S,
                        progress=lambda done: log(f"  N={fmt_n(n)} threads={threads}: repeat {done}/{repeat}"))
    load = meter.cores()
    log(f"  N={fmt_n(n)} threads={threads}: {time.perf_counter() - t_group:.0f} s, other load {load:.2f} cores")
    return [Row(n, threads if c.threaded else None, c, p.timing, mvert[i], err, threads, load)
            for i, (c, p, k, err) in enumerate(prepared)]


# --------------------------------------------------------------------------- #
# Reporting
# --------------------------------------------------------------------------- #

#: Cores other processes may take while a group runs before its figures are marked not clean in their rows.
NOT_CLEAN_LOAD = 0.25
#: A row's share of the stream loop's speed above this (10% for timing noise) means the roofline's own run
#: was disturbed: no "% roofline" is printed for it.
ROOFLINE_SLACK = 1.1


def fmt_n(n: int) -> str:
    k = round(math.log10(n)) if n > 0 else 0
    return f"1e{k}" if n == 10**k else str(n)


def fmt_err(x: Optional[float]) -> str:
    if x is None:
        return "-"
    if math.isnan(x):
        return "n/a"
    return "0" if x == 0 else f"{x:.1e}"


def table_rows(rows: list[Row]) -> tuple[list[str], list[list[str]]]:
    header = ["N", "threads", "contender", "timing", "Mvert/s", "min-max", "GB/s",
              "x C loop", "x unit-normal C", "% roofline", "max err", "hard max err", "other load"]
    body = []
    for _, group in itertools.groupby(rows, key=lambda r: (r.n, r.group_threads)):
        group = list(group)
        c_loop = next((r.median for r in group if r.contender.key == "c"), None)
        unit_loop = next((r.median for r in group if r.contender.key == "c-unit"), None)
        roof = next((r.median for r in group if r.contender.key == "stream"), None)
        for r in group:
            med = r.median
            clean = r.other_load <= NOT_CLEAN_LOAD
            # Nothing outruns the memory roofline on data that misses the cache: a share above it means
            # the stream loop's own run was disturbed (or N fits in cache), so there is no figure to give.
            share = 100 * med / roof if roof else None
            if share is None:
                roof_cell = "-"
            elif share > 100 * ROOFLINE_SLACK:
                roof_cell = "n/a: roofline run disturbed"
            else:
                roof_cell = f"{share:.0f}%" + ("" if clean else " (not clean)")
            body.append([
                fmt_n(r.n),
                str(r.threads) if r.threads is not None else "1*",
                r.contender.label,
                r.timing,
                f"{med:.0f}" if med >= 100 else f"{med:.1f}",
                f"{min(r.mvert):.0f}-{max(r.mvert):.0f}" if med >= 100 else f"{min(r.mvert):.1f}-{max(r.mvert):.1f}",
                f"{med * BYTES_PER_VERTEX / 1e3:.1f}",
                f"{med / c_loop:.2f}" if c_loop else "-",
                f"{med / unit_loop:.2f}" if unit_loop else "-",
                roof_cell,
                fmt_err(r.err),
                fmt_err(max(r.contender.hard_errors.values(), default=None))
                if r.contender.computes and r.contender.hard_errors else "-",
                f"{r.other_load:.2f}" + ("" if clean else " NOT CLEAN"),
            ])
    return header, body


# --------------------------------------------------------------------------- #
# Main
# --------------------------------------------------------------------------- #

def parse_list(text: str, conv) -> list:
    return [conv(float(x)) for x in text.split(",") if x.strip()]


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", help="comma list of vertex counts (default 1e4,1e6,1e7)")
    ap.add_argument("--threads", help="comma list of thread counts (default 1,2)")
    ap.add_argument("--repeat", type=int, help="measurements per contender, median reported (default 7)")
    ap.add_argument("--min-time", type=float, help="seconds per measurement (default 0.2)")
    ap.add_argument("--markdown", action="store_true", help="print markdown for BENCHMARKS.md")
    ap.add_argument("--quick", action="store_true",
                    help="~20 s smoke run: sizes 1e4,1e6, 5 measurements of 0.05 s (rough figures)")
    ap.add_argument("--only", help="comma list of contender keys to run "
                    "(sm-exact,sm-fast,sm-approx,sm-normal,sm-matcap,c,c-inc,c-literal,c-unit,stream,numba,numpy)")
    ap.add_argument("--wait-idle", type=float, default=0.0, metavar="SECONDS",
                    help="before each size/threads group, wait up to this long for other "
                    "processes to leave the cores (default 0: do not wait)")
    ap.add_argument("--reruns", type=int, default=1, metavar="K",
                    help="run a size/threads group again, up to K times, while other processes took more than "
                    f"{NOT_CLEAN_LOAD} core meanwhile, keeping the calmest run; its rows still say NOT CLEAN "
                    "if it stays so (default 1)")
    ap.add_argument("--json", metavar="FILE", help="also write every figure, the machine and the notes as JSON")
    ap.add_argument("--seed", type=int, default=20240613)
    args = ap.parse_args()
    args.sizes = parse_list(args.sizes, int) if args.sizes else (
        [10**4, 10**6] if args.quick else [10**4, 10**6, 10**7])
    args.threads = parse_list(args.threads, int) if args.threads else [1, 2]
    args.repeat = args.repeat or (5 if args.quick else 7)
    args.min_time = args.min_time or (0.05 if args.quick else 0.2)
    args.only = set(args.only.split(",")) if args.only else None
    return args


def collect_contenders(info: dict[str, str], notes: list[str]):
    """Every contender that can run here, plus the spheremap and numba modules (or None)."""
    contenders: list[Contender] = []

    sm = None
    try:
        import spheremap as sm
        missing = [a for a in ("sphere_texcoords", "set_num_threads") if not hasattr(sm, a)]
        if missing:
            raise AttributeError(f"spheremap has no {', '.join(missing)}")
        info["spheremap"] = getattr(sm, "__version__", "(no __version__)")
        try:
            core = importlib.import_module("spheremap._core")
        except ImportError:
            core = None
        isa = getattr(core, "isa", None)
        if isa is not None:
            info["spheremap isa"] = str(isa() if callable(isa) else isa)
        if hasattr(sm, "get_num_threads"):
            info["spheremap default threads"] = str(sm.get_num_threads())
        contenders += [spheremap_contender(sm, mode) for mode in ("exact", "fast", "approx")]
        contenders += [fake_contender(sm, "normal", "spheremap normal-only (fake)"),
                       fake_contender(sm, "matcap", "spheremap matcap (fake)")]
    except Exception as exc:  # not built yet, or half built: the rest still runs
        sm = None
        notes.append(f"spheremap contenders skipped: {type(exc).__name__}: {exc}")

    try:
        tb = build_c("textbook.c", "textbook", VEC_CFLAGS)
        tb_literal = build_c("textbook.c", "textbook_literal", BASE_CFLAGS)
        un = build_c("unit_normal.c", "unit_normal", VEC_CFLAGS)
        st = build_c("stream.c", "stream", VEC_CFLAGS)
        info["C flags"] = " ".join(VEC_CFLAGS)
        info["gcc vectorised"] = (f"textbook {tb.vectorised}; unit-normal {un.vectorised}; stream {st.vectorised}; "
                                  f"textbook with only {' '.join(BASE_CFLAGS)}: {tb_literal.vectorised}")
        contenders += [
            c_contender("c", "C textbook loop", tb, in_c=None),
            c_contender("c-inc", "C textbook loop", tb, in_c=True),
            c_contender("c-literal", "C textbook, no -fno-math-errno", tb_literal, in_c=None),
            c_contender("c-unit", "C unit-normal loop", un, in_c=None),
            c_contender("stream", "C stream (roofline)", st, in_c=None, computes=False),
        ]
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        notes.append(f"C contenders skipped: gcc build failed: {detail.strip()[:300]}")

    numba = None
    try:
        import numba
        info["numba"] = numba.__version__
        contenders.append(numba_contender(numba))
    except Exception as exc:
        numba = None
        notes.append(f"numba contender skipped: {type(exc).__name__}: {exc}")

    contenders.append(numpy_contender())
    return contenders, sm, numba


def choose_references(sm, pos: np.ndarray, nrm: np.ndarray, notes: list[str]) -> tuple[Reference, Reference]:
    """(reference for the benchmark data, reference for the hard cases)."""
    textbook = Reference.textbook()
    if sm is None:
        return textbook, textbook
    try:
        ref_fn = importlib.import_module("spheremap.reference").sphere_texcoords
    except (ImportError, AttributeError):
        notes.append("spheremap.reference.sphere_texcoords not found; numpy float64 textbook is the reference")
        return textbook, textbook
    candidate = Reference.from_spheremap(ref_fn)
    try:
        # A high-precision reference may be far too slow for 1e7 points; the
        # benchmark data is benign, where the float64 textbook is exact enough.
        probe = min(len(pos), 10_000)
        t0 = time.perf_counter()
        candidate.fn(pos[:probe], nrm[:probe])
        projected = (time.perf_counter() - t0) * len(pos) / probe
    except Exception as exc:
        notes.append(f"spheremap.reference failed ({type(exc).__name__}: {exc}); numpy float64 textbook used")
        return textbook, textbook
    if projected > 30.0:
        notes.append(f"spheremap.reference would take ~{projected:.0f} s on the benchmark data: "
                     "numpy float64 textbook used there, spheremap.reference on the hard cases")
        return textbook, candidate
    return candidate, candidate


def measure_hard_errors(contenders: list[Contender], hard, hard_refs, threads: int, notes: list[str]) -> None:
    """Fills contender.hard_errors; drops contenders that fail. Also JIT-compiles numba."""
    by_key = {c.key: c for c in contenders}
    for c in list(contenders):
        if not c.computes or c.key == "c-inc":
            continue
        try:
            for name, (p, q) in hard.items():
                c.hard_errors[name] = max_abs_err(c.prepare(p, q, threads).call(), hard_refs[name])
        except Exception as exc:
            notes.append(f"{c.label} dropped: hard-case run failed: {type(exc).__name__}: {exc}")
            contenders.remove(c)
    if "c-inc" in by_key and "c" in by_key:
        by_key["c-inc"].hard_errors = by_key["c"].hard_errors  # same library, same numbers


def report(args, info: dict[str, str], rows: list[Row], contenders: list[Contender],
           hard_names: list[str], hard_size: int, notes: list[str]) -> None:
    header, body = table_rows(rows)
    hard_header = ["contender"] + hard_names
    hard_body = [[c.label] + [fmt_err(c.hard_errors.get(h)) for h in hard_names]
                 for c in contenders if c.computes and c.hard_errors and c.key != "c-inc"]
    hard_title = f"max abs error in (s,t), hard cases ({hard_size:,} float32 vertices per category)"
    legend = [
        "Mvert/s: median over the repeats; min-max is the spread. GB/s counts the 32 bytes each vertex must move.",
        "C stream (roofline): same loads and stores, trivial math; the practical memory limit for this access "
        "pattern with ordinary stores, not a hardware peak.",
        "x C loop, % roofline: this row's median over the C textbook loop's and the C stream loop's, "
        "same N and threads.",
        "timing: 'ctypes' and 'py call' time each call from Python, overhead included; 'in-C loop' repeats "
        f"the call inside C. The C loops are called through ctypes for N <= {CTYPES_MAX_N:,}.",
        "threads 1*: a single-threaded contender, run once per N.",
        "max err: against the float64 reference on the benchmark data; hard max err: worst hard-case category.",
        "other load: cores busy with other processes (and hypervisor steal) while that N/threads group ran.",
    ]
    busy = sorted({(fmt_n(r.n), r.group_threads) for r in rows if r.other_load > NOT_CLEAN_LOAD})
    if busy:
        notes = notes + ["other processes took > 0.25 core during " + ", ".join(f"N={n}/{t} thr" for n, t in busy)
                         + ": those figures are not clean (2-thread ones suffer most); "
                         "rerun on an idle machine or with --wait-idle"]
    if args.markdown:
        print("Machine and run:\n")
        for k, v in info.items():
            print(f"- {k}: {v}")
        print()
        print_markdown_table(header, body)
        print(f"\n{hard_title[0].upper() + hard_title[1:]}:\n")
        print_markdown_table(hard_header, hard_body)
        print()
        for line in legend + notes:
            print(f"- {line}")
    else:
        for k, v in info.items():
            print(f"{k + ':':32s} {v}")
        print()
        print_text_table(header, body, gap_on_first_column=True)
        print(f"\n{hard_title}:")
        print_text_table(hard_header, hard_body)
        print()
        for line in legend + notes:
            print(f"note: {line}")


HARD_CASES_PER_CATEGORY = 25_000


def main() -> int:
    args = parse_args()
    notes: list[str] = []
    info = machine_info()
    if max(args.threads) > (os.cpu_count() or 1):
        notes.append(f"more threads requested than the {os.cpu_count()} cores: figures are oversubscribed")

    contenders, sm, numba = collect_contenders(info, notes)
    if args.only:
        contenders = [c for c in contenders if c.key in args.only]

    n_max = max(args.sizes)
    log(f"generating {n_max:,} vertices ({n_max * 24 / 1e6:.0f} MB of inputs) ...")
    pos_all, nrm_all = make_scene(n_max, args.seed)
    hard = make_hard_cases(HARD_CASES_PER_CATEGORY, args.seed + 1)

    bench_ref, hard_ref = choose_references(sm, pos_all, nrm_all, notes)
    info["reference (benchmark data)"] = bench_ref.name
    info["reference (hard cases)"] = hard_ref.name
    if bench_ref.name.startswith("numpy"):
        notes.append("the numpy float64 contender is the benchmark-data reference itself, so its error is 0")
    log("computing float64 references ...")
    ref_all = bench_ref.fn(pos_all, nrm_all)
    hard_refs = {name: hard_ref.fn(p, q) for name, (p, q) in hard.items()}
    excluded = {name: int((~trusted).sum()) for name, (_, trusted) in hard_refs.items()}
    if any(excluded.values()):
        notes.append("hard-case points left out of the error (reference untrustworthy there): "
                     + ", ".join(f"{k} {v}" for k, v in excluded.items() if v))

    log("hard-case errors ...")
    measure_hard_errors(contenders, hard, hard_refs, args.threads[0], notes)
    if numba is not None and any(c.key == "numba" for c in contenders):
        info["numba threading layer"] = numba.threading_layer()

    rows: list[Row] = []
    t_start = time.perf_counter()
    for n in args.sizes:
        pos, nrm = pos_all[:n], nrm_all[:n]  # prefixes of C-contiguous arrays stay contiguous
        ref = (ref_all[0][:n], ref_all[1][:n])
        for i, threads in enumerate(args.threads):
            group = [c for c in contenders
                     if (c.threaded or i == 0) and (c.sizes is None or c.sizes(n))]
            if args.wait_idle > 0:
                wait_for_idle(args.wait_idle)
            got = run_group(n, threads, group, pos, nrm, ref, args.repeat, args.min_time, notes)
            for _ in range(args.reruns):  # a disturbed group is run again; the calmer run is kept
                if not got or got[0].other_load <= NOT_CLEAN_LOAD:
                    break
                log(f"  N={fmt_n(n)} threads={threads}: other load {got[0].other_load:.2f} cores, run again")
                again = run_group(n, threads, group, pos, nrm, ref, args.repeat, args.min_time, notes)
                if again and again[0].other_load < got[0].other_load:
                    got = again
            rows += got
    info["run"] = (f"sizes {','.join(fmt_n(s) for s in args.sizes)}; threads {','.join(map(str, args.threads))}; "
                   f"{args.repeat} interleaved measurements of >= {args.min_time:g} s per contender; "
                   f"timing took {time.perf_counter() - t_start:.0f} s")

    report(args, info, rows, contenders, list(hard), HARD_CASES_PER_CATEGORY, notes)
    if args.json:
        write_json(args.json, info, rows, contenders, notes)
    return 0


def write_json(path: str, info: dict[str, str], rows: list[Row], contenders: list[Contender],
               notes: list[str]) -> None:
    """Every figure of the run, so that runs on two machines can be compared."""
    import json

    doc = {
        "machine": info,
        "rows": [dict(n=r.n, threads=r.threads, group_threads=r.group_threads, key=r.contender.key,
                      label=r.contender.label, timing=r.timing, mvert_per_s=r.median, mvert_samples=r.mvert,
                      max_err=r.err, other_load=r.other_load) for r in rows],
        "hard_errors": {c.key: dict(label=c.label, **c.hard_errors) for c in contenders if c.hard_errors},
        "notes": notes,
    }
    Path(path).write_text(json.dumps(doc, indent=1, allow_nan=True))
    log(f"wrote {path}")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('texcoords', 'Texture coordinates: sphere_texcoords against the C loops', main, isa=_isa))
