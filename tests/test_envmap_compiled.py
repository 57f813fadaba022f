"""The compiled resampler (rust/src/envmap/) against the numpy one (spheremap.reference), and its bad input.

Every target (sphere map, panorama, cube map) from every source kind, with the
hard places checked apart from the average: the disk's rim and the map's
poles, a panorama's seam columns and pole rows, a cube map's face edges.
"""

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


def rim(size):
    """The outermost ring of texels inside the disk."""
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    r = np.hypot(c[None, :], c[:, None])
    return (r <= 1.0) & (r > 1.0 - 2.0 / size)


def test_the_hard_places_of_a_sphere_map_agree():
    # The rim (a texel there averages a sliver reaching far behind the object),
    # the seam of the panorama behind the viewer, and the map's poles (up, down).
    env = SOURCES["equirect"]
    for size in (64, 101):
        got = env.sphere_map(size, samples=4)
        want = reference.environment_sphere_map(env, size, samples=4)
        assert np.abs(got[rim(size)] - want[rim(size)]).max() < 2e-3
        mid = size // 2
        for rows, cols in ((slice(0, 3), slice(mid - 1, mid + 2)), (slice(-3, None), slice(mid - 1, mid + 2)),
                           (slice(mid - 1, mid + 2), slice(None))):
            assert np.abs(got[rows, cols] - want[rows, cols]).max() < 2e-3


IMAGE_SOURCES = [name for name in SOURCES]


@pytest.mark.parametrize("name", IMAGE_SOURCES)
@pytest.mark.parametrize("size, samples", [((32, 16), 1), ((96, 48), 3), ((61, 40), 2)])
def test_compiled_panorama_agrees_with_numpy(name, size, samples):
    env = SOURCES[name]
    got = env.equirect(size, samples=samples)
    want = reference.environment_equirect(env, size, samples=samples)
    assert got.shape == want.shape == (size[1], size[0], env.channels) and got.dtype == np.float32
    everywhere = np.ones(got.shape[:2], bool)
    assert psnr(got, want, everywhere) >= 80
    assert np.abs(got - want).max() < 2e-3
    # The poles (first and last rows) and the seam (first and last columns) on their own.
    for edge in (got[[0, -1]] - want[[0, -1]], got[:, [0, -1]] - want[:, [0, -1]]):
        assert np.abs(edge).max() < 2e-3


@pytest.mark.parametrize("name", IMAGE_SOURCES)
@pytest.mark.parametrize("size, samples", [(8, 1), (17, 3), (24, 2)])
def test_compiled_cube_agrees_with_numpy(name, size, samples):
    env = SOURCES[name]
    got = env.cube(size, samples=samples)
    want = reference.environment_cube(env, size, samples=samples)
    assert got.shape == want.shape == (6, size, size, env.channels) and got.dtype == np.float32
    assert psnr(got, want, np.ones(got.shape[:3], bool)) >= 80
    assert np.abs(got - want).max() < 2e-3
    # The face edges, where a texel's samples fall on two or three faces of a cube source.
    edges = np.zeros((size, size), bool)
    edges[[0, -1], :] = edges[:, [0, -1]] = True
    assert np.abs(got[:, edges] - want[:, edges]).max() < 2e-3


def smooth(d):
    return 0.5 + 0.4 * d * np.array([1.0, 0.8, -0.6]) + 0.1 * d[..., :1] * d[..., 1:2]


# A function source is evaluated at every sample, at numpy's own sample
# points (formed in float64, in numpy's order): the maps are numpy's to the
# last bit, also where a function's edges pass exactly through sample points
# of an unrotated map (the sky's horizon at y = 0, the checker's tile edges
# on the disk's diagonals), which float32 directions had put on the other
# side of the edge (51-55 dB, not these bounds). The float32 averaging is the
# only difference left, so the tests ask for 1e-6.
TURNED = look_at([0, 0, 0], [0.6, 0.3, -0.7])


