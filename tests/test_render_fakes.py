"""The fake mappings (normal-only, matcap) through the rasterizer.

The Rust rasterizer computes the fakes itself, per vertex or per pixel.
Two independent checks: in vertex mode its image must equal GL_SPHERE_MAP
texgen fed with normals chosen so that texgen produces the fake's (s, t)
(``Scene.render_normals``, built on the numpy ``spheremap.fakes``); and per
pixel it must agree with per vertex on a finely tessellated mesh, where
interpolating the (smooth) fake across a triangle changes little.
"""

import numpy as np
import pytest

import spheremap


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    err = np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2)
    return float("inf") if err == 0 else 10 * np.log10(255.0**2 / err)


@pytest.fixture(scope="module")
def scene():
    scene = spheremap.default_scene()
    scene.envmap_size = 128
    return scene


def _render(scene, mode, mapping, normals=None):
    return spheremap.render(
        scene.mesh.vertices,
        scene.mesh.normals if normals is None else normals,
        scene.mesh.triangles,
        scene.sphere_map(),
        modelview=scene.modelview(),
        projection=scene.camera.projection_matrix(1.0),
        size=(160, 160),
        mode=mode,
        mapping=mapping,
        background=(255, 0, 255),
        return_depth=True,
    )


@pytest.mark.parametrize("mapping", ["normal", "matcap"])
def test_vertex_mode_fake_equals_texgen_of_mirror_normals(scene, mapping):
    ours, depth = _render(scene, "vertex", mapping)
    via_texgen, depth_texgen = _render(scene, "vertex", "sphere", normals=scene.render_normals(mapping))
    # The mirror normals exist only where the fake's (s, t) lies inside the
    # map's disk; a matcap coordinate can fall just outside it, and that
    # vertex's normal is then NaN and its triangles are dropped. Elsewhere
    # the geometry, and so the depth, is the same.
    dropped = ~np.isfinite(scene.render_normals(mapping)).all(axis=1)
    assert dropped.mean() < 0.001
    both = (depth < 1) & (depth_texgen < 1)
    assert both.mean() > 0.2 and ((depth < 1) != (depth_texgen < 1)).mean() < 0.001
    # Where a dropped triangle uncovers one behind it, both pictures are
    # covered but at different depths: as rare as the drops.
    assert (depth[both] != depth_texgen[both]).mean() < 0.001
    assert psnr(ours, via_texgen, both) > 45


@pytest.mark.parametrize("mapping", ["normal", "matcap"])
def test_pixel_mode_fake_agrees_with_vertex_mode_on_a_fine_mesh(mapping):
    mesh = spheremap.sphere_mesh(stacks=96, slices=192)
    vertices, normals, triangles = mesh.vertices, mesh.normals, mesh.triangles
    env = spheremap.default_environment(128)
    mv = np.eye(4)
    mv[2, 3] = -3.0
    proj = spheremap.Camera().projection_matrix(1.0)
    images = [
        spheremap.render(vertices, normals, triangles, env, modelview=mv, projection=proj, size=96,
                         mode=mode, mapping=mapping, background=(255, 0, 255))
        for mode in ("vertex", "pixel")
    ]
    _, depth = spheremap.render(vertices, normals, triangles, env, modelview=mv, projection=proj, size=96,
                                return_depth=True)
    covered = depth < 1
    assert covered.mean() > 0.2
    assert psnr(images[0], images[1], covered) > 45
    # And the fake is not GL_SPHERE_MAP: the images must differ visibly.
    sphere = spheremap.render(vertices, normals, triangles, env, modelview=mv, projection=proj, size=96,
                              mode="pixel", background=(255, 0, 255))
    assert psnr(images[1], sphere, covered) < 30


def test_unknown_mapping_is_refused(scene):
    with pytest.raises(ValueError, match="mapping"):
        _render(scene, "vertex", "chrome")


@pytest.mark.parametrize("mapping, fake", [("normal", spheremap.normal_texcoords), ("matcap", spheremap.matcap_texcoords)])
def test_sphere_texcoords_mapping_option_is_the_fake(scene, mapping, fake):
    p, n, mv = scene.mesh.vertices, scene.mesh.normals, scene.modelview()
    want = fake(p, n, mv)
    np.testing.assert_array_equal(spheremap.sphere_texcoords(p, n, mv, mapping=mapping), want)
    assert not np.allclose(want, spheremap.sphere_texcoords(p, n, mv), atol=1e-3)


def test_sphere_texcoords_unknown_mapping_is_refused(scene):
    with pytest.raises(ValueError, match="mapping"):
        spheremap.sphere_texcoords(scene.mesh.vertices, scene.mesh.normals, mapping="chrome")
