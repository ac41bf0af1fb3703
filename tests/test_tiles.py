"""Issue 30: images larger than one pass allows are drawn in tiles (wgpu_tex.apps.tiles):
each tile's projection is the whole image's narrowed to its pixels (the arithmetic, on
the CPU), the tiles together give the one-pass image up to edge samples that float32
rounding moves (on the GPU: carve, mirror, torus, ortho, uneven tiles), the PNG is written
a band at a time and decodes to the rows given, and a size over the memory budget tiles
by itself while what cannot tile is refused as before."""
import io

import imageio.v3 as iio
import numpy as np
import pytest

import wgpu_tex
from wgpu_tex.apps import cli, tiles
from wgpu_tex.io.png_stream import PngRows, png_rows
from wgpu_tex.scene.camera import Camera, tile_window

# measured (module docstring of wgpu_tex.apps.tiles): at most 32 of 65,536 pixels differ
MAX_DIFFERING = 1e-3        # of the pixels


def _pixel(cam: Camera, p, size):
    """Window coordinates (column, row from the top) of world point ``p``."""
    w, h = size
    c = cam.view_proj() @ np.append(p, 1.0)
    x, y = c[0] / c[3], c[1] / c[3]
    return (x + 1) * w / 2, (1 - y) * h / 2


@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_a_tiles_projection_puts_every_point_at_its_pixel_less_the_tiles_corner(projection):
    from dataclasses import replace
    rng = np.random.default_rng(3)
    size = (300, 200)
    cam = Camera(radius=1.0, projection=projection, aspect=1.5)
    for tile in [(0, 0, 64, 64), (128, 64, 64, 64), (256, 192, 44, 8), (0, 0, 300, 200)]:
        tc = replace(cam, window=tile_window(size, tile))
        for p in rng.uniform(-0.7, 0.7, (20, 3)):
            X, Y = _pixel(cam, p, size)
            x, y = _pixel(tc, p, tile[2:])
            assert abs((x + tile[0]) - X) < 1e-9 and abs((y + tile[1]) - Y) < 1e-9
    assert tile_window(size, (0, 0, *size)) == (1.0, 1.0, 0.0, 0.0)


def test_tiles_cover_the_image_once_by_bands():
    bands = tiles.tiles((200, 130), 64)
    assert [len(b) for b in bands] == [4, 4, 4]
    cover = np.zeros((130, 200), int)
    for band in bands:
        assert len({t[1] for t in band}) == 1 and len({t[3] for t in band}) == 1
        for x, y, w, h in band:
            cover[y:y + h, x:x + w] += 1
    assert (cover == 1).all()


def _assemble(renderer, scene, side):
    w, h = scene.size
    out = np.zeros((h, w, 4), np.uint8)
    for band in tiles.tiles((w, h), side):
        for x, y, tw, th in band:
            scene.tile = (x, y, tw, th)
            got = renderer.render(scene)
            assert got.shape == (th, tw, 4)
            out[y:y + th, x:x + tw] = got
    scene.tile = None
    return out


def _differing(a, b) -> int:
    return int((np.abs(a.astype(int) - b.astype(int)).max(-1) > 0).sum())


@pytest.mark.gpu
@pytest.mark.parametrize("technique, model, settings, size", [
    ("carve", "builtin:knot", {}, 256),
    ("mirror", None, {}, 256),
    ("torus", None, {}, 256),
    ("carve", "builtin:knot", {"projection": "ortho"}, 256),
    ("carve", "builtin:knot", {"msaa": 1}, (200, 120)),          # uneven edge tiles
])
def test_tiles_give_the_one_pass_image_but_for_edge_samples(renderer, technique, model,
                                                            settings, size):
    objs = wgpu_tex.make_objects(technique, model, rotate=(20, 30, 0))
    scene = wgpu_tex.make_scene(objs, size=size, **settings)
    whole = renderer.render(scene)
    tiled = _assemble(renderer, scene, 64)
    n = whole.shape[0] * whole.shape[1]
    assert _differing(whole, tiled) <= MAX_DIFFERING * n
    # without the narrowed projection each tile would show the whole model, shrunk
    shrunk = np.zeros_like(whole)
    for band in tiles.tiles(scene.size, 64):
        for x, y, tw, th in band:
            scene.size = (tw, th)
            shrunk[y:y + th, x:x + tw] = renderer.render(scene)
    assert _differing(whole, shrunk) > 0.05 * n