@pytest.mark.parametrize("target", ["sphere", "sphere-turned", "equirect", "cube"])
@pytest.mark.parametrize("fn", [smooth, detailed, spheremap.default_sky], ids=["smooth", "checker", "sky"])
def test_function_sources_agree_with_numpy(target, fn):
    env = Environment.from_function(fn)
    if target.startswith("sphere"):
        view = TURNED if target == "sphere-turned" else None
        got = env.sphere_map(64, eye_from_world=view)
        want = reference.environment_sphere_map(env, 64, eye_from_world=view)
    elif target == "equirect":
        got, want = env.equirect(128), reference.environment_equirect(env, 128)
    else:
        got, want = env.cube(24), reference.environment_cube(env, 24)
    assert got.shape == want.shape and got.dtype == np.float32
    # 1e-6 of the value where it is above 1 (the built-in sky's HDR sun).
    assert (np.abs(got - want) <= 1e-6 * np.maximum(1.0, np.abs(want))).all()


def test_the_sky_map_at_the_command_lines_size_agrees_with_numpy():
    # 512 at 3 samples per side, the size `spheremap render` makes: 2.7
    # million samples, the horizon and the tiles' edges among them.
    env = Environment.from_function(spheremap.default_sky)
    got = env.sphere_map(512, samples=3)
    want = reference.environment_sphere_map(env, 512, samples=3)
    assert (np.abs(got - want) <= 1e-6 * np.maximum(1.0, np.abs(want))).all()


def test_the_built_in_skys_maps_bake_it_once(monkeypatch):
    from collections import OrderedDict

    from spheremap import sky

    calls = []

    def counted(d):
        calls.append(len(d))
        return spheremap.default_sky(d)

    monkeypatch.setattr(sky, "_SKY", [Environment.from_function(counted)])
    monkeypatch.setattr(sky, "_BAKED", [])
    monkeypatch.setattr(sky, "_MAPS", OrderedDict())
    first, second = look_at([0, 0, 0], [0.5, 0.2, -1.0]), look_at([0, 0, 0], [-0.7, 0.3, 0.4])
    sky.default_environment(64, eye_from_world=first)
    made = len(calls)
    got = sky.default_environment(64, eye_from_world=second)
    assert len(calls) == made  # a second view resamples the baked panorama
    baked = sky._BAKED[0][1].sphere_map(64, eye_from_world=second, samples=3)
    np.testing.assert_array_equal(got, np.clip(baked, 0.0, 1.0))  # clipped as an 8-bit texture holds it
    # The bake is a filter of its own: against the sky at every sample it
    # agrees to 31.2 dB here, 39.2 dB at 512 (the sun's edge, the far tiles).
    exact = Environment.from_function(spheremap.default_sky).sphere_map(64, eye_from_world=second, samples=3)
    assert psnr(got, np.clip(exact, 0.0, 1.0), disk(64)) >= 27


def test_a_function_is_called_with_the_directions_inside_the_disk_only():
    seen = []

    def recording(d):
        seen.append(d.copy())
        return smooth(d)

    Environment.from_function(recording).sphere_map(40, samples=2)
    d = np.concatenate(seen[1:])  # the first call is from_function's probe
    assert d.dtype == np.float64 and np.isfinite(d).all()
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)


def test_a_function_that_fails_mid_conversion_raises_its_error():
    calls = []

    def flaky(d):
        calls.append(1)
        if len(calls) > 3:
            raise ZeroDivisionError("boom")
        return smooth(d)

    env = Environment.from_function(flaky)
    with pytest.raises(ValueError, match="fn failed on an array of directions: ZeroDivisionError: boom"):
        env.sphere_map(300, samples=2)
    assert len(calls) < 300  # after the error the rows skip the call


@pytest.mark.parametrize("bad, words", [
    (lambda d: np.zeros((d.shape[0], 3), np.float32) + np.nan, "NaN or infinite"),
    (lambda d: np.zeros((d.shape[0], 2)), "must map"),
])
def test_a_function_that_turns_bad_mid_conversion_is_named(bad, words):
    calls = []

    def turning(d):
        calls.append(1)
        return smooth(d) if len(calls) == 1 else bad(d)

    env = Environment.from_function(turning)
    with pytest.raises(ValueError, match=words):
        env.sphere_map(64)


def test_progress_reaches_one():
    seen = []
    SOURCES["cube"].sphere_map(32, progress=seen.append)
    assert seen and seen[-1] == 1.0 and all(0 <= a <= b <= 1 for a, b in zip(seen, seen[1:]))


