"""Exposure, tone curves and the sRGB transfer function, held to reference's float64 formulas."""

import numpy as np
import pytest

import spheremap
from spheremap import linear_to_srgb, reference, srgb_to_linear, tonemap
from spheremap.color import TONE_CURVES

# The bound tonemap's docstring states: within 0.5 LSB of the float64 formula,
# plus 1e-3 for the float32 curve next to a rounding tie.
BOUND = 0.5 + 1e-3


def _hard_radiance():
    """Values over the whole domain: zero, tiny, each 8-bit threshold of every curve, huge, inf."""
    rng = np.random.default_rng(5)
    parts = [
        np.array([0.0, -0.0, np.inf, 1.0, 7.24, 7.25, 1e-45, 3.4e38, 2.0**60, 2.0**61]),
        np.logspace(-12, 12, 20001),
        rng.uniform(0, 1, 30000),
        rng.uniform(0, 16, 30000),
    ]
    # Linear values at and next to each code's threshold decode((k - 1/2) / 255),
    # and the radiance that reaches them through Reinhard's and the clip curve.
    t = reference.srgb_to_linear((np.arange(1, 256) - 0.5) / 255.0)
    near = np.concatenate([t, np.nextafter(t, 0), np.nextafter(t, 2)])
    parts += [near, near / (1.0 - np.minimum(near, 0.999))]
    x = np.concatenate(parts).astype(np.float32)
    return x[: x.size // 3 * 3].reshape(-1, 3)


@pytest.mark.parametrize("tone", TONE_CURVES)
@pytest.mark.parametrize("exposure", [0.0, -6.5, 2.25, 20.0])
def test_within_half_an_lsb_of_the_float64_formula(tone, exposure):
    x = _hard_radiance()
    got = tonemap(x, exposure=exposure, tone=tone)
    want = reference.tonemap(x.astype(np.float64), exposure=exposure, tone=tone)
    assert got.dtype == np.uint8 and got.shape == x.shape
    err = np.abs(got - want)
    assert err.max() <= BOUND, (tone, exposure, x[np.unravel_index(err.argmax(), err.shape)])


@pytest.mark.parametrize("tone", TONE_CURVES)
def test_monotone_and_exact_at_the_ends(tone):
    x = np.sort(np.concatenate([np.logspace(-10, 10, 300_000), np.linspace(0, 10, 300_000)])).astype(np.float32)
    x = x[: x.size // 3 * 3]
    codes = tonemap(x.reshape(-1, 3), tone=tone).reshape(-1)
    assert (np.diff(codes.astype(int)) >= 0).all()
    ends = tonemap([[0.0, -0.0, np.inf]], tone=tone)[0]
    assert ends.tolist() == [0, 0, 255]
    if tone == "clip":
        assert tonemap([[1.0, 2.0, 1e30]], tone="clip")[0].tolist() == [255, 255, 255]
        assert tonemap([[np.nextafter(np.float32(1), 0)] * 3], tone="clip")[0].tolist() == [255] * 3
    if tone == "reinhard":
        # 1 / (1 + 1) = 0.5, which sRGB encodes to 187.5 codes: 188.
        assert tonemap([[1.0, 1.0, 1.0]], tone="reinhard")[0].tolist() == [188] * 3


def test_exposure_is_a_factor_of_two_per_stop():
    x = np.random.default_rng(1).uniform(0, 4, size=(1000, 3)).astype(np.float32)
    for tone in TONE_CURVES:
        np.testing.assert_array_equal(tonemap(x, exposure=1.0, tone=tone), tonemap(2 * x, tone=tone))
        np.testing.assert_array_equal(tonemap(x, exposure=-3.0, tone=tone), tonemap(x / 8, tone=tone))


def test_alpha_is_linear_coverage():
    x = np.array([[[5.0, 0.5, 0.0, 0.0], [5.0, 0.5, 0.0, 0.5], [5.0, 0.5, 0.0, 1.0], [5.0, 0.5, 0.0, 3.0],
                   [5.0, 0.5, 0.0, -1.0]]], np.float32)
    got = tonemap(x, exposure=4.0, tone="reinhard")
    assert got[0, :, 3].tolist() == [0, 128, 255, 255, 0]
    # The colour is the same whatever the alpha.
    assert (got[0, :, :3] == got[0, 0, :3]).all()


def test_any_leading_shape_and_dtype():
    x = np.full((2, 3, 5, 3), 0.18)
    assert tonemap(x).shape == (2, 3, 5, 3)
    np.testing.assert_array_equal(tonemap(x), tonemap(x.astype(np.float32)))
    assert tonemap(np.zeros((2, 3), np.uint16)).tolist() == [[0, 0, 0], [0, 0, 0]]


def test_nan_and_negative_radiance_are_refused_by_pixel():
    x = np.ones((4, 5, 3), np.float32)
    x[2, 3, 1] = np.nan
    with pytest.raises(ValueError, match="pixel 13 channel 1 is NaN"):
        tonemap(x)
    x[2, 3, 1] = -1e-30
    with pytest.raises(ValueError, match="pixel 13 channel 1 is negative"):
        tonemap(x)
    a = np.ones((1, 2, 4), np.float32)
    a[0, 1, 3] = np.nan
    with pytest.raises(ValueError, match="pixel 1 channel 3 is NaN"):
        tonemap(a)


def test_bad_arguments_say_what_was_expected():
    with pytest.raises(ValueError, match="tone must be one of 'clip', 'reinhard', 'aces', got 'filmic'"):
        tonemap(np.ones((1, 3)), tone="filmic")
    with pytest.raises(ValueError, match="exposure must be finite"):
        tonemap(np.ones((1, 3)), exposure=np.inf)
    with pytest.raises(ValueError, match="exposure must be finite"):
        tonemap(np.ones((1, 3)), exposure=65)
    with pytest.raises(TypeError, match="exposure must be a number"):
        tonemap(np.ones((1, 3)), exposure="2")
    with pytest.raises(TypeError, match="exposure must be a number"):
        tonemap(np.ones((1, 3)), exposure=True)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\) or \(\.\.\., 4\)"):
        tonemap(np.ones((4, 2)))
    with pytest.raises(TypeError, match="radiance must be a float array"):
        tonemap(np.array([["a", "b", "c"]]))
    with pytest.raises(TypeError):
        tonemap(np.ones((1, 3)), 1.0)  # keyword-only


def test_threads_give_the_same_picture_and_find_the_bad_value():
    rng = np.random.default_rng(2)
    x = rng.exponential(1.0, size=(1 << 20, 4)).astype(np.float32)
    x[:, 3] = rng.uniform(0, 1, size=x.shape[0])
    threads = spheremap.get_num_threads()
    try:
        spheremap.set_num_threads(1)
        one = tonemap(x, exposure=0.5)
        spheremap.set_num_threads(2)
        two = tonemap(x, exposure=0.5)
        np.testing.assert_array_equal(one, two)
        x[987_654, 2] = -2.0
        with pytest.raises(ValueError, match="pixel 987654 channel 2 is negative"):
            tonemap(x)
    finally:
        spheremap.set_num_threads(threads)


def test_srgb_transfer_within_an_ulp_of_float64():
    t = np.concatenate([np.linspace(-2, 2, 100_001), np.logspace(-30, 3, 10_001),
                        [0.0031308, 0.04045, 1.0, 0.0]]).astype(np.float32)
    for got, want in [(linear_to_srgb(t), reference.linear_to_srgb(t)), (srgb_to_linear(t), reference.srgb_to_linear(t))]:
        assert got.dtype == np.float32 and got.shape == t.shape
        np.testing.assert_array_max_ulp(got, want.astype(np.float32), maxulp=1)
    # Inverses of each other, to float32 rounding; odd; the special values kept.
    u = np.linspace(0, 1, 10001, dtype=np.float32)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(u)), u, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(linear_to_srgb(-u), -linear_to_srgb(u))
    special = linear_to_srgb([np.nan, np.inf, -np.inf])
    assert np.isnan(special[0]) and special[1] == np.inf and special[2] == -np.inf
    # The standard's constants: continuous at the joins, white stays white.
    assert abs(float(linear_to_srgb([0.0031308])[0]) - 0.04045) < 1e-6
    assert linear_to_srgb([1.0])[0] == 1.0 and srgb_to_linear([1.0])[0] == 1.0


def test_srgb_to_linear_reads_uint8_as_codes():
    codes = np.arange(256, dtype=np.uint8)
    got = srgb_to_linear(codes)
    np.testing.assert_array_max_ulp(got, reference.srgb_to_linear(codes).astype(np.float32), maxulp=1)
    assert got[0] == 0 and got[255] == 1 and (np.diff(got) > 0).all()
    # tonemap with the clip curve inverts it: every code comes back.
    rgb = np.repeat(got[:, None], 3, axis=1)
    np.testing.assert_array_equal(tonemap(rgb, tone="clip")[:, 0], codes)
