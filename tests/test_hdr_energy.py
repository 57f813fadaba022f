"""HDR environments keep their energy through the conversions: radiance integrated over solid angle."""

import math

import numpy as np
import pytest

import spheremap
from spheremap import Environment, equirect_directions


def _pixel_solid_angles(height, width):
    """Exact solid angle of each panorama row's pixels: dlon (sin(top) - sin(bottom))."""
    lat = np.pi / 2 - np.arange(height + 1) * (np.pi / height)
    return (2 * np.pi / width) * (np.sin(lat[:-1]) - np.sin(lat[1:]))


def panorama_energy(pano):
    h, w = pano.shape[:2]
    return np.einsum("hwc,h->c", pano.astype(np.float64), _pixel_solid_angles(h, w))


def sphere_map_energy(m):
    """Each texel whose centre is inside the disk covers 16 / size^2 sr (the map is equal-area)."""
    size = m.shape[0]
    x = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    inside = (x[None, :] ** 2 + x[:, None] ** 2) <= 1.0
    return m[inside].astype(np.float64).sum(axis=0) * (16.0 / size**2)


def sky_panorama(height):
    """A smooth sky over a darker ground, linear radiance."""
    d = equirect_directions(2 * height, height)
    return ((0.4 + 0.3 * np.maximum(d[..., 1:2], 0)) * np.array([0.6, 0.8, 1.0])).astype(np.float32)


def sun_panorama(direction, height, *, radiance=1e4, sigma_deg=0.225, hard=False):
    """A sun of peak ``radiance``: a Gaussian of FWHM 0.53 degrees (sigma 0.225), or a hard disk of 0.53 degrees."""
    d = equirect_directions(2 * height, height)
    s = np.asarray(direction, float) / np.linalg.norm(direction)
    chord_sq = np.maximum(2 - 2 * (d @ s), 0)
    if hard:
        profile = (chord_sq <= (2 * math.sin(math.radians(0.53 / 4))) ** 2).astype(float)
    else:
        sigma = 2 * math.sin(math.radians(sigma_deg) / 2)
        profile = np.exp(-chord_sq / (2 * sigma * sigma))
    return (radiance * profile[..., None] * np.array([1.0, 0.96, 0.86])).astype(np.float32)


SUNS = {
    "default": spheremap.SUN_DIRECTION,
    "map centre (+z)": (0.02, 0.01, 1.0),
    "horizon": (1.0, 0.0, 0.3),
    "near the rim (-z)": (0.15, 0.1, -1.0),
}


@pytest.mark.parametrize("size", [256, 512])
def test_a_sphere_map_keeps_a_skys_energy(size):
    pano = sky_panorama(512)
    got = sphere_map_energy(Environment.from_equirect(pano).sphere_map(size, samples=3))
    np.testing.assert_allclose(got, panorama_energy(pano), rtol=5e-4)  # measured 5e-5 and 2e-5


@pytest.mark.parametrize("where", SUNS)
@pytest.mark.parametrize("size", [512, 1024])
def test_a_sphere_map_keeps_a_resolved_suns_energy(where, size):
    # A sun of 0.53 degrees (the real sun's size) at 10^4 times the sky, in a
    # 2048x1024 panorama that resolves it (0.18 degree pixels), into maps whose
    # texels resolve it too (a 512 map's central texel is 0.45 degrees): the
    # sun's energy within 0.5%, 1% near the rim (the map's slivers there;
    # measured at most 0.26% and 0.59%). The sky's is kept far better (above).
    sun = sun_panorama(SUNS[where], 1024)
    assert panorama_energy(sun).min() > 0.5  # about 1.5 sr-radiance: 2 pi sigma^2 10^4
    got_sun = sphere_map_energy(Environment.from_equirect(sun).sphere_map(size, samples=3))
    np.testing.assert_allclose(got_sun, panorama_energy(sun), rtol=1e-2 if "rim" in where else 5e-3)


@pytest.mark.xfail(strict=True, reason="a sun smaller than the map's texels is point-sampled by the resampler's "
                   "trilinear reads, not integrated: its energy is off by up to 25% (a conservative, area-weighted "
                   "resampler would keep it)")
def test_a_sub_texel_suns_energy_is_not_yet_kept():
    sun = sun_panorama(SUNS["default"], 1024, hard=True)
    got = sphere_map_energy(Environment.from_equirect(sun).sphere_map(64, samples=3))
    np.testing.assert_allclose(got, panorama_energy(sun), rtol=1e-2)