def image(h=4, w=8, c=3):
    return np.zeros((h, w, c), np.float32)


@pytest.mark.parametrize("args, words", [
    (("dome", [(image(), None)], "sphere", 8, 8, 2), "kind"),
    (("cube", [(image(), None)], "sphere", 8, 8, 2), "six"),
    (("equirect", [], "sphere", 8, 8, 2), "kind"),
    (("equirect", [(image(c=5), None)], "sphere", 8, 8, 2), "channels"),
    (("equirect", [(np.zeros((4, 8), np.float32), None)], "sphere", 8, 8, 2), "(h, w, c)"),
    (("equirect", [(np.zeros((0, 8, 3), np.float32), None)], "sphere", 8, 8, 2), "not empty"),
    (("sphere", [(image(), np.zeros((3, 3), np.float32))], "sphere", 8, 8, 2), "coverage"),
    (("equirect", [(image(), None)], "sphere", 1, 1, 2), "size"),
    (("equirect", [(image(), None)], "sphere", 8, 8, 0), "samples"),
    (("equirect", [(image(), None)], "sphere", 8, 9, 2), "square"),
    (("equirect", [(image(), None)], "dome", 8, 8, 2), "target"),
    (("equirect", [(image(), None)], "equirect", 1, 1, 2), "wide"),
    (("equirect", [(image(), None)], "cube", 0, 0, 2), "size"),
    (("cube", [(image(4, 4), None)] * 5 + [(image(5, 5), None)], "sphere", 8, 8, 2), "one size"),
])
def test_bad_arguments_to_the_binding_raise_value_error(args, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        _core.envmap_resample(*args)


_ISA_SCRIPT = """
import sys
import numpy as np
import spheremap
from spheremap import Environment, reference
sys.path.insert(0, {tests!r})
from test_envmap_compiled import SOURCES, disk, orbit_views, psnr
worst = np.inf
for name in ("equirect", "cube", "turned sphere map"):
    env = SOURCES[name]
    got, want = env.sphere_map(33, samples=3), reference.environment_sphere_map(env, 33, samples=3)
    worst = min(worst, psnr(got, want, disk(33)))
    got, want = env.equirect((40, 20), samples=2), reference.environment_equirect(env, (40, 20), samples=2)
    worst = min(worst, psnr(got, want, np.ones(got.shape[:2], bool)))
# An orbit: its later maps read the first ones' kept samples, u moved by the turn.
env = SOURCES["equirect"]
views = orbit_views(1.0, 3)
in_a_row = [env.sphere_map(33, samples=3, eye_from_world=view) for view in views * 2]
for k, view in enumerate(views * 2):
    want = reference.environment_sphere_map(env, 33, samples=3, eye_from_world=view)
    worst = min(worst, psnr(in_a_row[k], want, disk(33)))
    env.sphere_map(20, samples=3)  # between them: each next map made afresh
    assert np.array_equal(env.sphere_map(33, samples=3, eye_from_world=view), in_a_row[k]), k
print(spheremap.isa(), worst)
"""


@pytest.mark.parametrize("isa", ["scalar", "sse2", "avx2", "neon"])
def test_every_instruction_set_agrees_with_numpy(isa):
    # The vector pass on each backend, and the scalar read where the AVX2 gathers are not used.
    import os
    import subprocess
    import sys
    from pathlib import Path

    if isa not in spheremap.supported_isas():
        pytest.skip(f"this CPU has no {isa}")
    env = dict(os.environ, SPHEREMAP_ISA=isa)
    script = _ISA_SCRIPT.format(tests=str(Path(__file__).parent))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    name, worst = done.stdout.split()
    assert name == isa and float(worst) >= 80


def test_compiled_conversion_reports_progress_while_it_runs():
    rng = np.random.default_rng(5)
    env = spheremap.Environment.from_equirect(rng.random((128, 256, 3), dtype=np.float32))
    seen = []
    env.sphere_map(1024, progress=seen.append)
    assert seen[-1] == 1.0
    assert all(a <= b for a, b in zip(seen, seen[1:]))
    # Shares short of the end came while the work ran (polled every 20 ms;
    # a 1024 map takes several hundred milliseconds even on a fast machine).
    assert any(0.0 < s < 1.0 for s in seen), seen


def test_an_exception_from_progress_stops_the_compiled_conversion():
    env = spheremap.Environment.from_equirect(np.ones((128, 256, 3), dtype=np.float32))
    calls = []

    def stop(share):
        calls.append(share)
        if share < 1.0:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        env.sphere_map(2048, progress=stop)
    assert len(calls) == 1


def test_kept_levels_give_the_same_map_as_levels_made_in_the_call():
    # Environments keep the levels below their image (made once, for maps made
    # every frame); a map from them is the map the binding makes on its own.
    pano = detailed(spheremap.equirect_directions(150, 75)).astype(np.float32)
    view = look_at([0, 0, 0], [0.3, -0.5, -1.0])
    alone = _core.envmap_resample("equirect", [(pano, None)], "sphere", 48, 48, 3, view[:3, :3])
    levels = _core.envmap_mip_levels((pano, None), True)
    assert [lv.shape[:2] for lv, _ in levels][:3] == [(38, 75), (19, 38), (10, 19)]
    kept = _core.envmap_resample("equirect", [(pano, None)], "sphere", 48, 48, 3, view[:3, :3], levels=[levels])
    np.testing.assert_array_equal(kept, alone)
    env = Environment.from_equirect(pano)
    np.testing.assert_array_equal(env.sphere_map(48, samples=3, eye_from_world=view), alone)
    # With coverage (a sphere-map source): the weights' levels are kept too.
    sphere = env.sphere_map(40, samples=2)
    coverage = disk(40).astype(np.float32)
    chain = _core.envmap_mip_levels((sphere, coverage), False)
    assert all(w is not None and w.shape == v.shape[:2] for v, w in chain)
    args = ("sphere", [(sphere, coverage)], "equirect", 64, 32, 2)
    np.testing.assert_array_equal(_core.envmap_resample(*args, levels=[chain]), _core.envmap_resample(*args))


@pytest.mark.parametrize(
    "levels, words",
    [
        ([], "one list per image"),
        ([[]], "whole mip chain"),
        ("wrong shape", "mip chain of their image"),
        ("no coverage", "mip chain of their image"),
        ("missing last", "whole mip chain"),
    ],
)
def test_levels_that_are_not_the_images_chain_are_refused(levels, words):
    pano = detailed(spheremap.equirect_directions(64, 32)).astype(np.float32)
    sphere = detailed(spheremap.equirect_directions(32, 32)).astype(np.float32)
    coverage = disk(32).astype(np.float32)
    chain = _core.envmap_mip_levels((sphere, coverage), False)
    kind, image = "sphere", (sphere, coverage)
    if levels == "wrong shape":
        levels = [[(np.zeros((9, 9, 3), np.float32), np.ones((9, 9), np.float32)) for _ in chain]]
    elif levels == "no coverage":
        levels = [[(v, None) for v, _ in chain]]
    elif levels == "missing last":
        levels = [chain[:-1]]
    elif levels == [[]]:
        kind, image = "equirect", (pano, None)
    with pytest.raises(ValueError, match=words):
        _core.envmap_resample(kind, [image], "sphere", 16, 16, 1, levels=levels)


def test_an_environment_keeps_its_own_copy_of_the_image():
    # The levels are made once and kept, so the image they come from must not
    # change under them: a change to the caller's array afterwards is not seen.
    pano = detailed(spheremap.equirect_directions(96, 48)).astype(np.float32)
    env = Environment.from_equirect(pano)
    before = env.sphere_map(32, samples=2)
    pano[:] = 0.0
    np.testing.assert_array_equal(env.sphere_map(32, samples=2), before)
    np.testing.assert_array_equal(env.sphere_map(32, samples=2, eye_from_world=np.eye(3)), before)


def test_maps_of_sizes_met_before_agree_with_maps_made_fresh():
    # A map's sample counts are kept for the last two sizes; coming back to a
    # size after others must give the map a first call gives.
    env = SOURCES["equirect"]
    first = {size: env.sphere_map(size, samples=2) for size in (24, 31, 24, 40, 31, 24)}
    for size in (24, 31, 40):
        np.testing.assert_array_equal(env.sphere_map(size, samples=2), first[size])
    np.testing.assert_array_equal(env.sphere_map(24, samples=3), reference_free_sphere_map(env, 24, 3))


def orbit_views(height, count, up=(0.0, 1.0, 0.0)):
    """eye_from_world of cameras circling the origin about world y at one height."""
    angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False) + 0.1
    return [look_at([3 * np.sin(a), height, 3 * np.cos(a)], [0.0, 0.0, 0.0], up) for a in angles]


