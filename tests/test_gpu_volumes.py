"""Textures made on the GPU against their CPU formulas: the procedural volumes (marble and
wood, compute shader vs numpy generator, within 1 level of 255), the box-filtered mip
chains (2D and 3D, power-of-two and odd sizes, vs textures.mip_chain), the graph passes
that make them (and their culling), make-volume read back from the GPU, and the options
that ask for them (API and CLI)."""
import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.apps import cli
from wgpu_tex.errors import BadInputError
from wgpu_tex.graph import compile_graph
from wgpu_tex.graph.frame import frame_passes
from wgpu_tex.gpu import texgen
from wgpu_tex.scene import procedural
from wgpu_tex.scene.solids import SolidTexture, generated_texels
from wgpu_tex.scene.textures import Texture2D, Texture3D, mip_chain, to_rgba8


def _level_diffs(renderer, tex, want):
    st = renderer.texture_state(tex)
    assert st.levels == len(want)
    return [int(np.abs(texgen.read_level(renderer, st.texture, st.size, k).astype(int)
                       - w.astype(int)).max()) for k, w in enumerate(want)]


# -- the procedural volumes --------------------------------------------------------------------
@pytest.mark.gpu
@pytest.mark.parametrize("name,size,seed", [("marble", (48, 48, 48), 0), ("marble", (37, 20, 11), 5),
                                            ("wood", (40, 40, 40), 0), ("wood", (23, 31, 17), 2)])
def test_gpu_volume_equals_the_cpu_generator_within_one_level(renderer, name, size, seed):
    tex = SolidTexture(name, size, seed, mipmaps=False)
    got = renderer.read_texture(tex)
    want = to_rgba8(procedural.SOLIDS[name](size, seed))
    assert got.shape == want.shape == (size[2], size[1], size[0], 4)
    diff = np.abs(got.astype(int) - want.astype(int))
    assert diff.max() <= 1
    assert (diff > 0).mean() < 0.01           # rounding ties only, not a shifted formula
    assert want[..., :3].std() > 10           # a pattern, not a flat colour


def test_seeds_and_solids_differ_and_lattices_are_the_cpu_generators():
    a, b = generated_texels("marble", 16, 0), generated_texels("marble", 16, 1)
    assert not np.array_equal(a.lattice, b.lattice)
    lats = procedural.solid_lattices("wood", 3)
    gen = generated_texels("wood", (8, 4, 2), 3)
    for lat, (offset, nx, ny, nz) in zip(lats, gen.layers):
        assert lat.shape == (nz, ny, nx)
        assert np.array_equal(gen.lattice[offset:offset + lat.size], lat.ravel())
    # the marble's CPU generator draws the same lattices as before the GPU port
    rng = np.random.default_rng(0)
    first = rng.uniform(-1.0, 1.0, size=(2, 2, 2)).astype(np.float32)
    assert np.array_equal(procedural.solid_lattices("marble", 0)[0], first)


def test_bad_solid_names_sizes_and_seeds_are_refused():
    with pytest.raises(BadInputError, match="granite"):
        SolidTexture("granite")
    with pytest.raises(BadInputError, match="volume size"):
        SolidTexture("wood", (4, 0, 4))
    with pytest.raises(BadInputError, match="seed"):
        SolidTexture("wood", 4, seed=-1)
    with pytest.raises(BadInputError, match="generated"):
        SolidTexture("wood", 4).set_data(np.zeros((2, 2, 2, 3), np.uint8))


# -- mip chains ----------------------------------------------------------------------------------
@pytest.fixture
def gpu_mips_always(monkeypatch):
    from wgpu_tex.scene import textures
    monkeypatch.setattr(textures, "GPU_MIPS_MIN_TEXELS", 0)


@pytest.mark.gpu
@pytest.mark.parametrize("shape", [(64, 32, 4), (37, 50, 4), (1, 9, 4), (16, 16, 16, 4),
                                   (9, 14, 5, 4), (32, 8, 1, 4)])
