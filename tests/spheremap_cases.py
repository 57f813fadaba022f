"""Shared test data and oracles for the spheremap test suite (not a test module).

* ``kernel``/``oracle``: the compiled float32 kernel with a forced instruction
  set, and ``spheremap.reference`` on the same float32 values in float64.
* Data-set generators written against a small ``Sampler`` interface, so that
  each data set exists both as a fixed-seed numpy generator (``make``) and as
  a hypothesis strategy (``HypothesisSampler``): the same code decides what a
  "near-rim" or "silhouette" vertex is in both.
* ``mp_textbook``: the GL formula exactly as the specification writes it, in
  50-digit mpmath, as the oracle for the float64 reference itself.
"""

from __future__ import annotations

import functools
import math
from typing import Callable, Dict, Tuple

import numpy as np

from spheremap import _core
from spheremap import reference as ref

ISAS: Tuple[str, ...] = tuple(_core.supported_isas())
MODES: Tuple[str, ...] = ("exact", "fast", "approx")

# Largest error in s or t against the exact result, float32 input (sphere_texcoords
# docstring, as of a1aa123; the task brief's older 1.5e-6 / 5e-6 / 4.9e-4 are looser).
TEXCOORD_BOUND: Dict[str, float] = {"exact": 4e-7, "fast": 5e-6, "approx": 4.2e-4}
# "Within 1e-7 radians of the singular direction the float64 rounding of the
# reflection adds up to 3.3e-16 / angle to each."
NEAR_SINGULAR_ANGLE = 1e-7
NEAR_SINGULAR_GROWTH = 3.3e-16
# "1.2e-4 with AVX-512's rsqrt14 estimate", "6.8e-5 with NEON's" (docs/accuracy.md).
APPROX_BY_ISA: Dict[str, float] = {"avx512": 1.2e-4, "neon": 6.8e-5}


def texcoord_bound(mode: str, theta, isa: str = "") -> np.ndarray:
    """The documented float32 bound at angle theta (rad) from the singular direction."""
    base = APPROX_BY_ISA.get(isa, TEXCOORD_BOUND[mode]) if mode == "approx" else TEXCOORD_BOUND[mode]
    theta = np.asarray(theta, dtype=np.float64)
    with np.errstate(divide="ignore"):
        extra = np.where(theta < NEAR_SINGULAR_ANGLE, NEAR_SINGULAR_GROWTH / theta, 0.0)
    return base + extra

# The kernel's float64 fallback ring: rz < 0 and rx^2 + ry^2 <= |r|^2 / 256,
# i.e. within asin(1/16) of the singular direction (0, 0, -1).
RING_TAU2 = 1.0 / 256.0
RING_THETA = math.asin(math.sqrt(RING_TAU2))
# The float32 reflection of the fast and approx modes is kept only for lanes
# at least asin(2^-3.5) (fast, fused multiply-adds), asin(1/8) (fast, SSE2)
# or asin(2^-7) (approx) from the singular direction; closer lanes take the
# float64 reflection (texgen.rs, NARROW_RIM_FAST, NARROW_RIM_FAST_UNFUSED
# and NARROW_RIM_APPROX).
NARROW_THETAS = (math.asin(2.0 ** -3.5), math.asin(1.0 / 8.0), math.asin(2.0 ** -7))

F32_TINY = float(np.finfo(np.float32).smallest_subnormal)  # 2^-149
F32_NORMAL = float(np.finfo(np.float32).tiny)  # 2^-126
F32_MAX = float(np.finfo(np.float32).max)


# ---------------------------------------------------------------------------
# The kernel and the oracles


def kernel(p: np.ndarray, n: np.ndarray, mode: str, isa: str) -> np.ndarray:
    """The float32 kernel on a forced instruction set, eye space."""
    p = np.ascontiguousarray(p, dtype=np.float32)
    n = np.ascontiguousarray(n, dtype=np.float32)
    out = np.empty((p.shape[0], 2), dtype=np.float32)
    _core.sphere_texcoords(p, n, out, mode, None, None, isa)
    return out


