"""What a batch shares between jobs, and that sharing changes no image: one scene object per
distinct object turned to each job's rotation, one upload per mesh (the renderer's cache),
PNGs written by a thread while the next job renders; and a manifest's paths read from
its own folder."""
import gc
import json
import os

import numpy as np
import pytest

from test_batch import SIZE, reference, run_batch, write_csv
from wgpu_tex.apps import batch as B
from wgpu_tex.io import load_image, save_volume

pytestmark = pytest.mark.gpu


# -- the renderer's mesh cache ----------------------------------------------------------
def test_objects_sharing_a_mesh_upload_it_once(gpu):
    from wgpu_tex import make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    from wgpu_tex.scene.mesh import Mesh
    from wgpu_tex.scene.procedural import icosphere
    mesh = Mesh(*icosphere(2), name="ico")
    r = Renderer(gpu)
    first = r.render(make_scene([make_object("carve", mesh)], size=32, msaa=1))
    n_bytes, n_uploads = r.counters["bytes_uploaded"], r.counters["mesh_uploads"]
    assert n_uploads == 1
    # a new object of the same mesh: no geometry bytes; another technique drawing it
    again = r.render(make_scene([make_object("carve", mesh)], size=32, msaa=1))
    geometry = mesh.n_vertices * 24 + mesh.n_triangles * 12      # positions, normals, index
    assert 0 < r.counters["bytes_uploaded"] - n_bytes < geometry   # its uniforms only
    assert np.array_equal(first, again)
    mirror = r.render(make_scene([make_object("mirror", mesh)], size=32, msaa=1))
    assert r.counters["mesh_uploads"] == 1
    fresh = Renderer(gpu).render(make_scene([make_object("mirror", mesh)], size=32, msaa=1))
    assert np.array_equal(mirror, fresh)
    # the cache is keyed weakly by the mesh: it goes with the mesh
    del mesh
    gc.collect()
    assert len(r._meshes) == 0


def test_skip_unchanged_off_uploads_the_mesh_every_frame(gpu):
    from wgpu_tex import make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer(gpu, skip_unchanged=False)
    scene = make_scene([make_object("carve", "builtin:tetrahedron")], size=16, msaa=1)
    r.render(scene)
    r.render(scene)
    assert r.counters["mesh_uploads"] == 2


# -- one object per distinct object -----------------------------------------------------
@pytest.fixture
def vol(tmp_path):
    rng = np.random.default_rng(7)
    save_volume(tmp_path / "vol.rgb", rng.integers(0, 256, (8, 8, 8, 3), dtype=np.uint8))
    return tmp_path


def test_reused_objects_render_what_fresh_ones_do(vol, monkeypatch):
    """Rotations of one carve, one mirror and one torus (generated geometry, sized by the
    view) through the batch, interleaved, against single renders of each job."""
    monkeypatch.chdir(vol)
    jobs = [(t, opts + [f"--rotate={rot}"], f"{t}_{k}.png")
            for k, rot in enumerate(("0,0,0", "30,-40,0", "0,90,10"))
            for t, opts in (("carve", ["--volume", "vol.rgb"]), ("mirror", ["--no-light"]),
                            ("torus", ["--tiles", "2,1"]))]
    rows = [[tech, "--size", SIZE, "-o", f"out/{name}", *opts] for tech, opts, name in jobs]
    before = B._objects.copy()
    results = list(B.batch(rows))
    assert [r.status for r in results] == ["ok"] * 9
    assert len(B._objects) - len(set(B._objects) & set(before)) <= 3    # one per technique
    for tech, opts, name in jobs:
        assert np.array_equal(load_image(vol / "out" / name), reference(vol, tech, opts, name)), name


def test_warnings_of_a_reused_object_are_given_for_every_job(vol, monkeypatch, capfd):
    monkeypatch.chdir(vol)
    rows = [{"technique": "carve", "size": SIZE, "lookup": "normal", "rotate": f"0,{a},0",
             "output": f"w/{a}.png"} for a in (0, 50)]
    assert [r.status for r in B.batch(rows)] == ["ok", "ok"]
    err = capfd.readouterr().err
    assert err.count("--lookup has no effect with carve") == 2


