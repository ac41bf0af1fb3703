"""Every image with its camera (``--camera``, ``outputs=("camera",)``, ``batch
--transforms``): depth reprojected with K and the pose lands on the model as stored in
its file, whatever --rotate, --up, --view, --look-at or the framing did; the normals
agree with the pose; transforms.json holds the same cameras, in the layout nerfstudio and
instant-ngp read, with file paths that resolve."""
import json
import os

import numpy as np
import pytest

import wgpu_tex
from wgpu_tex.apps.cli import main
from wgpu_tex.scene.poses import CV_FROM_GL, camera_of, transforms
from wgpu_tex.scene.procedural import icosphere, torus_knot_mesh

pytestmark = pytest.mark.gpu

SIZE = "64"
CENTRE, SCALE = np.array([10.0, -5.0, 2.0]), 3.0      # the files' models: not centred, not unit
VIEWS = {
    "rotate": ["--rotate", "20,30,10"],
    "orbit": ["--view", "40,25"],
    "look-at": ["--look-at", "9,4,12", "0.6,-0.3,0.3", "0,1,0.2"],     # for a model of size 3
    "up-z": ["--up", "z", "--view", "-60,10"],
    "box-fit": ["--fit", "box", "--rotate", "0,70,0", "--view", "-20,-35", "--zoom", "1.3"],
}


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Model files whose own frame is not the centred one: the unit sphere, the knot and
    a 2 x 1 x 0.5 box, each scaled by 3 and moved to (10, -5, 2)."""
    trimesh = pytest.importorskip("trimesh")
    d = tmp_path_factory.mktemp("models")
    pos, tri = icosphere(4)
    trimesh.Trimesh(np.asarray(pos) * SCALE + CENTRE, tri, process=False).export(d / "sphere.ply")
    pos, tri = torus_knot_mesh()
    trimesh.Trimesh(np.asarray(pos) * SCALE + CENTRE, tri, process=False).export(d / "knot.ply")
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    box.apply_scale(SCALE)
    box.apply_translation(CENTRE)
    box.export(d / "box.ply")
    return d


def at_scale(flags, s):
    """``flags`` with --look-at's eye and target (given for a model of size 3) for a model
    of size ``s``."""
    if "--look-at" not in flags:
        return flags
    k = flags.index("--look-at")
    scaled = [",".join(repr(float(x) * s / SCALE) for x in f.split(",")) for f in flags[k + 1:k + 3]]
    return flags[:k + 1] + scaled + flags[k + 3:]


def render(tmp_path, model, flags, normals=False, tech="carve"):
    """Render through the command line with --depth and --camera (and --normals):
    (camera dict, depth, normals or None)."""
    extra = ["--normals", str(tmp_path / "n.npy")] if normals else []
    assert main(["-q", "render", tech, "--model", str(model), "--size", SIZE, "-o",
                 str(tmp_path / "x.png"), "--depth", str(tmp_path / "d.npy"),
                 "--camera", str(tmp_path / "c.json"), *extra, *flags]) == 0
    cam = json.loads((tmp_path / "c.json").read_text())
    return (cam, np.load(tmp_path / "d.npy"),
            np.load(tmp_path / "n.npy") if normals else None)


def reproject(cam, depth):
    """Every covered pixel centre (i + 0.5, j + 0.5) back to the model file's frame with
    K (or the orthographic scale), its depth and world_to_camera: (points (N, 3),
    (rows, columns), camera-space z, pixel footprint at that depth)."""
    j, i = np.nonzero(np.isfinite(depth))
    z = depth[j, i].astype(np.float64)
    u, v = i + 0.5, j + 0.5
    if cam["projection"] == "perspective":
        K = np.array(cam["K"])
        x, y = (u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z
        footprint = z / K[1, 1]
    else:
        s = cam["ortho_scale"]
        x, y = (u - cam["cx"]) / s, (v - cam["cy"]) / s
        footprint = np.full_like(z, 1.0 / s)
    cam_pts = np.stack([x, y, z, np.ones_like(z)], axis=1)
    pts = cam_pts @ np.linalg.inv(np.array(cam["world_to_camera"])).T
    return pts[:, :3], (j, i), z, footprint


def sphere_sagitta(level=4):
    """How far inside the unit sphere its icosphere's facets reach: 1 - the smallest
    distance of a facet's plane from the centre."""
    pos, tri = icosphere(level)
    a, b, c = (np.asarray(pos, np.float64)[tri[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return 1.0 - np.abs(np.einsum("ij,ij->i", n, a)).min()


# a pixel centre at a silhouette can read the surface just past a triangle's edge (the
# rasteriser snaps vertices to 1/256 pixel): allow 1 % of the pixel's footprint
PIXEL_TOL = 0.01


@pytest.mark.parametrize("view", [*VIEWS, "ortho"])
@pytest.mark.parametrize("which", ["builtin", "file"])
def test_sphere_depth_reprojects_onto_the_sphere_and_normals_agree(tmp_path, models, view,
                                                                   which):
    flags = VIEWS.get(view, ["--projection", "ortho", "--view", "10,70"])
    model = "builtin:sphere" if which == "builtin" else models / "sphere.ply"
    centre, radius = (np.zeros(3), 1.0) if which == "builtin" else (CENTRE, SCALE)
    cam, depth, normals = render(tmp_path, model, at_scale(flags, radius), normals=True)
    p, (j, i), z, foot = reproject(cam, depth)
    assert len(p) > 500
    r = np.linalg.norm(p - centre, axis=1)
    err = r - radius
    bound = sphere_sagitta() * radius + PIXEL_TOL * foot
    assert np.all(err < PIXEL_TOL * foot) and np.all(err > -bound), \
        f"{view}: | |p - c| - r | up to {np.abs(err).max():.3g}"
    # camera-space normals (OpenGL eye axes) turned back to the model frame by the pose:
    # the sphere's own normal at the reprojected point (vertex normals interpolated)
    n_gl = normals[j, i].astype(np.float64)
    R_cv = np.array(cam["world_to_camera"])[:3, :3]
    n_model = (n_gl * np.diag(CV_FROM_GL)[:3]) @ R_cv          # R_cv^T (flip @ n_gl)
    n_model /= np.linalg.norm(n_model, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", n_model, (p - centre) / r[:, None])
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 2.0


def surface_distance(mesh, pts, reach):
    """Each point's distance to ``mesh`` (a trimesh), looked for within ``reach``
    (inf beyond): the triangles whose boxes come that near, then the exact distance."""
    import trimesh
    tree = mesh.triangles_tree
    out = np.full(len(pts), np.inf)
    for k, q in enumerate(pts):
        near = list(tree.intersection(np.concatenate([q - reach, q + reach])))
        if near:
            c = trimesh.triangles.closest_point(mesh.triangles[near],
                                                np.repeat(q[None], len(near), axis=0))
            out[k] = np.linalg.norm(c - q, axis=1).min()
    return out


def box_distance(p, lo, hi):
    """|signed distance| of points to the surface of the box [lo, hi]."""
    outside = np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)
    inside = np.minimum(p - lo, hi - p).min(axis=1)
    return np.where(outside > 0, outside, np.abs(inside))


@pytest.mark.parametrize("view", list(VIEWS))
def test_box_depth_reprojects_onto_its_faces_in_the_files_frame(tmp_path, models, view):
    cam, depth, _ = render(tmp_path, models / "box.ply", VIEWS[view])
    p, _, _, foot = reproject(cam, depth)
    half = SCALE * np.array([1.0, 0.5, 0.25])
    d = box_distance(p, CENTRE - half, CENTRE + half)
    assert len(p) > 100
    assert np.all(d < PIXEL_TOL * foot), f"{view}: {d.max():.3g} off the box"
    # the view is not trivial: the points lie on more than one face
    faces = {(k, s) for q in p for k in range(3) for s in (-1, 1)
             if abs(q[k] - (CENTRE[k] + s * half[k])) < 1e-3}
    assert len(faces) >= 2


@pytest.mark.parametrize("view", ["rotate", "look-at", "up-z"])
def test_knot_depth_reprojects_onto_the_mesh_in_the_files_frame(tmp_path, models, view):
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.load(models / "knot.ply", process=False)
    cam, depth, _ = render(tmp_path, models / "knot.ply", VIEWS[view])
    p, _, _, foot = reproject(cam, depth)
    assert len(p) > 100
    d = surface_distance(mesh, p, 0.05)
    assert np.all(d < PIXEL_TOL * foot), f"{view}: {d.max():.3g} off the knot"


def test_camera_file_layout_and_conventions(tmp_path, models):
    cam, depth, _ = render(tmp_path, models / "box.ply", VIEWS["look-at"])
    assert cam["width"] == cam["height"] == 64 and cam["projection"] == "perspective"
    K = np.array(cam["K"])
    assert K[0, 2] == K[1, 2] == 32.0 and K[0, 0] == pytest.approx(32 / np.tan(np.radians(20)))
    w2c, c2w = np.array(cam["world_to_camera"]), np.array(cam["camera_to_world_gl"])
    M, V = np.array(cam["model_to_world"]), np.array(cam["view"])
    assert np.allclose(CV_FROM_GL @ w2c @ c2w, np.eye(4), atol=1e-9)     # the same pose
    assert np.allclose(V @ M, CV_FROM_GL @ w2c)
    assert np.allclose(w2c[:3, :3] @ w2c[:3, :3].T, np.eye(3), atol=1e-9)   # rigid
    # the look-at eye, given in the centred world, is the camera centre in the file's frame
    eye = c2w[:3, 3]
    assert np.allclose(eye, np.array([9.0, 4.0, 12.0]) + CENTRE, atol=1e-9)
    # the renderer centres the model, and a look-at puts its target at the origin
    assert np.allclose(M @ [*(CENTRE + [0.6, -0.3, 0.3]), 1.0], [0, 0, 0, 1], atol=1e-9)
    finite = depth[np.isfinite(depth)]
    assert cam["near"] <= finite.min() and finite.max() <= cam["far"]


def test_the_image_is_the_same_with_or_without_camera(tmp_path):
    from wgpu_tex.io import load_image
    flags = ["-q", "render", "carve", "--size", "32", "--view", "30,10"]
    assert main([*flags, "-o", str(tmp_path / "a.png")]) == 0
    assert main([*flags, "-o", str(tmp_path / "b.png"), "--camera", str(tmp_path / "b.json")]) == 0
    assert np.array_equal(load_image(tmp_path / "a.png"), load_image(tmp_path / "b.png"))


def test_api_camera_output_matches_the_cli_and_needs_no_render(tmp_path, renderer):
    got = wgpu_tex.render("carve", "builtin:sphere", size=48, msaa=1, rotate=(10, 20, 0),
                          camera={"view": (30, 15)}, outputs=("color", "depth", "camera"),
                          renderer=renderer)
    assert set(got) == {"color", "depth", "camera"}
    assert main(["-q", "render", "carve", "--model", "builtin:sphere", "--size", "48",
                 "--msaa", "1", "--rotate", "10,20,0", "--view", "30,15", "-o",
                 str(tmp_path / "x.png"), "--camera", str(tmp_path / "c.json")]) == 0
    assert got.camera == json.loads((tmp_path / "c.json").read_text())
    p, *_ = reproject(got.camera, got.depth)
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 2e-3

    class NoRender:
        def __getattr__(self, name):
            raise AssertionError(f"camera alone rendered ({name})")
    alone = wgpu_tex.render("carve", "builtin:sphere", size=48, msaa=1, rotate=(10, 20, 0),
                            camera={"view": (30, 15)}, outputs=("camera",), renderer=NoRender())
    assert alone == {"camera": got.camera}
    scene = wgpu_tex.make_scene([wgpu_tex.make_object("carve", "builtin:sphere",
                                                      rotate=(10, 20, 0))],
                                size=48, msaa=1, camera={"view": (30, 15)})
    assert camera_of(scene) == got.camera


@pytest.mark.parametrize("flags, word", [
    (["--depth", "{d}/d.png", "--camera", "{d}/d.png.json"], "same file"),
    (["--camera", "{d}/c.txt"], "--camera"),
])
def test_camera_paths_are_checked_like_the_other_outputs(tmp_path, capsys, flags, word):
    flags = [f.format(d=tmp_path) for f in flags]
    assert main(["render", "carve", "--size", "16", "-o", str(tmp_path / "x.png"), *flags]) != 0
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())             # nothing written


def test_camera_is_written_with_the_others_all_or_nothing(tmp_path, monkeypatch):
    from wgpu_tex.apps import outputs
    real = outputs._npy

    def failing(tmp, arr):
        real(tmp, arr)
        raise OSError("disk full")
    monkeypatch.setattr(outputs, "_npy", failing)
    assert main(["-q", "render", "carve", "--size", "16", "-o", str(tmp_path / "x.png"),
                 "--depth", str(tmp_path / "d.npy"), "--camera", str(tmp_path / "c.json")]) != 0
    assert not list(tmp_path.iterdir())             # no camera, no temporary either


# -- batch --------------------------------------------------------------------------------
def test_batch_camera_column_and_transforms_json(tmp_path, models):
    views = ["0,10", "90,10", "180,-20", "270,40"]
    rows = [{"technique": "carve", "model": str(models / "sphere.ply"), "size": SIZE,
             "view": v, "output": f"img/{k}.png", "depth": f"depth/{k}.npy",
             "camera": f"cams/{k}.json"} for k, v in enumerate(views)]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out" / "transforms.json"
    assert main(["-q", "batch", str(tmp_path / "rows.jsonl"),
                 "--transforms", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["camera_model"] == "OPENCV" and (doc["w"], doc["h"]) == (64, 64)
    assert len(doc["frames"]) == 4
    for k, frame in enumerate(doc["frames"]):
        image = (out.parent / frame["file_path"]).resolve()
        assert image == (tmp_path / "img" / f"{k}.png").resolve() and image.is_file()
        cam = json.loads((tmp_path / "cams" / f"{k}.json").read_text())   # the camera column
        K = np.array(cam["K"])
        assert [doc[n] for n in ("fl_x", "fl_y", "cx", "cy")] == \
            [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
        assert frame["transform_matrix"] == cam["camera_to_world_gl"]
        # the frame's OpenGL camera-to-world puts the depth on the sphere of the file
        depth = np.load(tmp_path / "depth" / f"{k}.npy")
        j, i = np.nonzero(np.isfinite(depth))
        z = depth[j, i].astype(np.float64)
        gl = np.stack([(i + 0.5 - doc["cx"]) / doc["fl_x"] * z,
                       -(j + 0.5 - doc["cy"]) / doc["fl_y"] * z, -z, np.ones_like(z)], 1)
        p = (gl @ np.array(frame["transform_matrix"]).T)[:, :3]
        assert len(p) > 1000
        assert np.abs(np.linalg.norm(p - CENTRE, axis=1) - SCALE).max() < 0.02
    eyes = np.array([np.array(f["transform_matrix"])[:3, 3] for f in doc["frames"]])
    assert len({tuple(np.round(e, 6)) for e in eyes}) == 4


def test_batch_views_shorthand_transforms_orbit_the_model(tmp_path, models):
    out = tmp_path / "transforms.json"
    assert main(["-q", "batch", "carve", "--models", str(models / "box.ply"), "--views", "4",
                 "--set", "size=32", "-o", str(tmp_path / "v{view}.png"),
                 "--transforms", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert [f["file_path"] for f in doc["frames"]] == [f"v{k}.png" for k in range(4)]
    c2w = np.array([f["transform_matrix"] for f in doc["frames"]])
    eyes = c2w[:, :3, 3]
    dist = np.linalg.norm(eyes - CENTRE, axis=1)      # turns about the model's centre
    assert np.ptp(dist) < 1e-6 * dist[0]
    assert np.allclose(eyes[:, 1], eyes[0, 1])          # about y: the height stays
    assert np.linalg.norm(eyes[0] - eyes[2]) == pytest.approx(2 * dist[0], rel=1e-6)
    # a rerun skips every image and writes the same transforms.json
    out.unlink()
    assert main(["-q", "batch", "carve", "--models", str(models / "box.ply"), "--views", "4",
                 "--set", "size=32", "-o", str(tmp_path / "v{view}.png"),
                 "--transforms", str(out)]) == 0
    assert json.loads(out.read_text()) == doc


@pytest.mark.parametrize("second, word", [({"model": "builtin:knot"}, "model"),
                                          ({"size": "48"}, "size")])
def test_transforms_refuses_rows_of_two_models_or_sizes(tmp_path, capsys, second, word):
    rows = [{"technique": "carve", "model": "builtin:sphere", "size": "32", "output": "a.png"},
            {"technique": "carve", "model": "builtin:sphere", "size": "32", "output": "b.png",
             **second}]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["batch", str(tmp_path / "rows.jsonl"), "--transforms",
                 str(tmp_path / "t.json")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"another {word}" in err[0], err
    assert sorted(os.listdir(tmp_path)) == ["rows.jsonl"]     # nothing rendered


def test_transforms_refuses_ortho_and_mixed_intrinsics():
    base = {"width": 8, "height": 8, "projection": "perspective",
            "K": [[10.0, 0, 4.0], [0, 10.0, 4.0], [0, 0, 1]], "camera_to_world_gl": np.eye(4).tolist()}
    assert transforms([("a.png", base)], ".")["fl_x"] == 10.0
    other = {**base, "K": [[11.0, 0, 4.0], [0, 11.0, 4.0], [0, 0, 1]]}
    with pytest.raises(wgpu_tex.errors.BadInputError, match="intrinsics"):
        transforms([("a.png", base), ("b.png", other)], ".")
    with pytest.raises(wgpu_tex.errors.BadInputError, match="ortho"):
        transforms([("a.png", {**base, "projection": "ortho"})], ".")
