"""The object-id output (``--ids``, ``outputs=("ids",)``, a batch ``ids`` column): per
pixel, 0 where no object is and i + 1 where the scene's object i shows; a graph output
made only when asked for; exact where an object's interior shows (checked against
flat-coloured parts whose colours say which part each pixel shows, against the coverage,
and against a known layout)."""
import json

import numpy as np
import pytest

from test_uv import _gltf

from wgpu_tex import make_scene
from wgpu_tex.api import layout_row, make_object, make_objects
from wgpu_tex.apps.cli import main
from wgpu_tex.graph.compile import compile_graph
from wgpu_tex.graph.frame import Output, frame_passes

pytestmark = pytest.mark.gpu

COLOURS = [(255, 0, 0), (0, 0, 255), (0, 255, 0)]


def three_objects():
    return layout_row([make_object("carve", "builtin:sphere"), make_object("mirror", "builtin:knot"),
                       make_object("torus", None)], spacing=2.6)


def test_ids_are_culled_unless_asked_for():
    scene = make_scene(three_objects(), size=32)
    for ids in (False, True):
        plan = compile_graph(*frame_passes(scene, Output(ids=ids)))
        kinds = plan.kinds()
        assert ("draw-ids" in kinds) == ids and ("object-ids" in kinds) == ids
        assert kinds.count("draw-ids") == (3 if ids else 0)
        assert "draw-aux" not in kinds                   # ids need no depth/normal pass
        assert any(o.name == "object_ids" for o in plan.outputs) == ids
    # the colour frame is the same plan with or without ids, the id passes after it
    plain = compile_graph(*frame_passes(scene, Output()))
    with_ids = compile_graph(*frame_passes(scene, Output(ids=True)))
    assert with_ids.names[:len(plain.names)] == plain.names


def _parts(tmp_path):
    """A glTF of three flat-coloured parts (one material each): a red quad in front of a
    blue one that it half covers, and a green quad to the side."""
    white = {"COLOR_0": np.ones((4, 4))}
    quad = [[0, 1, 2], [0, 2, 3]]
    back = [[-2, -1, 0], [1, -1, 0], [1, 1, 0], [-2, 1, 0]]
    front = [[-1, -0.5, 0.5], [0.5, -0.5, 0.5], [0.5, 0.5, 0.5], [-1, 0.5, 0.5]]
    side = [[1.4, -1, 0], [2, -1, 0], [2, 0.2, 0], [1.4, 0.2, 0]]
    mats = [{"pbrMetallicRoughness": {"baseColorFactor": [*np.array(c) / 255, 1]}}
            for c in COLOURS]
    return _gltf(tmp_path, [(front, quad, white, 0), (back, quad, white, 1),
                            (side, quad, white, 2)], mats)


@pytest.mark.parametrize("msaa", [1, 4])
@pytest.mark.parametrize("projection", ["ortho", "perspective"])
def test_the_ids_of_a_models_parts_match_their_colours(renderer, tmp_path, msaa, projection):
    objs = make_objects("uv", _parts(tmp_path))
    assert len(objs) == 3
    scene = make_scene(objs, size=64, projection=projection, msaa=msaa, light=False,
                       camera={"view": (20, 10)})
    got = renderer.render_outputs(scene, ("color", "coverage", "ids"))
    ids, img, cov = got["ids"], got["color"][..., :3].astype(int), got["coverage"]
    assert ids.dtype == np.uint16 and ids.shape == (64, 64)
    whole = cov == 1.0                    # every sample covered: no edge blends in
    for k, colour in enumerate(COLOURS):
        exact = whole & np.all(img == colour, axis=-1)
        assert exact.sum() > 40, k
        assert np.all(ids[exact] == k + 1), k
    assert np.all(ids[cov == 0] == 0)
    if msaa == 1:                         # single-sample: the same pixels, everywhere
        want = np.zeros_like(ids)
        for k, colour in enumerate(COLOURS):
            want[np.all(img == colour, axis=-1)] = k + 1
        assert np.array_equal(ids, want)