def test_a_panorama_of_a_sphere_map_keeps_its_energy():
    m = Environment.from_equirect(sky_panorama(1024) + sun_panorama(SUNS["default"], 1024)).sphere_map(512, samples=3)
    back = Environment.from_sphere_map(m).equirect((1024, 512), samples=3)
    np.testing.assert_allclose(panorama_energy(back), sphere_map_energy(m), rtol=1e-2)


def test_srgb_inputs_are_filtered_in_linear_light():
    # A black-and-white checker of single pixels, sRGB-encoded: in linear light
    # its average is 0.5, which encodes to 188; averaged as stored it is 128.
    checker = ((np.indices((256, 512)).sum(axis=0) % 2) * 255).astype(np.uint8)
    pano = np.repeat(checker[..., None], 3, axis=2)
    stored = Environment.from_equirect(pano).sphere_map(64, samples=2)
    linear = Environment.from_equirect(pano, colorspace="srgb").sphere_map(64, samples=2)
    centre = (slice(24, 40), slice(24, 40))
    np.testing.assert_allclose(stored[centre], 0.5, atol=2e-3)
    np.testing.assert_allclose(linear[centre], 0.5, atol=2e-3)  # linear light: half the energy
    # Encoded once at the end: 188, where averaging the codes gave 128.
    assert (spheremap.tonemap(linear[centre], tone="clip") == 188).all()
    # Decoding is the standard's: a flat grey decodes to its linear value exactly.
    flat = np.full((8, 16, 3), 128, np.uint8)
    got = spheremap.sphere_map_from_equirect(flat, 16, colorspace="srgb")
    np.testing.assert_allclose(got, spheremap.srgb_to_linear(np.uint8(128)), rtol=1e-6)
    # The other constructors and conversions take it too; alpha is not decoded.
    rgba = np.full((8, 8, 4), 128, np.uint8)
    for m in [spheremap.sphere_map_from_cube([rgba] * 6, 16, colorspace="srgb"),
              spheremap.equirect_from_sphere_map(rgba, 16, colorspace="srgb"),
              Environment.from_sphere_map(rgba, colorspace="srgb").sphere_map(8)]:
        np.testing.assert_allclose(m[..., :3], spheremap.srgb_to_linear(np.uint8(128)), rtol=1e-6)
        np.testing.assert_allclose(m[..., 3], 128 / 255, rtol=1e-6)
    with pytest.raises(ValueError, match="colorspace must be 'linear' or 'srgb', got 'sRGB8'"):
        Environment.from_equirect(pano, colorspace="sRGB8")


def _sky_without_sun(monkeypatch):
    from spheremap.reference import _sky

    monkeypatch.setattr(_sky, "SUN_RADIANCE", 0.0)
    return spheremap.reference.default_sky


def test_the_built_in_suns_energy_is_kept_by_the_512_maps(monkeypatch):
    # The sun: a Gaussian of sigma (as a chord) at peak 10^4 holds 2 pi sigma^2 10^4
    # (times its colour). The maps of the command line's size keep it within 1%
    # (measured: panorama 1e-6, baked 512 map 0.22%, function-source 512 map 0.33%);
    # smaller maps, whose texels are larger than the sun, do not (256: 5%).
    from spheremap.reference import _sky

    want = 2 * math.pi * _sky.SUN_SIGMA**2 * _sky.SUN_RADIANCE * np.array([1.0, 0.96, 0.86])
    assert spheremap.default_sky([spheremap.SUN_DIRECTION]).max() > 9000  # far above the sky's [0, 1]
    with_sun = Environment.from_function(spheremap.default_sky)
    from spheremap import sky

    baked = sky._baked_sky(512).sphere_map(512, samples=3)  # default_environment(512) before its clip
    pano = with_sun.equirect((2048, 1024), samples=1)
    function_map = with_sun.sphere_map(512, samples=3)
    without = Environment.from_function(_sky_without_sun(monkeypatch))
    height = sky._BAKED[0][0]  # the panorama default_environment(512) is resampled from
    baked_without = Environment.from_equirect(without.equirect((2 * height, height), samples=1)).sphere_map(512, samples=3)
    np.testing.assert_allclose(panorama_energy(pano) - panorama_energy(without.equirect((2048, 1024), samples=1)),
                               want, rtol=1e-3)
    np.testing.assert_allclose(sphere_map_energy(baked) - sphere_map_energy(baked_without), want, rtol=1e-2)
    np.testing.assert_allclose(sphere_map_energy(function_map) - sphere_map_energy(without.sphere_map(512, samples=3)),
                               want, rtol=1e-2)
