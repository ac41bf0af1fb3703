"""export-cut: the exact CPU cut (manifold3d) is closed, lies on the kept side, has the
right volume and cap, carries the uncut model's solid texture coordinates, and is written
as OBJ with 'vt u v w'; open meshes and empty cuts are refused."""
import os

import numpy as np
import pytest

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.geometry import face_normals, signed_volume
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.techniques.carve import boundary_edges

from helpers import cube_mesh


@pytest.fixture
def manifold():
    """manifold3d (the test extra installs it; in CI it must be there)."""
    from helpers import need_module
    return need_module("manifold3d", "pip install -e .[test]")


def test_cube_cut_through_its_centre_is_a_closed_half_with_a_unit_box_tc(manifold):
    from wgpu_tex.apps.export_cut import cut_mesh
    cut, tc = cut_mesh(cube_mesh(), [(1.0, 0.0, 0.0, 0.0)])
    assert boundary_edges(cut.triangles) == 0
    assert np.isclose(signed_volume(cut.positions, cut.triangles), 4.0)   # half of 2^3
    assert cut.positions[:, 0].max() <= 1e-12 and np.isclose(cut.positions[:, 0].min(), -1.0)
    fn = face_normals(cut.positions, cut.triangles)
    area = np.linalg.norm(fn, axis=1) / 2
    on_cap = np.all(np.isclose(cut.positions[cut.triangles][:, :, 0], 0.0), axis=1)
    assert np.isclose(area[on_cap].sum(), 4.0)                            # the 2 x 2 cap
    assert np.all(fn[on_cap][:, 0] > 0)                                   # facing +x, out
    assert np.allclose(tc, (cut.positions + 1.0) / 2.0)                   # the uncut box's
    assert np.allclose(tc[np.isclose(cut.positions[:, 0], 0.0)][:, 0], 0.5)


def test_obj_carries_the_solid_texture_coordinates(manifold, tmp_path):
    import trimesh
    from wgpu_tex.apps import cli
    out = tmp_path / "half.obj"
    model = tmp_path / "cube.obj"
    cube = cube_mesh(1.0, center=(3.0, 0.0, 0.0))
    trimesh.Trimesh(cube.positions, cube.triangles, process=False).export(model)
    assert cli.main(["export-cut", "--model", str(model), "--cut", "1,0,0,3.5",
                     "--cut", "0,2,0,0", "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    v = np.array([list(map(float, ln.split()[1:])) for ln in lines if ln.startswith("v ")])
    vt = np.array([list(map(float, ln.split()[1:])) for ln in lines if ln.startswith("vt ")])
    faces = [ln for ln in lines if ln.startswith("f ")]
    assert v.shape == vt.shape and vt.shape[1] == 3 and faces
    assert np.all(v[:, 0] <= 3.5 + 1e-9) and np.all(v[:, 1] <= 1e-9)
    assert np.allclose(vt, (v - [2.0, -1.0, -1.0]) / 2.0, atol=1e-8)      # uncut box [2, 4] x ...
    loaded = trimesh.load(out, process=False, force="mesh")
    assert np.isclose(loaded.volume, 1.5 * 1.0 * 2.0)                     # x in [2, 3.5], y in [-1, 0]


def test_open_meshes_and_empty_cuts_are_refused(manifold, tmp_path):
    from wgpu_tex.apps.export_cut import cut_mesh
    m = cube_mesh()
    with pytest.raises(BadInputError, match=r"not closed \(4 boundary edges\)"):
        cut_mesh(Mesh(m.positions, m.triangles[2:], name="open"), [(1.0, 0.0, 0.0, 0.0)])
    with pytest.raises(BadInputError, match="removes the whole model"):
        cut_mesh(m, [(1.0, 0.0, 0.0, -5.0)])


def test_split_vertices_are_merged_before_the_cut(manifold):
    """A cube with a vertex per face corner (as OBJ files with normals have) is closed."""
    from wgpu_tex.apps.export_cut import cut_mesh
    m = cube_mesh()
    tris = m.triangles
    split = Mesh(m.positions[tris.ravel()], np.arange(tris.size).reshape(-1, 3), name="split")
    cut, _ = cut_mesh(split, [(0.0, 0.0, 1.0, 0.5)])
    assert np.isclose(signed_volume(cut.positions, cut.triangles), 4.0 * 1.5)
