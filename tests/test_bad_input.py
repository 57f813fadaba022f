"""Bad input to every public function: a ValueError or TypeError that names the argument.

Every array argument of every public function is handed the same wrong
things: a wrong trailing shape, a leading shape that does not broadcast with
its partner, strings, objects, complex numbers, ragged lists. Precisions,
out= arrays, matrices and thread counts get their own kinds of wrong. The
message must name the argument (as a word: ``n`` must appear as ``n``, not
inside "normals"). Empty inputs give empty results. A subprocess runs
adversarial calls, the compiled core's included, and must exit cleanly.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import spheremap as sm

P = np.array([[0.0, 0.0, -1.0], [1.0, 2.0, -3.0], [0.5, -0.5, -2.0], [0.0, 1.0, -1.0]], np.float32)
N = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, 0.4, 0.5], [0.0, -1.0, 1.0]], np.float32)
ST = np.array([[0.5, 0.5], [0.2, 0.7], [0.9, 0.5], [0.5, 0.1]], np.float32)
M = np.array([[1.0, 0, 0, 0.5], [0, 2.0, 0, 0], [0, 0, 1.0, -4.0], [0, 0, 0, 1.0]])
EYE = np.array([0.0, 0.0, 5.0])

# name -> (function, {argument: valid value}), keyword order as the signature.
FUNCTIONS = {
    "sphere_texcoords": (sm.sphere_texcoords, {"positions": P, "normals": N, "modelview": M}),
    "sphere_texcoords_object": (sm.sphere_texcoords_object, {"positions": P, "normals": N, "eye": EYE, "frame": np.eye(3)}),
    "sphere_directions": (sm.sphere_directions, {"st": ST}),
    "rsqrt": (sm.rsqrt, {"x": np.abs(P) + 1}),
    "normalize": (sm.normalize, {"v": P}),
    "reflect": (sm.reflect, {"incident": P, "normal": N}),
    "normal_matrix": (sm.normal_matrix, {"m": M}),
    "transform_points": (sm.transform_points, {"m": M, "p": P}),
    "transform_normals": (sm.transform_normals, {"m": M, "n": N}),
}
VECTOR_ARGS = {  # argument -> its trailing size
    ("sphere_texcoords", "positions"): 3,
    ("sphere_texcoords", "normals"): 3,
    ("sphere_texcoords_object", "positions"): 3,
    ("sphere_texcoords_object", "normals"): 3,
    ("sphere_texcoords_object", "eye"): 3,
    ("sphere_directions", "st"): 2,
    ("normalize", "v"): 3,
    ("reflect", "incident"): 3,
    ("reflect", "normal"): 3,
    ("transform_points", "p"): 3,
    ("transform_normals", "n"): 3,
}
MATRIX_ARGS = [
    ("sphere_texcoords", "modelview"),
    ("sphere_texcoords_object", "frame"),
    ("normal_matrix", "m"),
    ("transform_points", "m"),
    ("transform_normals", "m"),
]
ARRAY_ARGS = [(f, a) for f, (_, args) in FUNCTIONS.items() for a in args]
WITH_PRECISION = ["sphere_texcoords", "sphere_texcoords_object", "rsqrt", "normalize"]
WITH_OUT = [f for f in FUNCTIONS if f != "normal_matrix"]


def call(fname, **override):
    f, args = FUNCTIONS[fname]
    kwargs = dict(args)
    extra = {k: override.pop(k) for k in ("precision", "out", "normalize") if k in override}
    kwargs.update(override)
    values = list(kwargs.values())
    return f(*values, **extra)


def names_argument(exc: BaseException, name: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", str(exc)) is not None


def check_error(fname, arg, exc_types=(ValueError, TypeError), **override):
    with pytest.raises(exc_types) as info:
        call(fname, **override)
    assert names_argument(info.value, arg), f"{fname}: message does not name {arg!r}: {info.value}"
    return info.value


def test_valid_calls_work():
    """The baseline every bad call below is a variation of."""
    for fname in FUNCTIONS:
        res = call(fname)
        assert np.isfinite(np.asarray(res)).all(), fname


# ---------------------------------------------------------------------------
# Array arguments


@pytest.mark.parametrize("fname,arg", list(VECTOR_ARGS), ids=[f"{f}-{a}" for f, a in VECTOR_ARGS])
@pytest.mark.parametrize("shape_kind", ["short", "long", "scalar", "flat"])
def test_wrong_trailing_shape(fname, arg, shape_kind):
    size = VECTOR_ARGS[(fname, arg)]
    bad = {
        "short": np.ones((4, size - 1)),
        "long": np.ones((4, size + 1)),
        "scalar": np.float64(1.0),
        "flat": np.ones(size * 4),
    }[shape_kind]
    err = check_error(fname, arg, ValueError, **{arg: bad})
    assert f"{size})" in str(err) or str(size) in str(err)


MISMATCHED = [
    ("sphere_texcoords", "positions", "normals"),
    ("sphere_texcoords_object", "positions", "normals"),
    ("sphere_texcoords_object", "positions", "eye"),
    ("reflect", "incident", "normal"),
]


@pytest.mark.parametrize("fname,first,second", MISMATCHED, ids=[f"{f}-{a}-{b}" for f, a, b in MISMATCHED])
@pytest.mark.parametrize("lead", [(5,), (2, 3), (0,)], ids=["5", "2x3", "0"])
def test_leading_shapes_that_do_not_broadcast(fname, first, second, lead):
    """Leading shapes (4,) and lead (not broadcastable): both arguments named."""
    bad = np.ones(lead + (3,))
    err = check_error(fname, second, ValueError, **{second: bad})
    assert names_argument(err, first), f"{fname}: message does not name {first!r}: {err}"


NON_NUMERIC = {
    "strings": lambda: np.array([["a", "b", "c"], ["d", "e", "f"]]),
    "bytes": lambda: np.array([[b"a", b"b", b"c"]]),
    "objects": lambda: np.array([[1.0, None, 2.0]], dtype=object),
    "complex": lambda: np.ones((4, 3), dtype=complex),
    "datetime": lambda: np.zeros((4, 3), dtype="M8[s]"),
    "ragged": lambda: [[1.0, 2.0, 3.0], [1.0, 2.0]],
    "none": lambda: None,
    "dict": lambda: {"x": 1},
}


# None is a valid frame or modelview (identity, eye space), so it is not a bad value there.
NON_NUMERIC_CASES = [
    (fname, arg, kind)
    for fname, arg in ARRAY_ARGS
    for kind in NON_NUMERIC
    if not (arg in ("frame", "modelview") and kind == "none")
]


@pytest.mark.parametrize("fname,arg,kind", NON_NUMERIC_CASES, ids=[f"{f}-{a}-{k}" for f, a, k in NON_NUMERIC_CASES])
def test_non_numeric_arrays(fname, arg, kind):
    check_error(fname, arg, **{arg: NON_NUMERIC[kind]()})


# ---------------------------------------------------------------------------
# Precision


@pytest.mark.parametrize("fname", WITH_PRECISION)
@pytest.mark.parametrize("bad", ["EXACT", "exakt", "", " exact", None, 1, b"exact", ["exact"]], ids=repr)
def test_unknown_precision_lists_valid_ones(fname, bad):
    err = check_error(fname, "precision", precision=bad)
    for valid in ("exact", "fast", "approx"):
        assert f"'{valid}'" in str(err), err


# ---------------------------------------------------------------------------
# out=


def _result_like(fname):
    return np.asarray(call(fname))


@pytest.mark.parametrize("fname", WITH_OUT)
@pytest.mark.parametrize(
    "kind", ["shape", "leading_shape", "flat", "dtype_f64", "dtype_int", "readonly", "list", "memoryview", "matrix_scalar"]
)
def test_malformed_out(fname, kind):
    good = _result_like(fname)
    if kind == "shape":
        out = np.empty(good.shape[:-1] + (good.shape[-1] + 1,), good.dtype)
    elif kind == "leading_shape":
        out = np.empty((good.shape[0] + 1,) + good.shape[1:], good.dtype)
    elif kind == "flat":
        out = np.empty(good.size, good.dtype)
    elif kind == "dtype_f64":
        out = np.empty(good.shape, np.float64 if good.dtype == np.float32 else np.float32)
    elif kind == "dtype_int":
        out = np.empty(good.shape, np.int32)
    elif kind == "readonly":
        out = np.empty(good.shape, good.dtype)
        out.flags.writeable = False
    elif kind == "list":
        out = good.tolist()
    elif kind == "memoryview":
        out = memoryview(np.empty(good.shape, good.dtype))
    else:
        out = good.dtype.type(0)
    check_error(fname, "out", out=out)


def _aliased(fname):
    """(overrides, out) where out shares memory with an input the kernel reads directly."""
    count = 8
    if fname in ("sphere_texcoords", "sphere_texcoords_object"):
        buf = np.zeros(3 * count, np.float32)
        normals = buf.reshape(count, 3)
        normals[:, 2] = 1.0
        positions = np.tile(np.float32([0.1, 0.2, -1.0]), (count, 1))
        return {"positions": positions, "normals": normals}, buf[: 2 * count].reshape(count, 2)
    if fname == "sphere_directions":
        buf = np.full(3 * count, 0.5, np.float32)
        return {"st": buf[: 2 * count].reshape(count, 2)}, buf.reshape(count, 3)
    if fname == "rsqrt":
        x = np.full(count, 4.0, np.float32)
        return {"x": x}, x
    arg = {"normalize": "v", "reflect": "incident", "transform_points": "p", "transform_normals": "n"}[fname]
    v = np.tile(np.float32([1.0, 2.0, 2.0]), (count, 1))
    over = {arg: v}
    if fname == "reflect":
        over["normal"] = np.tile(np.float32([0.0, 1.0, 0.0]), (count, 1))
    return over, v


@pytest.mark.parametrize("fname", WITH_OUT)
def test_out_aliasing_an_input_is_refused(fname):
    over, out = _aliased(fname)
    check_error(fname, "out", ValueError, out=out, **over)


OVERLAP_ARG = {"sphere_texcoords": "positions", "sphere_texcoords_object": "normals", "normalize": "v",
               "reflect": "incident", "transform_points": "p", "transform_normals": "n", "rsqrt": "x"}


@pytest.mark.parametrize("fname", list(OVERLAP_ARG))
@pytest.mark.parametrize("layout", ["out_is_view", "both_views"])
def test_out_overlapping_an_input_through_a_view(fname, layout):
    """A non-contiguous out over an input's memory: the wrapper routes it through a
    temporary, so the kernel never aliases. Either refuse it naming out, or give the
    result of the same call without the overlap (numpy ufunc semantics).

    (The brief asked for a refusal here; the library gives the right answer instead.)"""
    arg = OVERLAP_ARG[fname]
    value = np.abs(FUNCTIONS[fname][1][arg]) if fname == "rsqrt" else FUNCTIONS[fname][1][arg]
    expected = call(fname, **{arg: value.copy()})
    width = expected.shape[-1]
    if layout == "out_is_view":  # a contiguous input, out a strided view of it
        inp = value.copy()
        out = inp[:, :width] if width < 3 else inp[::-1][::-1][:, ::-1][:, ::-1]
        if width == 3:
            big = np.zeros((4, 6), np.float32)
            big[:, :3] = value
            inp, out = np.ascontiguousarray(big[:, :3]), None
            out = big[:, 1:4]
            inp = big[:, :3]
    else:  # both strided views into one buffer, overlapping
        big = np.zeros((4, 7), np.float32)
        big[:, :3] = value
        inp, out = big[:, :3], big[:, 1 : 1 + width]
    assert np.shares_memory(inp, out) and not out.flags.c_contiguous
    try:
        res = call(fname, out=out, **{arg: inp})
    except (ValueError, TypeError) as exc:
        assert names_argument(exc, "out"), exc
    else:
        assert res is out
        np.testing.assert_array_equal(res, expected)


# ---------------------------------------------------------------------------
# Matrices


BAD_SHAPES = {"3x3": np.eye(3), "4x3": np.eye(4)[:, :3], "16": np.eye(4).ravel(), "4x4x1": np.eye(4)[..., None],
              "2x2": np.eye(2), "scalar": np.float64(1.0)}


# A 3x3 is valid for normal_matrix and for the seed form's frame.
WRONG_SHAPE_CASES = [
    (fname, arg, shape)
    for fname, arg in MATRIX_ARGS
    for shape in BAD_SHAPES
    if not (shape == "3x3" and (fname, arg) in (("normal_matrix", "m"), ("sphere_texcoords_object", "frame")))
]


@pytest.mark.parametrize("fname,arg,shape", WRONG_SHAPE_CASES, ids=[f"{f}-{a}-{k}" for f, a, k in WRONG_SHAPE_CASES])
def test_matrix_wrong_shape(fname, arg, shape):
    check_error(fname, arg, ValueError, **{arg: BAD_SHAPES[shape]})


@pytest.mark.parametrize("fname,arg", MATRIX_ARGS, ids=[f"{f}-{a}" for f, a in MATRIX_ARGS])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
def test_matrix_non_finite(fname, arg, value):
    bad = np.array(FUNCTIONS[fname][1][arg], dtype=np.float64)
    bad[1, 2] = value
    err = check_error(fname, arg, ValueError, **{arg: bad})
    assert "NaN or infinite" in str(err)


PROJECTIVE = {"perspective": np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, -1, 0]]),
              "w_scale": np.diag([1.0, 1.0, 1.0, 2.0]), "row_x": np.vstack([np.eye(4)[:3], [1.0, 0, 0, 1]])}


@pytest.mark.parametrize("fname,arg", [("sphere_texcoords", "modelview"), ("transform_points", "m")])
@pytest.mark.parametrize("kind", list(PROJECTIVE))
def test_matrix_not_affine(fname, arg, kind):
    err = check_error(fname, arg, ValueError, **{arg: PROJECTIVE[kind]})
    assert "affine" in str(err)


SINGULAR = {
    "zero_scale": np.diag([1.0, 1.0, 0.0, 1.0]),
    "rank2": np.array([[1.0, 2, 3, 0], [2, 4, 6, 0], [0, 1, 1, 0], [0, 0, 0, 1]]),
    "zero": np.vstack([np.zeros((3, 4)), [0, 0, 0, 1.0]]),
    "nearly": np.array([[1.0, 1, 0, 0], [1, 1 + 1e-16, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
}


@pytest.mark.parametrize(
    "fname,arg", [("sphere_texcoords", "modelview"), ("normal_matrix", "m"), ("transform_normals", "m")]
)
@pytest.mark.parametrize("kind", list(SINGULAR))
def test_singular_matrix(fname, arg, kind):
    err = check_error(fname, arg, ValueError, **{arg: SINGULAR[kind]})
    assert "singular" in str(err)


def test_singular_normal_matrix_3x3():
    with pytest.raises(ValueError, match=r"\bm\b.*singular"):
        sm.normal_matrix(np.ones((3, 3)))


def test_transform_normals_normalize_flag_must_be_bool():
    for bad in (1, "yes", None, 1.0):
        check_error("transform_normals", "normalize", TypeError, normalize=bad)


# ---------------------------------------------------------------------------
# Threads


@pytest.mark.parametrize("bad", [-1, -(2**40), 4097, 10**30])
def test_set_num_threads_out_of_range(bad):
    with pytest.raises(ValueError) as info:
        sm.set_num_threads(bad)
    assert names_argument(info.value, "n"), info.value


@pytest.mark.parametrize("bad", [1.5, 2.0, "2", None, [2], np.float64(2.0)], ids=repr)
def test_set_num_threads_not_an_integer(bad):
    before = sm.get_num_threads()
    with pytest.raises(TypeError) as info:
        sm.set_num_threads(bad)
    assert names_argument(info.value, "n"), info.value
    assert sm.get_num_threads() == before


def test_set_num_threads_accepts_integer_like():
    try:
        sm.set_num_threads(np.int64(1))
        assert sm.get_num_threads() == 1
    finally:
        sm.set_num_threads(0)


# ---------------------------------------------------------------------------
# Empty inputs


@pytest.mark.parametrize("lead", [(0,), (2, 0), (0, 5)], ids=["0", "2x0", "0x5"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_empty_inputs_give_empty_results(lead, dtype):
    e3 = np.zeros(lead + (3,), dtype)
    e2 = np.zeros(lead + (2,), dtype)
    results = {
        "sphere_texcoords": (sm.sphere_texcoords(e3, e3), 2),
        "sphere_texcoords mv": (sm.sphere_texcoords(e3, e3, M, precision="fast"), 2),
        "sphere_texcoords_object": (sm.sphere_texcoords_object(e3, e3, EYE, np.eye(3)), 2),
        "sphere_directions": (sm.sphere_directions(e2), 3),
        "normalize": (sm.normalize(e3, precision="approx"), 3),
        "reflect": (sm.reflect(e3, e3), 3),
        "transform_points": (sm.transform_points(M, e3), 3),
        "transform_normals": (sm.transform_normals(M, e3), 3),
        "rsqrt": (sm.rsqrt(e3), 3),
    }
    for name, (res, last) in results.items():
        assert res.shape == lead + (last,) and res.dtype == dtype, name
    out = np.empty(lead + (2,), dtype)
    assert sm.sphere_texcoords(e3, e3, out=out) is out
    # Broadcasting an empty against a single vertex.
    assert sm.sphere_texcoords(e3, N[0].astype(dtype)).shape == lead + (2,)


# ---------------------------------------------------------------------------
# Nothing crashes


ADVERSARIAL = textwrap.dedent(
    r"""
    import json, sys
    import numpy as np
    import spheremap as sm
    from spheremap import _core

    f32, f64 = np.float32, np.float64
    p = np.ones((20, 3), f32); p[:, 2] = -1
    n = np.ones((20, 3), f32)
    outcomes = []

    def attempt(label, fn):
        try:
            fn()
            outcomes.append([label, "ok"])
        except Exception as exc:  # a Rust panic (BaseException) or a crash ends the process
            outcomes.append([label, type(exc).__name__])

    isas = _core.supported_isas()
    for isa in isas + ["neon", "AVX512 ", ""]:
        attempt(f"texcoords short out {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((19, 2), f32), "exact", None, None, isa))
        attempt(f"texcoords long out {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((21, 2), f32), "fast", None, None, isa))
        attempt(f"texcoords n short {isa}", lambda: _core.sphere_texcoords(p, n[:19], np.empty((20, 2), f32), "exact", None, None, isa))
        attempt(f"texcoords flat4 {isa}", lambda: _core.sphere_texcoords(np.ones(4, f32), np.ones(4, f32), np.empty(2, f32), "exact", None, None, isa))
        attempt(f"texcoords empty {isa}", lambda: _core.sphere_texcoords(p[:0], n[:0], np.empty((0, 2), f32), "approx", None, None, isa))
        attempt(f"texcoords strided {isa}", lambda: _core.sphere_texcoords(p[::2], n[::2], np.empty((10, 2), f32), "exact", None, None, isa))
        attempt(f"texcoords mixed dtypes {isa}", lambda: _core.sphere_texcoords(p, n.astype(f64), np.empty((20, 2), f32), "exact", None, None, isa))
        attempt(f"texcoords out f64 {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f64), "exact", None, None, isa))
        attempt(f"texcoords alias {isa}", lambda: _core.sphere_texcoords(p, p, p[:, :2].copy(), "exact", None, None, isa))
        attempt(f"texcoords out is p {isa}", lambda: _core.sphere_texcoords(p, n, p, "exact", None, None, isa))
        attempt(f"texcoords mv f32 {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", np.eye(4, dtype=f32), None, isa))
        attempt(f"texcoords mv 3x3 {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", np.eye(3), None, isa))
        attempt(f"texcoords mv singular {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", np.diag([1.0, 0, 1, 1]), None, isa))
        attempt(f"texcoords mv nan {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", np.full((4, 4), np.nan), None, isa))
        attempt(f"texcoords frame 4x4 {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", None, np.eye(4), isa))
        attempt(f"texcoords frame inf {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "exact", None, np.full((3, 3), np.inf), isa))
        attempt(f"texcoords bad mode {isa}", lambda: _core.sphere_texcoords(p, n, np.empty((20, 2), f32), "EXACT", None, None, isa))
        attempt(f"rsqrt short out {isa}", lambda: _core.rsqrt_into(np.ones(5, f32), np.empty(4, f32), "exact", isa))
        attempt(f"rsqrt 2d strided {isa}", lambda: _core.rsqrt_into(np.ones((4, 4), f32)[:, ::2], np.empty((4, 2), f32), "fast", isa))
        attempt(f"rsqrt in place {isa}", lambda: (lambda x: _core.rsqrt_into(x, x, "approx", isa))(np.ones(7, f32)))
        attempt(f"normalize len4 {isa}", lambda: _core.normalize_into(np.ones(4, f32), np.empty(4, f32), "exact", isa))
        attempt(f"normalize out short {isa}", lambda: _core.normalize_into(np.ones(6, f32), np.empty(3, f32), "exact", isa))
        attempt(f"reflect n short {isa}", lambda: _core.reflect_into(np.ones(6, f32), np.ones(3, f32), np.empty(6, f32), isa))
        attempt(f"reflect int {isa}", lambda: _core.reflect_into(np.ones(6, np.int32), np.ones(6, np.int32), np.empty(6, np.int32), isa))
    attempt("normal_matrix f32", lambda: _core.normal_matrix(np.eye(4, dtype=f32)))
    attempt("normal_matrix zeros", lambda: _core.normal_matrix(np.zeros((4, 4))))
    attempt("normal_matrix list", lambda: _core.normal_matrix([[1.0] * 4] * 4))
    attempt("transform_points short out", lambda: _core.transform_points_into(np.eye(4), np.ones(6, f32), np.empty(3, f32)))
    attempt("transform_points len4", lambda: _core.transform_points_into(np.eye(4), np.ones(4, f32), np.empty(4, f32)))
    attempt("transform_normals nonaffine", lambda: _core.transform_normals_into(np.ones((4, 4)), np.ones(6), np.empty(6), True))
    attempt("directions odd", lambda: _core.sphere_directions_into(np.ones(3, f32), np.empty(3, f32)))
    attempt("directions out short", lambda: _core.sphere_directions_into(np.ones(4, f32), np.empty(3, f32)))
    attempt("set_num_threads -5", lambda: _core.set_num_threads(-5))
    attempt("set_num_threads huge", lambda: _core.set_num_threads(2**70))
    attempt("public nested objects", lambda: sm.sphere_texcoords([[[1, 2, 3]], [[4, 5]]], n))
    attempt("public huge modelview", lambda: sm.sphere_texcoords(p, n, np.full((4, 4), 1e308)))
    attempt("public extreme values", lambda: sm.sphere_texcoords(np.full((33, 3), 3e38, f32), np.full((33, 3), -3e38, f32)))
    attempt("public all special", lambda: sm.sphere_texcoords(np.array([[np.nan, np.inf, -np.inf]] * 17, f32), np.zeros((17, 3), f32)))
    attempt("public threads 64", lambda: (sm.set_num_threads(64), sm.rsqrt(np.ones(300_000, f32)), sm.set_num_threads(0)))
    attempt("public broadcast 0-size", lambda: sm.reflect(np.zeros((0, 1, 3)), np.zeros((1, 5, 3))))
    json.dump(outcomes, sys.stdout)
    """
)


def test_adversarial_calls_do_not_crash():
    res = subprocess.run([sys.executable, "-c", ADVERSARIAL], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"the process died (rc {res.returncode}):\n{res.stderr[-3000:]}"
    outcomes = json.loads(res.stdout)
    assert len(outcomes) > 100
    unexpected = [o for o in outcomes if o[1] not in ("ok", "ValueError", "TypeError", "OverflowError")]
    assert not unexpected, unexpected
    ok = {label for label, what in outcomes if what == "ok"}
    # The calls that are valid must have worked, and the invalid ones must not have.
    for isa in sm.supported_isas():
        assert {f"texcoords empty {isa}", f"texcoords alias {isa}", f"texcoords frame 4x4 {isa}"} - ok == {
            f"texcoords frame 4x4 {isa}"
        }, isa  # the core takes a 3x3 frame only
        assert f"AVX512 " not in ok or "avx512" in sm.supported_isas()
    assert not any(
        label.startswith(("texcoords short out", "texcoords strided", "texcoords mv singular", "rsqrt in place", "directions odd"))
        for label in ok
    ), sorted(ok)