def test_the_png_written_by_bands_decodes_to_its_rows(tmp_path):
    rng = np.random.default_rng(5)
    for channels in (3, 4):
        img = rng.integers(0, 256, (37, 23, channels), dtype=np.uint8)
        path = tmp_path / f"b{channels}.png"
        with png_rows(path, 23, 37, channels) as png:
            for y in range(0, 37, 10):
                png.write(img[y:y + 10])
        assert np.array_equal(iio.imread(path), img)
    with pytest.raises(ValueError):
        w = PngRows(io.BytesIO(), 4, 4)
        w.write(np.zeros((2, 4, 4), np.uint8))
        w.close()                                   # 2 rows of 4
    with pytest.raises(ValueError):
        with png_rows(tmp_path / "never.png", 4, 4) as png:
            png.write(np.zeros((4, 5, 4), np.uint8))
    assert not (tmp_path / "never.png").exists()


ONE_PASS = ["render", "carve", "--size", "192x128", "--rotate", "10,20,0"]


def _one_pass(folder):
    """ONE_PASS rendered in one pass into ``folder``/one.png."""
    assert cli.main([*ONE_PASS, "-o", str(folder / "one.png")]) == 0
    return folder / "one.png"


def _assert_the_same_but_for_edge_samples(one, tiled):
    a, b = iio.imread(one), iio.imread(tiled)
    assert a.shape == b.shape == (128, 192, 4)
    assert _differing(a, np.zeros_like(a)) > 0.05 * a.shape[0] * a.shape[1]   # a model drawn
    assert _differing(a, b) <= MAX_DIFFERING * a.shape[0] * a.shape[1]


@pytest.mark.gpu
def test_render_tiles_when_asked_and_over_the_memory_budget(tmp_path, capsys, renderer,
                                                            monkeypatch):
    one, tiled = _one_pass(tmp_path), tmp_path / "tiled.png"
    assert cli.main([*ONE_PASS, "--tile-size", "64", "-o", str(tiled)]) == 0
    assert "6 tiles of up to 64x64" in capsys.readouterr().out
    _assert_the_same_but_for_edge_samples(one, tiled)
    # one pass of 1024^2 needs ~50 MB: over an 8 MiB budget it tiles by itself (256 px)
    monkeypatch.setenv("WGPU_TEX_MAX_MEMORY", "8M")
    big = tmp_path / "big.png"
    assert cli.main(["render", "carve", "--size", "1024", "-o", str(big)]) == 0
    assert "16 tiles of up to 256x256" in capsys.readouterr().out
    assert iio.imread(big).shape == (1024, 1024, 4)
    # what cannot tile is refused as one pass is
    assert cli.main(["render", "carve", "--size", "1024", "-o", str(tmp_path / "b.jpg")]) != 0
    assert "8.0 MiB" in capsys.readouterr().err
    assert not (tmp_path / "b.jpg").exists()
    monkeypatch.delenv("WGPU_TEX_MAX_MEMORY")
    assert cli.main(["render", "carve", "--size", "128", "--tile-size", "64", "--depth",
                     str(tmp_path / "d.npy"), "-o", str(tmp_path / "d.png")]) != 0
    assert "--tile-size draws the colour image alone" in capsys.readouterr().err


@pytest.mark.gpu
def test_a_batch_job_tiles_as_render_does_and_only_where_it_writes(tmp_path, capsys, renderer,
                                                                    monkeypatch):
    from wgpu_tex.apps import batch
    one, tiled = _one_pass(tmp_path), tmp_path / "tiled.png"
    (tmp_path / "jobs.csv").write_text(
        "technique,size,rotate,tile-size,output\n"
        f"carve,192x128,\"10,20,0\",64,{tiled}\n"
        f"carve,1024,,,{tmp_path / 'big.png'}\n")
    monkeypatch.setenv("WGPU_TEX_MAX_MEMORY", "8M")     # 1024^2 in one pass: ~50 MB
    assert cli.main(["batch", str(tmp_path / "jobs.csv")]) == 0
    _assert_the_same_but_for_edge_samples(one, tiled)
    assert iio.imread(tmp_path / "big.png").shape == (1024, 1024, 4)
    # a driver that writes the images itself cannot take a tiled one back: refused, named
    job = batch.Job(1, ["carve", "--size", "1024", "-o", str(tmp_path / "sent.png")], "row 1")
    for res in (batch.run_job(job, write=False), batch._driver_checks(job)):
        assert res.status == "failed" and "drawn in tiles" in res.error
    assert not (tmp_path / "sent.png").exists()
    # the largest side drawn in tiles
    assert cli.main(["render", "carve", "--size", "70000", "-o", str(tmp_path / "h.png")]) == 2
    assert "65536 pixels a side" in capsys.readouterr().err
