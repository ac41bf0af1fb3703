"""Issue 30, part 1: --up (and auto), --front, --fit box, negative values without '=',
batch orbits and turntables about the up axis."""
import json
import subprocess
import sys

import numpy as np
import pytest

import orient_meshes as gen
from wgpu_tex.api import make_object, render
from wgpu_tex.scene.camera import rotation_matrix
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.orient import AXES, choose_up

UPS = ("+x", "-x", "+y", "-y", "+z", "-z")
FRONT = {"+y": "+z", "-y": "+z", "+x": "+z", "-x": "+z", "+z": "-y", "-z": "+y"}


# -- the up turn ---------------------------------------------------------------------------
@pytest.mark.parametrize("up", UPS)
def test_up_maps_the_axis_to_y_and_the_front_to_the_camera(up):
    obj = make_object("carve", "builtin:tetrahedron", up=up)
    R = rotation_matrix(*obj.rotation)
    assert np.allclose(R @ AXES[up], (0, 1, 0), atol=1e-12)
    assert np.allclose(R @ AXES[FRONT[up]], (0, 0, 1), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    # --rotate comes after the up turn: about the world's (the model's up) y
    turned = rotation_matrix(*make_object("carve", "builtin:tetrahedron", up=up,
                                          rotate=(0, 90, 0)).rotation)
    assert np.allclose(turned @ AXES[up], (0, 1, 0), atol=1e-9)
    assert np.allclose(turned @ AXES[FRONT[up]], (1, 0, 0), atol=1e-9)


def test_front_turns_the_given_axis_to_the_camera():
    R = rotation_matrix(*make_object("carve", "builtin:tetrahedron", up="z",
                                     front="x").rotation)
    assert np.allclose(R @ (0, 0, 1), (0, 1, 0)) and np.allclose(R @ (1, 0, 0), (0, 0, 1))
    with pytest.raises(Exception, match="perpendicular"):
        make_object("carve", "builtin:tetrahedron", up="z", front="-z")


def _marker_mesh(axis):
    """A thin rod along ``axis`` with a big cube at its + end (the marker)."""
    import trimesh
    a = np.asarray(AXES[axis], float)
    rod = trimesh.creation.box(extents=np.where(a != 0, 2.0, 0.1))
    cube = trimesh.creation.box(extents=(0.6, 0.6, 0.6))
    cube.vertices = cube.vertices + 0.7 * a
    m = trimesh.util.concatenate([rod, cube])
    return m.vertices, m.faces


def _marker_offset(cov):
    """(right, up) of the coverage's centroid from the image centre, pixels."""
    cov = cov.reshape(cov.shape[0], cov.shape[1])
    rows, cols = np.nonzero(cov > 0.5)
    return cols.mean() + 0.5 - cov.shape[1] / 2, cov.shape[0] / 2 - (rows.mean() + 0.5)


@pytest.mark.parametrize("up", UPS)
def test_the_marker_at_plus_up_is_at_the_top_of_the_image(up, renderer):
    cov = render("carve", _marker_mesh(up), up=up, size=64, outputs=("coverage",),
                 renderer=renderer).coverage
    right, upward = _marker_offset(cov)
    assert upward > 6 and upward > 3 * abs(right), (right, upward)
    if up != "+y":      # without --up (y-up) the marker is elsewhere
        cov0 = render("carve", _marker_mesh(up), size=64, outputs=("coverage",),
                      renderer=renderer).coverage
        right0, upward0 = _marker_offset(cov0)
        assert not upward0 > 6, (right0, upward0)


def test_up_z_is_the_old_rotate_fix(renderer):
    a = render("carve", gen.horse(), up="z", size=48, renderer=renderer)
    b = render("carve", gen.horse(), rotate=(-90, 0, 0), size=48, renderer=renderer)
    assert np.array_equal(a, b)


# -- up auto -------------------------------------------------------------------------------
def _bunny_z_up(shared_data):
    import trimesh
    bun = trimesh.load(shared_data / "models" / "bun_zipper_res3.ply")
    return bun.vertices @ gen.Y_TO_Z.T, bun.faces


CASES = {"horse (flat hooves)": (lambda: gen.horse(), "+z"),
         "horse (rounded hooves)": (lambda: gen.horse("round"), "+z"),
         "bust": (gen.bust, "+z"),
         "vase": (gen.vase, "+z"),
         "vase, mouth wider than its foot": (lambda: gen.vase(0.45), "+z"),
         "vase upside down": (lambda: (gen.vase()[0] * [1, 1, -1], gen.vase()[1]), "-z"),
         "horse turned y-up": (lambda: (gen.horse()[0] @ gen.Y_TO_Z, gen.horse()[1]), "+y")}


@pytest.mark.parametrize("name", CASES)
def test_auto_picks_the_known_up(name, capsys):
    make, want = CASES[name]
    obj = make_object("carve", make(), up="auto")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"wgpu-tex: up auto: {want} (") \
        and "rests on its" in err[0], err
    R = rotation_matrix(*obj.rotation)
    assert np.allclose(R @ AXES[want], (0, 1, 0), atol=1e-12)