def test_a_failed_write_fails_its_job_only(vol, monkeypatch):
    from wgpu_tex.apps import outputs
    monkeypatch.chdir(vol)
    real = outputs.save_all

    def save_all(args, rendered, save_image=None):
        if args.output.endswith("bad.png"):
            raise OSError(28, "No space left on device")
        return real(args, rendered, save_image)
    monkeypatch.setattr(outputs, "save_all", save_all)
    rows = [{"technique": "torus", "size": SIZE, "rotate": f"0,{a},0", "output": f"f/{n}.png"}
            for a, n in ((0, "a"), (20, "bad"), (40, "c"))]
    results = list(B.batch(rows))
    assert [(r.where, r.status) for r in results] == [("job 1", "ok"), ("job 2", "failed"),
                                                      ("job 3", "ok")]
    assert "No space left on device" in results[1].error
    assert sorted(p.name for p in (vol / "f").iterdir()) == ["a.png", "c.png"]


# -- a manifest's paths ------------------------------------------------------------------
def test_relative_to_reads_only_file_columns():
    row = {"technique": "carve", "model": "m/bunny.t", "volume": "/abs/v.rgb",
           "envmap": "builtin:hills", "output": "out/{model}.png", "rotate": "0,30,0",
           "lookup": "normal", "--float": "f.npy", "depth": "", "size": 32}
    got = B.relative_to(row, "/data/jobs")
    assert got == {**row, "model": "/data/jobs/m/bunny.t", "output": "/data/jobs/out/{model}.png",
                   "--float": "/data/jobs/f.npy"}
    assert B.relative_to(row, ".") == row
    assert B.relative_to({"model": "~/x.obj"}, "/d")["model"] == os.path.expanduser("~/x.obj")


def test_manifest_paths_are_read_from_its_folder(vol, tmp_path_factory, monkeypatch):
    """Run from another folder: the row's volume and output are the manifest folder's, an
    absolute output stays (with --allow-outside), and a --set path (the command line's) is the current folder's."""
    elsewhere = tmp_path_factory.mktemp("cwd")
    rng = np.random.default_rng(8)
    save_volume(elsewhere / "vol.rgb", rng.integers(0, 256, (8, 8, 8, 3), dtype=np.uint8))
    sub = vol / "sub"
    sub.mkdir()
    os.replace(vol / "vol.rgb", sub / "vol.rgb")
    absolute = tmp_path_factory.mktemp("abs") / "b.png"
    rows = [{"technique": "carve", "size": SIZE, "volume": "vol.rgb", "output": "out/a.png"},
            {"technique": "carve", "size": SIZE, "volume": "vol.rgb", "output": str(absolute)},
            {"technique": "carve", "size": SIZE, "output": "out/c.png"}]
    write_csv(sub / "jobs.csv", rows)
    res = run_batch(elsewhere, str(sub / "jobs.csv"), "--set", "volume=vol.rgb")
    assert res.returncode == 2 and "row 2 (line 3): column 'output'" in res.stderr
    assert "--allow-outside" in res.stderr and not (sub / "out").exists()
    res = run_batch(elsewhere, str(sub / "jobs.csv"), "--set", "volume=vol.rgb",
                    "--allow-outside")        # the absolute output is outside the folder
    assert res.returncode == 0, res.stderr
    assert "3 rendered" in res.stdout
    assert sorted(p.name for p in (sub / "out").iterdir()) == ["a.png", "c.png"]
    assert not (elsewhere / "out").exists()
    monkeypatch.chdir(sub)
    want = reference(sub, "carve", ["--volume", "vol.rgb"], "a.png")
    assert np.array_equal(load_image(sub / "out/a.png"), want)
    assert np.array_equal(load_image(absolute), want)
    monkeypatch.chdir(elsewhere)
    cwd_volume = reference(elsewhere, "carve", ["--volume", "vol.rgb"], "c.png")
    assert np.array_equal(load_image(sub / "out/c.png"), cwd_volume)
    assert not np.array_equal(want, cwd_volume)
    # JSON lines likewise, and the Python API's base= for dict rows
    (sub / "jobs.jsonl").write_text(json.dumps({**rows[0], "output": "j/a.png"}) + "\n")
    assert run_batch(elsewhere, str(sub / "jobs.jsonl")).returncode == 0
    assert np.array_equal(load_image(sub / "j/a.png"), want)
    res = list(B.batch([{**rows[0], "output": "api/a.png"}], base=str(sub)))
    assert [r.status for r in res] == ["ok"]
    assert np.array_equal(load_image(sub / "api/a.png"), want)