def test_gpu_mip_levels_equal_the_box_filter(renderer, gpu_mips_always, shape):
    data = np.random.default_rng(sum(shape)).integers(0, 256, shape, dtype=np.uint8)
    tex = Texture3D(data) if len(shape) == 4 else Texture2D(data)
    assert tex.gpu_mips()
    diffs = _level_diffs(renderer, tex, mip_chain(data))
    assert max(diffs) <= 1, diffs
    if all(s & (s - 1) == 0 for s in shape[:-1]):      # power of two: the same bits
        assert max(diffs) == 0, diffs


@pytest.mark.gpu
def test_generated_volume_mips_are_the_box_filter_of_its_level_0(renderer):
    tex = SolidTexture("wood", (24, 16, 20), 1)
    level0 = renderer.read_texture(tex)
    assert max(_level_diffs(renderer, tex, mip_chain(level0))) <= 1


@pytest.mark.gpu
def test_small_textures_and_non_box_filters_keep_the_cpu_chain(renderer):
    from wgpu_tex.scene import textures
    big = Texture3D(np.zeros((129, 128, 128, 3), np.uint8))
    assert big.gpu_mips() and not Texture3D(np.zeros((128,) * 3 + (3,), np.uint8)).gpu_mips()
    assert not textures.Texture2D(np.zeros((8, 8, 3), np.uint8)).gpu_mips()
    assert not Texture3D(np.zeros((129, 128, 128, 3), np.uint8), mip_filter="lanczos2").gpu_mips()


@pytest.mark.gpu
def test_non_box_mip_filters_keep_the_cpu_chain(renderer, gpu_mips_always):
    from wgpu_tex.scene.textures import filtered_mip_chain
    data = np.random.default_rng(1).integers(0, 256, (16, 16, 4), dtype=np.uint8)
    tex = Texture2D(data, mip_filter="lanczos2")
    assert not tex.gpu_mips()
    assert _level_diffs(renderer, tex, filtered_mip_chain(data, "lanczos2")) == [0] * 5


# -- graph passes ------------------------------------------------------------------------------------
def _plan(*objects):
    return compile_graph(*frame_passes(make_scene(list(objects), msaa=1)))


def test_generated_volume_is_a_generate_and_a_mip_pass_read_by_its_draw():
    plan = _plan(make_object("carve", volume="wood", volume_size=(16, 16, 16)))
    (gen,), (mips,) = plan.find("generate-texture"), plan.find("mip-chain")
    assert plan.names.index(gen.name) < plan.names.index(mips.name)
    draw = plan.find("draw")[0]
    assert mips.reads == gen.writes and mips.writes[0] in draw.reads
    assert "make:marble" in plan.culled                            # the default is not made


def test_a_big_uploaded_texture_gets_a_mip_pass(gpu_mips_always):
    plan = _plan(make_object("torus", texture=np.zeros((8, 8, 3), np.uint8)))
    (mips,) = [p for p in plan.find("mip-chain") if p.name == "mips:texture:0"]
    assert plan.find("upload-texture")[0].writes == mips.reads


def test_a_scene_without_carve_plans_no_volume_pass():
    for objs in ([make_object("mirror")], [make_object("torus"), make_object("mirror")]):
        plan = _plan(*objs)
        assert "generate-texture" not in plan.kinds()
        assert not any(p.writes and p.writes[0].dimension == "3d" for p in plan.order
                       if p.kind in ("make-texture", "mip-chain"))
    hidden = make_object("carve", volume="marble", volume_size=(8, 8, 8))
    hidden.visible = False
    plan = _plan(make_object("torus"), hidden)
    assert "generate:texture:1" in plan.culled and "mips:texture:1" in plan.culled


