"""Issue 30: ``turntable`` and ``view`` take the camera and light options ``render`` takes
(--fit, --view, --distance, --look-at, --radius, --light-dir, ...), negative values without
``=``, and they reach the scene: a one-frame turntable is the render of the same options."""
import numpy as np
import pytest

from wgpu_tex.apps import cli
from wgpu_tex.apps.options import scene_from_args

CAMERA = ["--fit", "box", "--view", "-30,20", "--light-dir", "-1,1,1", "--ambient", "0.3",
          "--up", "z"]


def _parse(*argv):
    return cli.build_parser().parse_args(list(argv))


@pytest.mark.parametrize("command", [["turntable", "carve", "-o", "t.gif"],
                                     ["view", "carve"], ["render", "carve", "-o", "r.png"]])
def test_the_camera_and_light_options_reach_the_scene(command):
    args = _parse(*command, *CAMERA)
    scene = scene_from_args(args, [])
    assert scene.fit == "box"
    assert scene.camera is not None and tuple(scene.camera.view) == (-30.0, 20.0)
    assert tuple(scene.light.direction) == (-1.0, 1.0, 1.0)
    assert scene.light.ambient == 0.3
    assert args.up == "+z" or args.up == "z"


@pytest.mark.gpu
def test_a_one_frame_turntable_is_the_render_of_the_same_options(renderer):
    from wgpu_tex.apps.options import objects_from_args
    from wgpu_tex.apps.turntable import render_turntable
    common = ["carve", "--size", "64", "--msaa", "1", "--model", "builtin:knot", *CAMERA]
    t = _parse("turntable", *common, "-o", "t.gif", "--frames", "1")
    r = _parse("render", *common, "-o", "r.png")
    frames = render_turntable(scene_from_args(t, objects_from_args(t, "carve")), renderer, 1,
                              progress=False)
    still = renderer.render(scene_from_args(r, objects_from_args(r, "carve")))[..., :3]
    assert np.array_equal(frames[0], still)
    plain = _parse("render", "carve", "--size", "64", "--msaa", "1", "--model",
                   "builtin:knot", "-o", "p.png")
    other = renderer.render(scene_from_args(plain, objects_from_args(plain, "carve")))[..., :3]
    assert not np.array_equal(other, still)       # the options changed the picture