@pytest.mark.parametrize("height, up", [(1.0, (0, 1, 0)), (-2.0, (0, 1, 0)), (40.0, (0, 0, -1)), (0.0, (0.3, 1, 0))])
def test_an_orbits_maps_are_the_maps_of_its_views_made_alone(height, up):
    # Views that differ by a turn about the panorama's pole share their sample
    # coordinates (envmap/turns.rs): an orbit's later maps reuse the earlier
    # ones'. Made in a row (reusing) or each between maps of other views (every
    # one made afresh), each view's map must be the same to the bit.
    env = SOURCES["equirect"]
    views = orbit_views(height, 6, up)
    other = look_at([0, 0, 0], [0.3, -0.5, -1.0], [0.2, 1.0, 0.0])
    alone = []
    for view in views:
        env.sphere_map(40, samples=3, eye_from_world=other)
        alone.append(env.sphere_map(40, samples=3, eye_from_world=view))
    in_a_row = [env.sphere_map(40, samples=3, eye_from_world=view) for view in views + views]
    for k, got in enumerate(in_a_row):
        np.testing.assert_array_equal(got, alone[k % len(views)])


@pytest.mark.parametrize("height", [1.0, 40.0, -0.3])
def test_an_orbits_maps_agree_with_numpy(height):
    # The turn about the pole moves every sample's u; numpy forms each view's
    # directions directly, and the two agree as any compiled map does.
    env = SOURCES["equirect"]
    for view in orbit_views(height, 4) * 2:
        got = env.sphere_map(33, samples=2, eye_from_world=view)
        want = reference.environment_sphere_map(env, 33, samples=2, eye_from_world=view)
        assert psnr(got, want, disk(33)) >= 80
        assert np.abs(got - want).max() < 2e-3


