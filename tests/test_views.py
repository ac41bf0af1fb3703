"""Views people sample (``views`` sphere:N, hemisphere:N, random:N...): the directions
are spread as promised (unit, evenly over the sphere or its upper half; seeded draws
repeat and change with the seed; distances in range), the specs are checked before any
job runs, and each image's camera (``camera`` column, ``--transforms``) carries the
sampled pose: depth reprojected with it lands on the model in its file's frame."""
import json

import numpy as np
import pytest

from wgpu_tex.apps import view_sampling as vs
from wgpu_tex.apps.batch import MAX_VIEWS, Refusal, expand_views, view_spec
from wgpu_tex.apps.cli import main

from test_cameras import CENTRE, SCALE, PIXEL_TOL, box_distance, models, reproject  # noqa: F401


def angles(d):
    """Pairwise angles (degrees) of unit vectors, the diagonal excluded."""
    cos = np.clip(d @ d.T, -1, 1)
    a = np.degrees(np.arccos(cos))
    np.fill_diagonal(a, np.inf)
    return a


def covering_angle(d, hemisphere=False, probes=20000, seed=5):
    """The largest angle from a probe direction (uniform over the sphere or the upper
    half) to its nearest point of ``d``: how big a hole the set leaves."""
    p = vs.random_directions(probes, seed, hemisphere)
    return np.degrees(np.arccos(np.clip(p @ d.T, -1, 1).max(axis=1))).max()


@pytest.mark.parametrize("n", [8, 64, 500])
@pytest.mark.parametrize("hemisphere", [False, True])
def test_fibonacci_directions_are_unit_and_evenly_spread(n, hemisphere):
    d = vs.fibonacci_directions(n, hemisphere)
    assert d.shape == (n, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    area = (2 if hemisphere else 4) * np.pi
    spacing = np.degrees(np.sqrt(area / n))          # the side of each point's share
    a = angles(d)
    # no two points crowd together, and no hole is much wider than a point's share
    # (measured: 0.87-0.92 and 0.73-0.76 of it over the sphere, up to 1.01 over the half,
    # whose points keep off its rim)
    assert a.min() > 0.8 * spacing, (a.min(), spacing)
    assert covering_angle(d, hemisphere) < (1.1 if hemisphere else 0.85) * spacing
    if hemisphere:
        assert d[:, 1].min() > 0                     # all above the up plane
    else:                                            # as many above as below, balanced
        assert abs(np.sum(d[:, 1] > 0) - np.sum(d[:, 1] < 0)) <= 1
        assert np.linalg.norm(d.mean(axis=0)) < 0.05 + 1.0 / n
    # a random set of the same size crowds and leaves holes (the test tells them apart)
    if n >= 64:
        r = vs.random_directions(n, 1, hemisphere)
        assert angles(r).min() < 0.5 * spacing and covering_angle(r, hemisphere) > 1.3 * spacing


def test_random_views_repeat_with_their_seed_and_keep_to_the_range():
    a = vs.sample(vs.parse_views("random:50:seed=3:distance=2..4", MAX_VIEWS))
    b = vs.sample(vs.parse_views("random:50:seed=3:distance=2..4", MAX_VIEWS))
    c = vs.sample(vs.parse_views("random:50:seed=4:distance=2..4", MAX_VIEWS))
    assert a == b and a != c
    dist = np.array([float(v["distance"]) for v in a])
    assert dist.min() >= 2 and dist.max() <= 4 and np.ptp(dist) > 1   # spread over it
    el = np.array([float(v["view"].split(",")[1]) for v in a])
    assert el.min() < -20 and el.max() > 20                              # whole sphere
    half = vs.sample(vs.parse_views("random:50:seed=3:hemisphere", MAX_VIEWS))
    assert all(float(v["view"].split(",")[1]) >= 0 for v in half)
    assert all("distance" not in v for v in half)                        # framed
    # uniform over the sphere: heights uniform in [-1, 1] (a loose moment check)
    y = vs.random_directions(20000, 9)[:, 1]
    assert abs(y.mean()) < 0.02 and abs((y ** 2).mean() - 1 / 3) < 0.02


def test_orbit_angles_put_the_eye_along_each_direction():
    d = vs.fibonacci_directions(40)
    az, el = np.radians(vs.orbit_angles(d)).T
    eye = np.stack([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)], 1)
    assert np.allclose(eye, d, atol=1e-12)


@pytest.mark.parametrize("spec, word", [
    ("sphere:0", "from 1 to 100000"), ("hemisphere:100001", "from 1 to 100000"),
    ("random:5:seed=-1", "seed"), ("random:5:distance=3..1", "backwards"),
    ("sphere:5:distance=1..2", "range is for random"), ("sphere:5:seed=2", "options of random"),
    ("cube:5", "not a views spec"), ("turn:4:seed=1", "no options"),
    ("random:5:distance=0", "positive"), ("random:5:colour=red", "not understood"),
    ("random:5:seed=1:seed=2", "not understood"),
])
def test_bad_view_specs_are_refused_in_one_line(spec, word):
    with pytest.raises(Refusal, match=word):
        view_spec(spec)


