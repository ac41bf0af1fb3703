"""Skip what a scene doesn't need: at build time (no pipeline, texture or buffer for an
absent technique) and per frame (nothing re-uploaded, regenerated or rebuilt when nothing
it depends on changed). Read from the renderer's counters."""
import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.gpu.renderer import Renderer

pytestmark = pytest.mark.gpu

MARBLE_BYTES = 128 ** 3 * 4


def test_torus_only_scene_builds_nothing_for_carve_or_mirror(gpu):
    r = Renderer(gpu)
    r.render(make_scene([make_object("torus")], size=64, msaa=1))
    c = r.counters
    assert c["pipelines_created.torus"] == 1 and c["pipelines_created.torus_gen.wgsl"] == 1
    assert c["pipelines_created.carve"] == 0 and c["pipelines_created.mirror"] == 0
    assert c["texture_uploads"] == 1                      # the brick only
    assert c["bytes_uploaded"] < MARBLE_BYTES              # no marble volume
    assert c["compute_passes"] == 1


def test_second_identical_frame_uploads_and_regenerates_nothing(gpu):
    r = Renderer(gpu)
    scene = make_scene([make_object("torus"), make_object("carve", offset=(3, 0, 0))],
                       size=64, msaa=1)
    first = r.render(scene)
    before = dict(r.counters)
    second = r.render(scene)
    after = dict(r.counters)
    assert np.array_equal(first, second)
    for key in ("compute_passes", "texture_uploads", "bytes_uploaded", "uniform_writes",
                "bind_groups_created", "pipelines_created", "shader_modules"):
        assert after.get(key, 0) == before.get(key, 0), key
    assert after["frames"] == before["frames"] + 1
    assert after["passes_encoded"] == before["passes_encoded"] + 1   # the render pass only


def test_rotation_rewrites_only_that_objects_uniform(gpu):
    r = Renderer(gpu)
    torus, carve = make_object("torus"), make_object("carve", offset=(3, 0, 0))
    scene = make_scene([torus, carve], size=64, msaa=1)
    img0 = r.render(scene)
    before = dict(r.counters)
    carve.rotation = (0.0, 40.0, 0.0)
    img1 = r.render(scene)
    after = dict(r.counters)
    assert not np.array_equal(img0, img1)
    assert after["uniform_writes"] == before["uniform_writes"] + 1
    assert after["bytes_uploaded"] - before["bytes_uploaded"] == 2 * 64 + 7 * 16   # one Object struct (test_lighting reads its size from the WGSL)
    assert after["compute_passes"] == before["compute_passes"]
    assert after["texture_uploads"] == before["texture_uploads"]


def test_changed_torus_parameters_regenerate_and_changed_texture_reuploads(gpu):
    r = Renderer(gpu)
    torus = make_object("torus")
    scene = make_scene([torus], size=64, msaa=1)
    r.render(scene)
    c0 = dict(r.counters)
    torus.params["radii"] = (1.0, 0.3)
    r.render(scene)
    assert r.counters["compute_passes"] == c0["compute_passes"] + 1
    obj = make_object("carve", texture=np.zeros((4, 4, 4, 3), np.uint8))
    scene = make_scene([obj], size=32, msaa=1)
    dark = r.render(scene)
    n = r.counters["texture_uploads"]
    r.render(scene)
    assert r.counters["texture_uploads"] == n
    obj.texture.set_data(np.full((4, 4, 4, 3), 200, np.uint8))
    img = r.render(scene)
    assert r.counters["texture_uploads"] == n + 1
    assert img[..., 0].astype(int).sum() > dark[..., 0].astype(int).sum() + 20 * 200  # it shows


def test_pipelines_are_cached_across_renders_and_keyed_by_what_defines_them(gpu):
    r = Renderer(gpu)
    for lookup in ("normal", "reflect", "normal"):
        r.render(make_scene([make_object("mirror", lookup=lookup)], size=32, msaa=1))
    assert r.counters["pipelines_created.mirror"] == 2
    r.render(make_scene([make_object("mirror", lookup="normal")], size=32, msaa=4))
    assert r.counters["pipelines_created.mirror"] == 3
