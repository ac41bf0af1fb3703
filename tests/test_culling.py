"""Back faces are culled only where none can show: a closed, consistently wound surface,
drawn by a technique that shows no back face on purpose, whose bounding sphere lies
wholly beyond the near plane; and culling them leaves the image as it was except at a
few occlusion-edge pixels."""
import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.api import builtin_mesh
from wgpu_tex.scene import geometry, view
from wgpu_tex.scene.mesh import Mesh


def test_closed_oriented_edges():
    sphere = builtin_mesh("sphere")
    assert geometry.is_closed_oriented(sphere.triangles)
    assert geometry.is_closed_oriented(builtin_mesh("knot").triangles)
    holed = sphere.triangles[1:]                          # one triangle missing: open
    assert geometry.is_closed(sphere.triangles) and not geometry.is_closed(holed)
    assert not geometry.is_closed_oriented(holed)
    flipped = sphere.triangles.copy()
    flipped[0] = flipped[0, [0, 2, 1]]                    # closed, one face wound the other way
    assert geometry.is_closed(flipped) and not geometry.is_closed_oriented(flipped)
    assert geometry.is_closed_oriented(sphere.triangles[:, [0, 2, 1]])   # all flipped: still
    assert not geometry.is_closed_oriented(np.zeros((0, 3), np.int64))
    assert not geometry.is_closed_oriented(np.array([[0, 0, 1]]))


def test_closed_outward_is_of_the_mesh_as_drawn():
    sphere = builtin_mesh("sphere")
    inside_out = Mesh(sphere.positions, sphere.triangles[:, [0, 2, 1]])
    assert geometry.closed_outward(sphere) and geometry.closed_outward(inside_out)  # reoriented
    mixed = sphere.triangles.copy()
    mixed[0] = mixed[0, [0, 2, 1]]
    assert not geometry.closed_outward(Mesh(sphere.positions, mixed))
    assert not geometry.closed_outward(Mesh(sphere.positions, sphere.triangles[1:]))


def _culls(obj, **scene_kw) -> bool:
    return view.frame_view(make_scene([obj], size=64, **scene_kw)).objects[0].cull_back_faces


def test_which_objects_are_culled(shared_data):
    from wgpu_tex.io import load_mesh
    assert _culls(make_object("torus"))
    assert not _culls(make_object("torus", radii=(1.0, 1.0)))       # the tube crosses the axis
    assert _culls(make_object("carve")) and _culls(make_object("mirror"))
    assert not _culls(make_object("carve", cuts=[(1.0, 0.0, 0.0, 0.0)]))   # the cap is a back face
    bunny = load_mesh(shared_data / "models" / "bunny.t")          # open at the bottom
    assert not geometry.closed_outward(bunny) and not _culls(make_object("carve", bunny))
    # the camera pushed into the object: the near plane clips it, its inside would show
    assert not _culls(make_object("torus"), zoom=20.0)
    assert _culls(make_object("torus"), zoom=1.5)


@pytest.fixture(scope="module")
def two_sided(gpu):
    from wgpu_tex.gpu.renderer import Renderer
    return Renderer(gpu, cull_back_faces=False)


@pytest.mark.parametrize("tech", ["torus", "carve", "mirror"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_culling_changes_only_occlusion_edge_pixels(renderer, two_sided, tech, msaa):
    scene = make_scene([make_object(tech, rotate=(30.0, 40.0, 10.0))], size=128, msaa=msaa)
    culled = renderer.render(scene)
    keys = [k for k in renderer._pipelines if k[0] == tech and k[-1] is True]
    assert keys, "the draw did not use a culling pipeline"
    plain = two_sided.render(scene)
    assert not any(k[-1] for k in two_sided._pipelines if k[0] == tech)
    diff = np.abs(culled.astype(int) - plain.astype(int)).max(-1)
    covered = (np.abs(plain.astype(int) - plain[0, 0].astype(int)).max(-1) > 0).sum()
    # culling the wrong side would change nearly every covered pixel
    assert covered > 3000 and (diff > 0).sum() <= 6, (tech, msaa, int((diff > 0).sum()))