def test_a_row_that_sets_its_own_camera_is_refused_with_sampled_views():
    with pytest.raises(Refusal, match="own view"):
        expand_views({"technique": "carve", "views": "sphere:3", "view": "10,20"}, 1)
    with pytest.raises(Refusal, match="own distance"):
        expand_views({"technique": "carve", "views": "random:3:distance=2..3",
                      "distance": "4"}, 1)
    with pytest.raises(Refusal, match="given twice"):
        expand_views({"technique": "carve", "views": "random:3:seed=1", "views_seed": 2}, 1)


def test_manifest_columns_equal_the_spec_options():
    row = {"technique": "carve", "output": "o/{view:02d}.png", "depth": "d/{view}.npy"}
    a = expand_views({**row, "views": "random:4:seed=7:distance=2..3"}, 1)
    b = expand_views({**row, "views": "random:4", "views_seed": "7",
                      "views_distance": "2..3"}, 1)
    assert a == b and len(a) == 4
    assert [r["output"] for r in a] == [f"o/{k:02d}.png" for k in range(4)]
    assert [r["depth"] for r in a] == [f"d/{k}.npy" for k in range(4)]   # templates too
    turns = expand_views({**row, "views": 3}, 1)
    assert [r.get("view") for r in turns] == [None] * 3 and "rotate" in turns[1]


def test_shorthand_refuses_a_bad_spec_before_rendering(tmp_path, capsys):
    assert main(["batch", "carve", "--views", "random:3:seed=x", "-o",
                 str(tmp_path / "{view}.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--views" in err[0] and "seed" in err[0], err
    assert not list(tmp_path.iterdir())


# -- the cameras carry the sampled poses (GPU) ---------------------------------------------
@pytest.mark.gpu
@pytest.mark.parametrize("spec", ["hemisphere:5", "random:4:seed=11:distance=9..14"])
def test_sampled_views_cameras_reproject_onto_the_box(tmp_path, models, spec):  # noqa: F811
    rows = [{"technique": "carve", "model": str(models / "box.ply"), "size": "48",
             "views": spec, "output": "img/{view}.png", "depth": "depth/{view}.npy",
             "camera": "cams/{view}.json"}]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "transforms.json"
    assert main(["-q", "batch", str(tmp_path / "rows.jsonl"), "--transforms", str(out)]) == 0
    doc = json.loads(out.read_text())
    parsed = vs.parse_views(spec, MAX_VIEWS)
    cells = vs.sample(parsed)
    assert len(doc["frames"]) == parsed.count
    half = SCALE * np.array([1.0, 0.5, 0.25])
    for k, frame in enumerate(doc["frames"]):
        cam = json.loads((tmp_path / "cams" / f"{k}.json").read_text())
        assert frame["transform_matrix"] == cam["camera_to_world_gl"]
        assert frame["file_path"] == f"img/{k}.png"
        p, _, _, foot = reproject(cam, np.load(tmp_path / "depth" / f"{k}.npy"))
        assert len(p) > 50
        d = box_distance(p, CENTRE - half, CENTRE + half)
        assert np.all(d < PIXEL_TOL * foot), f"view {k}: {d.max():.3g} off the box"
        # the eye sits along the sampled direction from the model's centre (no rotate,
        # no up turn: the file's axes are the world's), at the sampled distance
        eye = np.array(cam["camera_to_world_gl"])[:3, 3] - CENTRE
        az, el = np.radians([float(x) for x in cells[k]["view"].split(",")])
        want = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        assert np.allclose(eye / np.linalg.norm(eye), want, atol=1e-9)
        if parsed.kind == "hemisphere":
            assert eye[1] > 0
        if "distance" in cells[k]:
            assert np.linalg.norm(eye) == pytest.approx(float(cells[k]["distance"]), rel=1e-9)


@pytest.mark.gpu
def test_hemisphere_views_are_above_the_models_up_axis(tmp_path, models):  # noqa: F811
    """With ``up`` z, the hemisphere is the one above the model's z axis, in its file's
    frame: each eye's height along z is sin(elevation) of its distance."""
    rows = [{"technique": "carve", "model": str(models / "box.ply"), "size": "16",
             "up": "z", "views": "hemisphere:6", "output": "img/{view}.png",
             "camera": "cams/{view}.json"}]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["-q", "batch", str(tmp_path / "rows.jsonl")]) == 0
    cells = vs.sample(vs.parse_views("hemisphere:6", MAX_VIEWS))
    for k, cell in enumerate(cells):
        cam = json.loads((tmp_path / "cams" / f"{k}.json").read_text())
        eye = np.array(cam["camera_to_world_gl"])[:3, 3] - CENTRE
        el = np.radians(float(cell["view"].split(",")[1]))
        assert eye[2] > 0
        assert eye[2] == pytest.approx(np.sin(el) * np.linalg.norm(eye), rel=1e-9)