def test_a_row_of_objects_gets_its_ids_in_order(renderer):
    scene = make_scene(three_objects(), size=(160, 48), msaa=1)
    got = renderer.render_outputs(scene, ("coverage", "ids"))
    ids, cov = got["ids"], got["coverage"]
    assert np.array_equal(ids > 0, cov > 0)
    cols = [np.nonzero((ids == k + 1).any(axis=0))[0] for k in range(3)]
    assert all(len(c) > 5 for c in cols)
    # left to right as laid out, each a block of columns of its own
    for a, b in zip(cols, cols[1:]):
        assert a.max() < b.min()
    for k, c in enumerate(cols):
        block = ids[:, c.min():c.max() + 1]
        assert set(np.unique(block)) == {0, k + 1}


def test_hidden_objects_keep_their_index_and_ids_leave_the_image_alone(renderer):
    objs = three_objects()
    objs[0].visible = False
    scene = make_scene(objs, size=(160, 48), msaa=4)
    got = renderer.render_outputs(scene, ("color", "ids"))
    assert set(np.unique(got["ids"])) == {0, 2, 3}
    assert np.array_equal(got["color"], renderer.render_outputs(scene, ("color",))["color"])


def test_cli_ids_png_and_npy_agree_and_clash_is_refused(tmp_path, capsys):
    args = ["-q", "scene", "carve:builtin:sphere", "mirror:builtin:knot", "--size", "96x40",
            "--msaa", "1", "-o", str(tmp_path / "s.png")]
    assert main([*args, "--ids", str(tmp_path / "ids.png")]) == 0
    assert main([*args, "--ids", str(tmp_path / "ids.npy"), "--coverage",
                 str(tmp_path / "c.npy")]) == 0
    import imageio.v3 as iio
    png, npy = iio.imread(tmp_path / "ids.png"), np.load(tmp_path / "ids.npy")
    assert png.dtype == np.uint16 == npy.dtype and np.array_equal(png, npy)
    assert set(np.unique(npy)) == {0, 1, 2}
    assert np.array_equal(npy > 0, np.load(tmp_path / "c.npy") > 0)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main([*args, "--ids", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--ids" in err[0] and "same file" in err[0], err
    assert main([*args, "--ids", str(tmp_path / "x.tif")]) == 2
    assert "--ids must end in .npy or .png" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_batch_ids_column_with_views(tmp_path):
    rows = [{"technique": "carve", "model": "builtin:sphere", "size": "32", "msaa": "1",
             "views": "sphere:3", "output": "img/{view}.png", "ids": "ids/{view}.npy",
             "coverage": "cov/{view}.npy"}]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["-q", "batch", str(tmp_path / "rows.jsonl")]) == 0
    for k in range(3):
        ids = np.load(tmp_path / "ids" / f"{k}.npy")
        assert np.array_equal(ids, (np.load(tmp_path / "cov" / f"{k}.npy") > 0).astype(np.uint16))


@pytest.mark.parametrize("msaa", [1, 4])
def test_a_cut_models_ids_are_where_the_cut_model_shows(renderer, msaa):
    """A sphere cut in half, beside a whole one: no id where the cut removed the sphere
    (the background shows there), the cut sphere's id on what is left of it; exactly the
    covered pixels single-sampled."""
    objs = layout_row([make_object("carve", "builtin:sphere"),    # the right one cut:
                       make_object("carve", "builtin:sphere", cuts=[(1.0, 0.0, 0.0, 0.0)])],
                      spacing=2.6)                    # its cap faces away from the eye
    scene = make_scene(objs, size=(128, 56), msaa=msaa, camera={"view": (0, 10)})
    got = renderer.render_outputs(scene, ("coverage", "ids"))
    ids, cov = got["ids"], got["coverage"]
    assert set(np.unique(ids)) == {0, 1, 2}
    assert np.all(ids[cov == 1.0] > 0) and np.all(ids[cov == 0] == 0)
    if msaa == 1:
        assert np.array_equal(ids > 0, cov > 0)
    whole, cut = (ids == 1).sum(), (ids == 2).sum()
    # half a sphere is left (its right half gone, its cap turned away; seen from the
    # left of it, 0.7 of a disc): the uncut mesh's ids would cover a whole disc
    assert 0.35 * whole < cut < 0.8 * whole
    cols = np.nonzero((ids == 2).any(axis=0))[0]
    assert np.ptp(cols) < 0.85 * np.ptp(np.nonzero((ids == 1).any(axis=0))[0])
