"""`spheremap envmap` with HDR maps: float output untouched, PNG through exposure and a tone curve."""

import numpy as np
import pytest

import spheremap
from spheremap import cli

pytest.importorskip("OpenEXR")


def _pano(tmp_path):
    d = spheremap.equirect_directions(64, 32)
    pano = (0.2 + 0.1 * np.maximum(d[..., 1:2], 0)) * np.ones(3)
    pano[d[..., 2] > 0.99] = 50.0  # a bright patch behind the viewer: the map's centre
    path = tmp_path / "pano.exr"
    spheremap.save_image(path, pano.astype(np.float32))
    return path, pano.astype(np.float32)


def test_float_outputs_hold_the_linear_radiance(tmp_path):
    path, pano = _pano(tmp_path)
    want = spheremap.Environment.from_equirect(pano).sphere_map(16, samples=2)
    for name in ("s.exr", "s.hdr"):
        assert cli.main(["envmap", str(path), str(tmp_path / name), "--size", "16", "--samples", "2", "-q",
                         "--exposure", "3", "--tone", "reinhard"]) == 0  # no effect on float output
        got = spheremap.load_image(tmp_path / name)
        # .exr keeps float32 exactly; RGBE keeps 8 bits of mantissa.
        np.testing.assert_allclose(got, want, rtol=0 if name.endswith("exr") else 1e-2, atol=0)
    assert want.max() > 1.0


def test_png_output_is_the_tone_mapped_picture(tmp_path):
    path, pano = _pano(tmp_path)
    radiance = spheremap.Environment.from_equirect(pano).sphere_map(16, samples=2)
    for args, exposure, tone in [([], 0.0, "aces"), (["--exposure", "-2", "--tone", "clip"], -2.0, "clip"),
                                 (["--tone", "reinhard"], 0.0, "reinhard")]:
        assert cli.main(["envmap", str(path), str(tmp_path / "s.png"), "--size", "16", "--samples", "2", "-q",
                         *args]) == 0
        got = spheremap.load_image(tmp_path / "s.png")
        np.testing.assert_array_equal(got, spheremap.tonemap(radiance, exposure=exposure, tone=tone))


def test_8_bit_maps_are_filtered_in_linear_light_and_keep_flat_areas(tmp_path):
    pano = np.zeros((256, 512, 3), np.uint8)
    pano[::2] = 255  # black and white rows: half the light, code 188 once encoded
    pano[:, 224:288] = 77  # a flat grey patch, ahead (-z: the rim of the map)
    spheremap.save_image(tmp_path / "p.png", pano)
    assert cli.main(["envmap", str(tmp_path / "p.png"), str(tmp_path / "s.png"), "--size", "32", "-q"]) == 0
    got = spheremap.load_image(tmp_path / "s.png")
    want = spheremap.tonemap(spheremap.sphere_map_from_equirect(pano, 32, colorspace="srgb"), tone="clip")
    np.testing.assert_array_equal(got, want)
    assert abs(int(got[16, 16, 0]) - 188) <= 2  # where averaging the codes gives 128
    assert (got[0, 16] == 77).all()  # the top rim texel sees the flat patch ahead


@pytest.mark.parametrize("args, words", [(["--tone", "filmic"], ["--tone", "aces"]),
                                         (["--exposure", "lots"], ["--exposure", "stops"]),
                                         (["--exposure", "100"], ["--exposure", "64"])])
def test_bad_tone_options_are_one_line_errors(tmp_path, capsys, args, words):
    path, _ = _pano(tmp_path)
    with pytest.raises(SystemExit) as e:
        cli.main(["envmap", str(path), str(tmp_path / "s.png"), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err


def test_render_tone_maps_an_hdr_map_before_filtering(tmp_path):
    path, pano = _pano(tmp_path)
    out = {}
    for name, args in [("aces", []), ("clip", ["--tone", "clip"]), ("dark", ["--exposure", "-8", "--tone", "clip"])]:
        assert cli.main(["render", "--env", str(path), "--size", "32", "--envmap-size", "32", "-q",
                         "-o", str(tmp_path / f"{name}.png"), *args]) == 0
        out[name] = spheremap.load_image(tmp_path / f"{name}.png").astype(int)
    assert (out["aces"] != out["clip"]).any()
    assert out["dark"].mean() < out["clip"].mean() / 4  # 8 stops down: the sky nearly black, the patch dim
    # The map the rasterizer is given is tonemap's picture of the radiance.
    args = cli._parser().parse_args(["render", "--exposure", "1.5", "--tone", "reinhard"])
    np.testing.assert_array_equal(cli._displayed(pano, args), spheremap.tonemap(pano, exposure=1.5, tone="reinhard"))
    # An 8-bit map at 0 stops is passed on untouched; exposure decodes, scales and encodes it.
    codes = (np.arange(48, dtype=np.uint8).reshape(4, 4, 3) * 5)
    plain = cli._parser().parse_args(["render"])
    assert cli._displayed(codes, plain) is codes
    brighter = cli._displayed(codes, cli._parser().parse_args(["render", "--exposure", "1"]))
    np.testing.assert_array_equal(brighter, spheremap.tonemap(2 * spheremap.srgb_to_linear(codes), tone="clip"))