@pytest.mark.gpu
def test_volume_is_generated_once_across_frames(renderer):
    scene = make_scene([make_object("carve", volume="marble", volume_size=(16, 16, 16))],
                       size=32, msaa=1)
    before = renderer.counters["volumes_generated"], renderer.counters["mip_chains_generated"]
    first = renderer.render(scene)
    second = renderer.render(scene)
    assert np.array_equal(first, second)
    assert (renderer.counters["volumes_generated"], renderer.counters["mip_chains_generated"]) \
        == (before[0] + 1, before[1] + 1)


@pytest.mark.gpu
def test_render_with_the_gpu_volume_matches_the_cpu_volume_within_a_level(renderer):
    gpu = make_object("carve", volume="wood", volume_size=(32, 32, 32), seed=4)
    cpu = make_object("carve", texture=Texture3D(procedural.generate_wood((32, 32, 32), 4)))
    a = renderer.render(make_scene([gpu], size=64, msaa=1)).astype(int)
    b = renderer.render(make_scene([cpu], size=64, msaa=1)).astype(int)
    assert np.abs(a - b).max() <= 2 and (a != b).mean() < 0.05


# -- options and make-volume -----------------------------------------------------------------------
def test_api_and_cli_name_a_procedural_volume():
    obj = make_object("carve", volume="wood", volume_size=(8, 16, 4), seed=7)
    assert isinstance(obj.texture, SolidTexture)
    assert (obj.texture.solid, obj.texture.size, obj.texture.seed) == ("wood", (8, 16, 4), 7)
    assert make_object("carve", texture="marble").texture.size == (128, 128, 128)
    with pytest.raises(BadInputError, match="granite"):
        make_object("carve", volume="granite")
    from wgpu_tex.apps.options import object_from_args
    args = cli.build_parser().parse_args(["render", "carve", "--volume-size", "8", "8", "4",
                                          "--seed", "2", "-o", "x.png"])
    tex = object_from_args(args, "carve").texture
    assert (tex.solid, tex.size, tex.seed) == ("marble", (8, 8, 4), 2)
    args = cli.build_parser().parse_args(["render", "carve", "--volume", "wood", "-o", "x.png"])
    assert object_from_args(args, "carve").texture.solid == "wood"
    assert make_object("carve").texture is None          # the default: the CPU marble


@pytest.mark.gpu
@pytest.mark.parametrize("name", ["marble", "wood"])
def test_make_volume_writes_the_gpu_volume_within_a_level_of_the_cpu_file(tmp_path, name):
    out = tmp_path / f"{name}.rgb"
    assert cli.main(["-q", "make-volume", "--volume", name, "--size", "12", "8", "6",
                     "--seed", "3", "-o", str(out)]) == 0
    got = np.frombuffer(out.read_bytes(), np.uint8).reshape(6, 8, 12, 3).astype(int)
    want = procedural.SOLIDS[name]((12, 8, 6), 3).astype(int)
    assert np.abs(got - want).max() <= 1


@pytest.mark.gpu
def test_objects_asking_for_the_same_generated_volume_share_it(renderer):
    """Two carve objects on different meshes with the same procedural volume (name, size,
    seed): the volume is generated once, and each image is what a renderer that made the
    volume for that object alone draws; another seed is generated anew."""
    from wgpu_tex.gpu.renderer import Renderer
    kw = dict(volume="wood", volume_size=(24, 20, 16), seed=4, rotate=(20, 30, 0))
    a = make_object("carve", "builtin:knot", **kw)
    b = make_object("carve", "builtin:sphere", **kw)
    c = make_object("carve", "builtin:sphere", **{**kw, "seed": 5})
    n0, s0 = renderer.counters["texture_uploads"], renderer.counters["textures_shared"]
    imgs = [renderer.render(make_scene([o], size=40, msaa=1)) for o in (a, b, c)]
    assert renderer.counters["texture_uploads"] - n0 == 2          # a's and c's
    assert renderer.counters["textures_shared"] - s0 == 1           # b used a's
    for o, img in zip((a, b, c), imgs):
        alone = Renderer().render(make_scene([o], size=40, msaa=1))
        assert np.array_equal(img, alone)
    assert not np.array_equal(imgs[1], imgs[2])
