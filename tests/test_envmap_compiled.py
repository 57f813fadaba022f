"""The compiled resampler (rust/src/envmap/) against the numpy one (spheremap.reference), and its bad input."""

import numpy as np
import pytest

import spheremap
from spheremap import Environment, _core, reference
from spheremap.scene import look_at


def disk(size):
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    return np.hypot(c[None, :], c[:, None]) <= 1.0


def psnr(a, b, mask):
    err = float(np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2))
    return np.inf if err == 0 else 10 * np.log10(1.0 / err)


def detailed(d):
    """A smooth sky and a checker of sharp edges: both smoothing and aliasing show."""
    lon = np.arctan2(d[..., 0], -d[..., 2])
    lat = np.arcsin(np.clip(d[..., 1], -1, 1))
    checker = (np.floor(lon * 5 / np.pi) + np.floor(lat * 7 / np.pi)) % 2
    sky = 0.5 + 0.45 * d
    return np.where(d[..., 1:2] > 0, sky, 0.15 + 0.7 * checker[..., None] * [1.0, 0.9, 0.6])


def sources():
    pano = detailed(spheremap.equirect_directions(160, 80)).astype(np.float32)
    faces = detailed(spheremap.cube_directions(24)).astype(np.float32)
    sphere = reference.environment_sphere_map(Environment.from_function(detailed), 96)
    turn = look_at([0, 0, 0], [1.0, 0.3, -0.4])
    rgba = np.concatenate([pano, np.full(pano.shape[:2] + (1,), 0.5, np.float32)], axis=2)
    return {
        "equirect": Environment.from_equirect(pano),
        "equirect uint8 rgba": Environment.from_equirect((rgba * 255).astype(np.uint8)),
        "odd equirect": Environment.from_equirect(pano[:77, :151]),
        "cube": Environment.from_cube(faces),
        "sphere map": Environment.from_sphere_map(sphere),
        "turned sphere map": Environment.from_sphere_map(sphere, eye_from_world=turn),
    }


SOURCES = sources()


@pytest.mark.parametrize("name", list(SOURCES))
@pytest.mark.parametrize("size, samples", [(16, 1), (33, 2), (64, 4), (40, 7)])
@pytest.mark.parametrize("turned", [False, True])
def test_compiled_agrees_with_numpy(name, size, samples, turned):
    env = SOURCES[name]
    view = look_at([0, 0, 0], [0.3, -0.5, -1.0], [0.2, 1.0, 0.0]) if turned else None
    got = env.sphere_map(size, samples=samples, eye_from_world=view)
    want = reference.environment_sphere_map(env, size, samples=samples, eye_from_world=view)
    assert got.shape == want.shape and got.dtype == np.float32
    # The bound of issue 11 is 55 dB; the two compute the same filter and differ by rounding
    # (summation order, float32 against float64 intermediates).
    assert psnr(got, want, disk(size)) >= 80
    assert np.abs(got - want).max() < 2e-3
    assert np.array_equal(np.isfinite(got), np.isfinite(want))


def test_function_sources_stay_on_the_numpy_path():
    env = Environment.from_function(lambda d: 0.5 + 0.5 * d)
    assert np.array_equal(env.sphere_map(24), reference.environment_sphere_map(env, 24))


def test_progress_reaches_one():
    seen = []
    SOURCES["cube"].sphere_map(32, progress=seen.append)
    assert seen and seen[-1] == 1.0 and all(0 <= a <= b <= 1 for a, b in zip(seen, seen[1:]))


def level(h=4, w=8, c=3):
    return np.zeros((h, w, c), np.float32)


@pytest.mark.parametrize("args, words", [
    (("dome", [[(level(), None)]], 8, 2), "kind"),
    (("cube", [[(level(), None)]], 8, 2), "six"),
    (("equirect", [], 8, 2), "kind"),
    (("equirect", [[]], 8, 2), "at least one level"),
    (("equirect", [[(level(c=5), None)]], 8, 2), "channels"),
    (("equirect", [[(np.zeros((4, 8), np.float32), None)]], 8, 2), "(h, w, c)"),
    (("sphere", [[(level(), np.zeros((3, 3), np.float32))]], 8, 2), "coverage"),
    (("equirect", [[(level(), None)]], 1, 2), "size"),
    (("equirect", [[(level(), None)]], 8, 0), "samples"),
    (("cube", [[(level(4, 4), None)]] * 5 + [[(level(5, 5), None)]], 8, 2), "one size"),
])
def test_bad_arguments_to_the_binding_raise_value_error(args, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        _core.envmap_sphere_map(*args)