def oracle(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """spheremap.reference on the float32 values, in float64."""
    p64 = np.asarray(p, dtype=np.float32).astype(np.float64)
    n64 = np.asarray(n, dtype=np.float32).astype(np.float64)
    return ref.sphere_texcoords(p64, n64)


def rim_angle(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Angle (rad) between GL's reflection r and the singular direction (0, 0, -1).

    Computed in float64 from the given values with the reference's special
    cases (p = 0 means straight ahead, n = 0 reflects nothing).
    """
    p = np.asarray(p, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    p = np.where((p == 0).all(axis=-1, keepdims=True), np.array([0.0, 0.0, -1.0]), p)
    u = ref.normalize(p)
    r = ref.reflect(u, ref.normalize(n))
    return np.arctan2(np.hypot(r[..., 0], r[..., 1]), -r[..., 2])


def max_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per vertex, the larger of |ds| and |dt| (NaN where either is NaN)."""
    return np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).max(axis=-1)


def describe_worst(err: np.ndarray, p: np.ndarray, n: np.ndarray, got: np.ndarray, want: np.ndarray) -> str:
    """A reproducible description of the vertex with the largest error."""
    i = int(np.nanargmax(err))
    theta = float(rim_angle(p[i], n[i]))
    return (
        f"worst vertex #{i} of {len(err)}: error {err[i]:.4g}; "
        f"p = np.array({[float(x) for x in p[i]]}, np.{p.dtype}), n = np.array({[float(x) for x in n[i]]}, np.{n.dtype}); "
        f"kernel {[float(x) for x in got[i]]}, oracle {[float(x) for x in want[i]]}; "
        f"angle to (0,0,-1) {theta:.6g} rad; {int((err > 0).sum())} vertices with error > 0"
    )


@functools.lru_cache(maxsize=None)
def _mp():
    import mpmath

    ctx = mpmath.mp.clone()
    ctx.dps = 50
    return ctx


def mp_textbook(p, n) -> Tuple[float, float]:
    """GL_SPHERE_MAP exactly as written in the spec, in 50-digit arithmetic.

    u = p/|p|, n/|n|, r = u - 2 (n.u) n, m = 2 sqrt(rx^2 + ry^2 + (rz+1)^2),
    (s, t) = (rx/m + 1/2, ry/m + 1/2). The inputs are taken exactly (as
    binary floats). Raises ZeroDivisionError at the singularity itself.
    """
    mp = _mp()
    pv = [mp.mpf(float(x)) for x in p]
    nv = [mp.mpf(float(x)) for x in n]
    lp = mp.sqrt(sum(x * x for x in pv))
    ln = mp.sqrt(sum(x * x for x in nv))
    u = [x / lp for x in pv]
    nu = [x / ln for x in nv]
    d = sum(a * b for a, b in zip(nu, u))
    r = [a - 2 * d * b for a, b in zip(u, nu)]
    m = 2 * mp.sqrt(r[0] ** 2 + r[1] ** 2 + (r[2] + 1) ** 2)
    if m == 0:
        raise ZeroDivisionError("r = (0, 0, -1): the rim singularity")
    half = mp.mpf(1) / 2
    return float(r[0] / m + half), float(r[1] / m + half)


# ---------------------------------------------------------------------------
# Samplers: where the random numbers of a data set come from


class NumpySampler:
    """Random numbers from a seeded numpy Generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def uniform(self, lo: float, hi: float, size) -> np.ndarray:
        return self.rng.uniform(lo, hi, size)

    def loguniform(self, lo: float, hi: float, size) -> np.ndarray:
        return np.exp(self.rng.uniform(math.log(lo), math.log(hi), size))

    def normal(self, size) -> np.ndarray:
        return self.rng.standard_normal(size)

    def integers(self, lo: int, hi: int, size) -> np.ndarray:
        """Integers in [lo, hi] (inclusive)."""
        return self.rng.integers(lo, hi + 1, size)

    def sign(self, size) -> np.ndarray:
        return self.rng.choice([-1.0, 1.0], size)


class HypothesisSampler:
    """The same interface, every number drawn from hypothesis (so it shrinks)."""

    def __init__(self, data):
        from hypothesis import strategies as st

        self.data = data
        self.st = st

    def _draw(self, strategy, size) -> np.ndarray:
        shape = (size,) if np.isscalar(size) else tuple(size)
        count = int(np.prod(shape))
        vals = self.data.draw(self.st.lists(strategy, min_size=count, max_size=count))
        return np.array(vals, dtype=np.float64).reshape(shape)

    def uniform(self, lo, hi, size):
        return self._draw(self.st.floats(lo, hi, allow_nan=False, allow_infinity=False), size)

    def loguniform(self, lo, hi, size):
        return np.exp(self.uniform(math.log(lo), math.log(hi), size))

    def normal(self, size):
        return self.uniform(-3.0, 3.0, size)

    def integers(self, lo, hi, size):
        return self._draw(self.st.integers(lo, hi), size).astype(np.int64)

    def sign(self, size):
        return self._draw(self.st.sampled_from([-1.0, 1.0]), size)


# ---------------------------------------------------------------------------
# Data sets. Each takes a sampler and a count and returns float64 (p, n);
# ``make`` rounds them to float32 (the values the kernel and oracle see).


def unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    fallback = np.zeros_like(v)
    fallback[..., 0] = 1.0
    return np.where(norm > 0, v / np.where(norm > 0, norm, 1.0), fallback)


def view_dirs(s, count: int, max_deg: float, min_deg: float = 0.0) -> np.ndarray:
    """Unit eye-to-vertex directions at an angle in [min_deg, max_deg] from -z."""
    a = np.deg2rad(s.uniform(min_deg, max_deg, count))
    az = s.uniform(0.0, 2 * math.pi, count)
    return np.stack([np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), -np.cos(a)], axis=-1)


def rim_normals(s, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Unit normals (facing the viewer) that reflect u to within theta of (0, 0, -1).

    The target reflection r lies at angle theta from -z (random azimuth); the
    normal is along r - u (GL: u - r = 2 (n.u) n), the bisector of u and
    (0, 0, 1) in the limit.
    """
    az = s.uniform(0.0, 2 * math.pi, len(u))
    r = np.stack([np.sin(theta) * np.cos(az), np.sin(theta) * np.sin(az), -np.cos(theta)], axis=-1)
    return unit(r - u)


def _on_axis(s, u: np.ndarray, frac: float) -> np.ndarray:
    u = u.copy()
    u[s.uniform(0.0, 1.0, len(u)) < frac] = [0.0, 0.0, -1.0]
    return u


def _distance(s, count: int) -> np.ndarray:
    return s.loguniform(1e-2, 1e3, count)[:, None]


def ds_random_unit(s, count):
    """In front of the eye (up to 89 deg off axis), random unit normals."""
    return view_dirs(s, count, 89.0) * _distance(s, count), unit(s.normal((count, 3)))


def ds_random_scaled(s, count):
    """As random_unit, with |n| log-uniform in [1e-6, 1e6]."""
    p = view_dirs(s, count, 89.0) * _distance(s, count)
    return p, unit(s.normal((count, 3))) * s.loguniform(1e-6, 1e6, count)[:, None]


def ds_silhouette(s, count):
    """Normal perpendicular to the view ray, tilted by 1e-8..1e-1 rad toward or away from the viewer.

    A quarter on the axis (where the silhouette is the rim singularity), one
    in ten untilted.
    """
    u = _on_axis(s, view_dirs(s, count, 89.0), 0.25)
    perp = unit(np.cross(u, s.normal((count, 3))))
    delta = s.loguniform(1e-8, 1e-1, count)
    delta[s.uniform(0.0, 1.0, count) < 0.1] = 0.0
    toward = s.sign(count)  # +1: toward the viewer (along -u)
    nrm = np.cos(delta)[:, None] * perp - (toward * np.sin(delta))[:, None] * u
    return u * _distance(s, count), nrm * s.loguniform(1e-3, 1e3, count)[:, None]


def ds_near_rim(s, count):
    """Reflection within 1e-7..1e-1 rad of (0, 0, -1); vertices on axis (1/4) and up to 80 deg off."""
    u = _on_axis(s, view_dirs(s, count, 80.0), 0.25)
    nrm = rim_normals(s, u, s.loguniform(1e-7, 1e-1, count))
    return u * _distance(s, count), nrm * s.loguniform(1e-3, 1e3, count)[:, None]


def ds_ring_boundary(s, count):
    """Reflection at asin(1/16) * (1 + eta) from -z, eta in [1e-7, 1e-2]: just outside the float64 ring.

    One in ten just inside (eta < 0). Vertices up to 89 deg off axis, where the
    float32 rounding of r is largest.
    """
    eta = s.loguniform(1e-7, 1e-2, count)
    eta = np.where(s.uniform(0.0, 1.0, count) < 0.1, -eta, eta)
    u = _on_axis(s, view_dirs(s, count, 89.0), 0.1)
    nrm = rim_normals(s, u, RING_THETA * (1.0 + eta))
    return u * _distance(s, count), nrm * s.loguniform(1e-3, 1e3, count)[:, None]


def ds_narrow_boundary(s, count):
    """Reflection at asin(2^-3.5), asin(1/8) or asin(2^-7) * (1 + eta) from -z, eta in +-[1e-7, 1e-2].

    Straddles the angles where the fast and approx modes switch from the
    float32 reflection to the float64 one, where the float32 reflection's
    error is largest. Vertices up to 89 deg off axis, |n| over six decades.
    """
    eta = s.loguniform(1e-7, 1e-2, count)
    eta = np.where(s.uniform(0.0, 1.0, count) < 0.5, -eta, eta)
    base = np.asarray(NARROW_THETAS)[s.integers(0, len(NARROW_THETAS) - 1, count).astype(np.int64)]
    u = _on_axis(s, view_dirs(s, count, 89.0), 0.1)
    nrm = rim_normals(s, u, base * (1.0 + eta))
    return u * _distance(s, count), nrm * s.loguniform(1e-3, 1e3, count)[:, None]


def _unitish(s, count):
    """Half random, half near-rim vertices, every component below 2 in magnitude."""
    p1, n1 = ds_random_unit(s, count)
    p2, n2 = ds_near_rim(s, count)
    pick = (s.uniform(0.0, 1.0, count) < 0.5)[:, None]
    p = np.where(pick, unit(p1), unit(p2)) * s.uniform(0.5, 1.99, count)[:, None]
    n = np.where(pick, unit(n1), unit(n2)) * s.uniform(0.5, 1.99, count)[:, None]
    return p, n


def ds_scaled_pow2(s, count):
    """Positions and normals independently scaled by 2^-140 .. 2^120 (subnormal down to overflow's edge)."""
    p, n = _unitish(s, count)
    return np.ldexp(p, s.integers(-140, 120, count)[:, None]), np.ldexp(n, s.integers(-140, 120, count)[:, None])


def ds_subnormal(s, count):
    """Components replaced by float32 subnormals (40% of them; 10% of vectors entirely subnormal)."""
    p, n = _unitish(s, count)

    def subnormals(shape):
        return s.sign(shape) * s.loguniform(F32_TINY, F32_NORMAL, shape)

    out = []
    for v in (p, n):
        v = np.where(s.uniform(0.0, 1.0, (count, 3)) < 0.4, subnormals((count, 3)), v)
        v = np.where((s.uniform(0.0, 1.0, count) < 0.1)[:, None], subnormals((count, 3)), v)
        out.append(v)
    return out[0], out[1]


def ds_wide_range(s, count):
    """Every component +-10^U(-30, 30): one vector spans up to 60 decades."""

    def wide():
        return s.sign((count, 3)) * 10.0 ** s.uniform(-30.0, 30.0, (count, 3))

    return wide(), wide()


def ds_off_axis(s, count):
    """Vertices 80..180 deg off axis (to the side of and behind the eye); half near-rim normals."""
    u = view_dirs(s, count, 180.0, 80.0)
    nrm = np.where(
        (s.uniform(0.0, 1.0, count) < 0.5)[:, None],
        unit(s.normal((count, 3))),
        rim_normals(s, u, s.loguniform(1e-7, 1e-1, count)),
    )
    return u * _distance(s, count), nrm * s.loguniform(1e-3, 1e3, count)[:, None]


# Off-axis vertices whose reflection is exactly (0, 0, -L): p = (a, 0, -b) with
# a^2 + b^2 = c^2 and n along u + (0, 0, 1), i.e. (a, 0, c - b).
PYTHAGOREAN_SINGULAR = ((3.0, 4.0, 1.0), (5.0, 12.0, 1.0), (8.0, 15.0, 2.0), (20.0, 21.0, 8.0))


def ds_rim_threshold(s, count):
    """Reflections 1e-21..1e-3 rad from (0, 0, -1), straddling the vector path's rho^2 >= 2^-80 limit.

    Half on the axis: p = (0, 0, -1), a silhouette normal tilted by
    c = 2^U(-70, -10) rad toward or away from the viewer (in float32 the
    reflection then has rho = |p| |n|^2 sin 2c exactly enough). Half off the
    axis: the exactly singular Pythagorean configurations with the normal's
    zero component set to a tiny delta (representable at any size), in the
    xz or yz plane, mirrored at random. Both scaled by powers of two so that
    rho^2 spans 2^-80 from both sides.
    """
    on_axis = (s.uniform(0.0, 1.0, count) < 0.5)[:, None]
    # on-axis silhouettes
    phi = s.uniform(0.0, 2 * math.pi, count)
    tilt = np.exp2(s.uniform(-70.0, -10.0, count)) * s.sign(count)
    n_axis = np.stack([np.cos(phi) * np.cos(tilt), np.sin(phi) * np.cos(tilt), np.sin(tilt)], axis=-1)
    p_axis = np.tile([0.0, 0.0, -1.0], (count, 1))
    # off-axis exact singularities, perturbed
    fam = np.array(PYTHAGOREAN_SINGULAR)[s.integers(0, len(PYTHAGOREAN_SINGULAR) - 1, count)]
    a, b, nz = fam[:, 0], fam[:, 1], fam[:, 2]
    mirror = s.sign(count)
    delta = np.exp2(s.uniform(-70.0, -10.0, count)) * s.sign(count) * np.hypot(a, nz)
    zeros = np.zeros(count)
    p_off = np.stack([mirror * a, zeros, -b], axis=-1)
    n_off = np.stack([-mirror * a, delta, -nz], axis=-1)
    swap = (s.uniform(0.0, 1.0, count) < 0.5)[:, None]
    p_off = np.where(swap, p_off[:, [1, 0, 2]], p_off)
    n_off = np.where(swap, n_off[:, [1, 0, 2]], n_off)
    p = np.where(on_axis, p_axis, p_off)
    n = np.where(on_axis, n_axis, n_off)
    return np.ldexp(p, s.integers(-12, 12, count)[:, None]), np.ldexp(n, s.integers(-12, 12, count)[:, None])


DATASETS: Dict[str, Callable] = {
    "random_unit": ds_random_unit,
    "random_scaled": ds_random_scaled,
    "silhouette": ds_silhouette,
    "near_rim": ds_near_rim,
    "ring_boundary": ds_ring_boundary,
    "narrow_boundary": ds_narrow_boundary,
    "rim_threshold": ds_rim_threshold,
    "scaled_pow2": ds_scaled_pow2,
    "subnormal": ds_subnormal,
    "wide_range": ds_wide_range,
    "off_axis": ds_off_axis,
}

DEFAULT_COUNT = 100_000


def to_f32(p: np.ndarray, n: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    with np.errstate(over="raise"):
        p32, n32 = p.astype(np.float32), n.astype(np.float32)
    assert np.isfinite(p32).all() and np.isfinite(n32).all(), "a data set produced a non-finite float32"
    return np.ascontiguousarray(p32), np.ascontiguousarray(n32)


@functools.lru_cache(maxsize=None)
def make(name: str, count: int = DEFAULT_COUNT, seed: int = 20240601) -> Tuple[np.ndarray, np.ndarray]:
    """The fixed-seed float32 data set (cached; treat the arrays as read-only)."""
    rng = np.random.default_rng([seed, list(DATASETS).index(name)])
    p, n = to_f32(*DATASETS[name](NumpySampler(rng), count))
    p.flags.writeable = False
    n.flags.writeable = False
    return p, n


@functools.lru_cache(maxsize=None)
def make_oracle(name: str, count: int = DEFAULT_COUNT) -> np.ndarray:
    out = oracle(*make(name, count))
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=None)
def make_theta(name: str, count: int = DEFAULT_COUNT) -> np.ndarray:
    out = rim_angle(*make(name, count))
    out.flags.writeable = False
    return out