def reference_free_sphere_map(env, size, samples):
    """The map of a new environment of the same image (nothing kept from `env`)."""
    return Environment.from_equirect(env._source.pyramid.image).sphere_map(size, samples=samples)


@pytest.mark.parametrize("name", IMAGE_SOURCES)
@pytest.mark.parametrize("spacing", [0.0, 0.004, 0.03, 0.2, 3.0])
def test_compiled_reads_of_directions_are_numpys(name, spacing):
    # Environment.view and .sample read through _core.envmap_read: the same
    # reads as the numpy sources', to the last bit, at every mip level, the
    # poles, the seam and the cube's edges included.
    source = SOURCES[name]._source
    rng = np.random.default_rng(5)
    d = rng.normal(size=(4000, 3))
    d = np.concatenate([d, [[0, 1, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1], [-1, 0, 1e-9], [1, -1, 0]]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = source.read_many(d, spacing)
    assert got.dtype == np.float32 and got.shape == (d.shape[0], source.channels)
    np.testing.assert_array_equal(got, reference.environment_read(SOURCES[name], d, spacing))


def test_compiled_reads_refuse_bad_directions_and_spacing():
    source = SOURCES[IMAGE_SOURCES[0]]._source
    kind, pyramids, rotation = source.compiled()
    images = [(p.image, p.coverage) for p in pyramids]
    levels = [p.compiled_levels() for p in pyramids]
    with pytest.raises(ValueError, match=r"directions must have shape \(n, 3\)"):
        _core.envmap_read(kind, images, levels, np.zeros((4, 2)), 0.0)
    with pytest.raises(ValueError, match="spacing must be finite"):
        _core.envmap_read(kind, images, levels, np.zeros((4, 3)), float("nan"))
    with pytest.raises(ValueError, match="levels must"):
        _core.envmap_read(kind, images, [levels[0][:-1]] * len(levels), np.zeros((4, 3)), 0.0)