def test_auto_on_the_bunny(shared_data, capsys):
    import trimesh
    bun = trimesh.load(shared_data / "models" / "bun_zipper_res3.ply")
    assert choose_up(Mesh(bun.vertices, bun.faces))[0] == "+y"
    assert choose_up(Mesh(*_bunny_z_up(shared_data)))[0] == "+z"
    make_object("carve", str(shared_data / "models" / "bun_zipper_res3.ply"), up="auto")
    assert "up auto: +y (the model rests on its -y side" in capsys.readouterr().err


def test_auto_keeps_y_without_a_clear_base_and_for_gltf(capsys):
    from wgpu_tex.api import builtin_mesh
    for name in ("knot", "sphere", "crate"):
        axis, why = choose_up(builtin_mesh(name))
        assert axis == "+y" and "kept the default" in why, (name, why)
    axis, why = choose_up(Mesh(*gen.bust()), "statue.glb")     # the format decides
    assert axis == "+y" and "glTF" in why
    assert choose_up(Mesh(*gen.bust()), "statue.obj")[0] == "+z"


def test_default_is_y_never_auto():
    obj = make_object("carve", gen.horse())
    assert obj.rotation == (0.0, 0.0, 0.0) and obj.pre_rotation is None


# -- --fit box ----------------------------------------------------------------------------
def _long_box():
    import trimesh
    m = trimesh.creation.box(extents=(4.0, 1.0, 1.0))
    return m.vertices, m.faces


def _width(cov):
    """The widest row of the coverage, pixels (its sum: edge pixels count partly)."""
    return float(cov.reshape(cov.shape[0], cov.shape[1]).sum(axis=1).max())


@pytest.mark.parametrize("size", [(128, 128), (128, 64)])
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_fit_box_fills_the_frame_on_the_long_side(projection, size, renderer):
    W = size[0]
    got = {fit: render("carve", _long_box(), size=size, fit=fit, projection=projection,
                       outputs=("coverage",), renderer=renderer).coverage
           for fit in ("box", "sphere")}
    width = _width(got["box"])
    assert abs(width - W / 1.05) <= 2.0, width          # the margin: 5 % of the half-width
    assert width > _width(got["sphere"]) + 4
    if size[1] < size[0]:                               # the sphere fits the height
        assert width > 1.5 * _width(got["sphere"])


def test_fit_box_reference_camera_is_the_renderers():
    from wgpu_tex.api import make_scene
    from wgpu_tex.scene.view import frame_view
    from wgpu_tex.truth import reference
    obj = make_object("carve", _long_box())
    box, sphere = (make_scene([obj], size=(96, 48), fit=f) for f in ("box", "sphere"))
    cam = reference.camera_for(box, None, "carve")
    assert cam == frame_view(box).camera
    assert cam.distance < 0.8 * frame_view(sphere).camera.distance


def test_fit_box_turntable_keeps_one_camera(renderer):
    from wgpu_tex.api import make_scene
    from wgpu_tex.apps.turntable import render_turntable
    scene = make_scene([make_object("carve", _long_box())], size=48, fit="box")
    frames = render_turntable(scene, renderer, 4, progress=False)
    cov = [(f != f[0, 0]).any(-1) for f in frames]
    # frame 0 shows the long side, frame 1 (90 degrees) its end: narrower, not re-zoomed
    assert cov[1].sum(axis=0).astype(bool).sum() < 0.6 * cov[0].sum(axis=0).astype(bool).sum()
    assert scene.camera is None


# -- negative values without '=' -----------------------------------------------------------
NEGATIVE = [("--rotate", ["-90,0,0"]), ("--light-dir", ["-1,1,1"]), ("--view", ["-30,10"]),
            ("--cut", ["-1,0,0,0"]), ("--look-at", ["-3,0,-1", "0,0,0", "0,1,0"]),
            ("--up", ["-z"]), ("--front", ["-x"]), ("--rotate", ["-1e1,-.5,2"])]


HEADS = {"render": ["render", "carve", "-o", "x.png"],
         "scene": ["scene", "-o", "x.png"],
         "turntable": ["turntable", "carve", "-o", "x.gif"], "view": ["view", "carve"]}
HAS = {"render": None, "scene": ("--rotate", "--light-dir", "--view", "--look-at", "--up",
                                 "--front"),
       "turntable": ("--rotate", "--cut", "--up", "--front"),
       "view": ("--rotate", "--cut", "--up", "--front")}


@pytest.mark.parametrize("command,opt,values",
                         [(c, o, v) for c in HEADS for o, v in NEGATIVE
                          if HAS[c] is None or o in HAS[c]])
def test_negative_values_parse_without_equals(command, opt, values):
    from wgpu_tex.apps.cli import build_parser
    p = build_parser()
    tail = ["carve"] if command == "scene" else []
    spaced = p.parse_args(HEADS[command] + [opt, *values] + tail)
    joined = p.parse_args(HEADS[command] + ([f"{opt}={values[0]}"] if len(values) == 1
                                            else [opt, *values]) + tail)
    assert vars(spaced) == vars(joined)
    assert getattr(spaced, opt[2:].replace("-", "_")) is not None


def test_without_the_fix_argparse_refuses():
    """The test above can fail: argparse's own rule reads -90,0,0 as an option."""
    import argparse
    p = argparse.ArgumentParser()
    p.add_argument("--rotate")
    with pytest.raises(SystemExit):
        p.parse_args(["--rotate", "-90,0,0"])


def test_negative_values_in_scene_and_batch_rows():
    from wgpu_tex.apps.batch import parse_job, row_to_argv
    from wgpu_tex.apps.cli import build_parser
    p = build_parser()
    a = p.parse_args(["scene", "carve", "-o", "x.png", "--rotate", "-90,0,0", "--up", "-z"])
    assert a.rotate == (-90.0, 0.0, 0.0) and a.up == "-z"
    args = parse_job(["carve", "-o", "a.png", "--rotate", "-90,0,0", "--look-at", "-3,0,0",
                      "0,0,0", "0,1,0", "--up", "-z"])
    assert args.rotate == (-90.0, 0.0, 0.0) and args.look_at[0] == (-3.0, 0.0, 0.0)
    row = parse_job(row_to_argv({"technique": "carve", "output": "a.png",
                                 "look_at": "-3,0,0 0,0,0 0,1,0", "up": "z"}))
    assert row.look_at[0] == (-3.0, 0.0, 0.0) and row.up == "+z"


def test_bad_up_is_one_line(capsys):
    from wgpu_tex.apps.cli import main
    assert main(["render", "carve", "-o", "x.png", "--up", "w"]) == 2
    assert "--up" in capsys.readouterr().err


# -- batch orbits about the up axis --------------------------------------------------------
def test_batch_views_of_a_z_up_model_turn_about_its_z(tmp_path):
    import trimesh
    from wgpu_tex.io import load_image
    v, f = gen.horse()
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "horse.ply")
    for k in range(4):      # the model turned about its own z by 90 k degrees
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)
        trimesh.Trimesh(v @ Rz.T, f, process=False).export(tmp_path / f"turned{k}.ply")
    # mirror: its picture depends on the world normals only, not on model coordinates
    rows = [{"technique": "mirror", "model": "horse.ply", "up": "z", "views": 4,
             "size": 48, "output": "out/v{view}.png"}]
    rows += [{"technique": "mirror", "model": f"turned{k}.ply", "up": "z", "size": 48,
              "output": f"out/t{k}.png"} for k in range(4)]
    rows += [{"technique": "mirror", "model": "horse.ply", "size": 48, "rotate": r,
              "output": f"out/y{k}.png"} for k, r in enumerate(("0,90,0", "-90,0,90"))]
    (tmp_path / "m.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", "m.jsonl"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    views = [load_image(tmp_path / f"out/v{k}.png").astype(int) for k in range(4)]
    turned = [load_image(tmp_path / f"out/t{k}.png").astype(int) for k in range(4)]
    for k in range(4):
        diff = np.abs(views[k] - turned[k])
        assert (diff > 8).mean() < 0.01, (k, (diff > 8).mean())
        if k:
            assert (np.abs(views[k] - views[0]) > 8).mean() > 0.05     # it does turn
    # turning about the wrong axis (the world y without --up, or the view axis z) differs
    for k in range(2):
        wrong = load_image(tmp_path / f"out/y{k}.png").astype(int)
        assert (np.abs(views[1] - wrong) > 8).mean() > 0.05
