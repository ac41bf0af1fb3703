"""``wgpu-tex batch``: manifests and the shorthand render the same images as single
``render`` calls; reruns skip, --force redoes; bad rows are reported and the others go
on; a killed run leaves only whole files; --jobs 2 and a local Dask cluster agree."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from wgpu_tex.apps import batch as B
from wgpu_tex.apps.cli import main
from wgpu_tex.io import load_image, save_image, save_volume

pytestmark = pytest.mark.gpu

SIZE = "40x32"


def run_batch(cwd, *args, timeout=300):
    return subprocess.run([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def inputs(tmp_path):
    """A small volume and a small sphere map, so rows share a file."""
    rng = np.random.default_rng(5)
    save_volume(tmp_path / "vol.rgb", rng.integers(0, 256, (8, 8, 8, 3), dtype=np.uint8))
    save_image(tmp_path / "env.png", rng.integers(0, 256, (16, 16, 3), dtype=np.uint8))
    return tmp_path


# technique, render options (as a single `render` call takes them), output name
JOBS = [
    ("carve", ["--volume", "vol.rgb", "--rotate", "10,-30,0"], "a.png"),
    ("carve", ["--volume", "vol.rgb", "--wrap", "repeat", "--filter", "nearest"], "b.png"),
    ("mirror", ["--envmap", "env.png", "--lookup", "normal", "--no-light"], "c.png"),
    ("mirror", ["--model", "builtin:tetrahedron", "--envmap", "env.png", "--zoom", "1.3"], "d.png"),
    ("torus", ["--tiles", "2,1", "--background", "0.5,0,0"], "e.png"),
]


def reference(cwd, tech, opts, name):
    """The image a single `render` call writes for the job (cwd: ``cwd``)."""
    (cwd / "ref").mkdir(exist_ok=True)      # render, unlike batch, makes no folders
    assert main(["render", tech, "--size", SIZE, "-o", f"ref/{name}", *opts]) == 0
    return load_image(cwd / "ref" / name)


def as_row(tech, opts, name):
    row, k = {"technique": tech, "size": SIZE, "output": f"out/{name}"}, 0
    while k < len(opts):
        key = opts[k][2:].replace("-", "_")
        if k + 1 < len(opts) and not opts[k + 1].startswith("--"):
            row[key], k = opts[k + 1], k + 2
        else:
            row[key], k = "true", k + 1
    return row


def write_csv(path, rows):
    cols = sorted({c for r in rows for c in r})
    lines = [",".join(cols)] + [",".join(f'"{r.get(c, "")}"' for c in cols) for r in rows]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("kind", ["csv", "jsonl"])
def test_manifest_equals_single_renders(inputs, kind, monkeypatch):
    monkeypatch.chdir(inputs)
    rows = [as_row(*j) for j in JOBS]
    manifest = inputs / f"jobs.{kind}"
    if kind == "csv":
        write_csv(manifest, rows)
    else:
        manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    res = run_batch(inputs, manifest.name)
    assert res.returncode == 0, res.stderr
    assert f"{len(JOBS)} rendered, 0 skipped" in res.stdout
    for tech, opts, name in JOBS:
        got, want = load_image(inputs / "out" / name), reference(inputs, tech, opts, name)
        assert np.array_equal(got, want), name
    # the two carve rows share the volume but not its sampling: they must differ
    assert not np.array_equal(load_image(inputs / "out/a.png"), load_image(inputs / "out/b.png"))


@pytest.mark.slow
def test_rerun_skips_and_force_redoes(inputs):
    write_csv(inputs / "m.csv", [as_row(*j) for j in JOBS[:2]])
    assert run_batch(inputs, "m.csv").returncode == 0
    outs = [inputs / "out" / j[2] for j in JOBS[:2]]
    for p in outs:
        os.utime(p, ns=(10**18, 10**18))
    res = run_batch(inputs, "m.csv")
    assert res.returncode == 0 and "0 rendered, 2 skipped" in res.stdout
    assert all(p.stat().st_mtime_ns == 10**18 for p in outs)
    res = run_batch(inputs, "m.csv", "--force")
    assert res.returncode == 0 and "2 rendered, 0 skipped" in res.stdout
    assert all(p.stat().st_mtime_ns != 10**18 for p in outs)


def test_bad_rows_reported_others_rendered(inputs):
    rows = [as_row(*JOBS[0]),
            {"technique": "carve", "model": "missing.obj", "output": "out/x.png", "size": SIZE},
            {"technique": "mirror", "output": "out/y.png", "size": SIZE, "wrap": "sideways"},
            {"technique": "carve", "output": "out/z.png", "size": SIZE, "frobnicate": "3"},
            as_row(*JOBS[4])]
    write_csv(inputs / "m.csv", rows)
    res = run_batch(inputs, "m.csv")
    assert res.returncode == 1
    err = res.stderr
    # rows are numbered from 1 after the header (line 1)
    assert "m.csv row 2 (line 3): missing.obj" in err and "no such file" in err
    assert "m.csv row 3 (line 4): argument --wrap: invalid choice: 'sideways'" in err
    assert "m.csv row 4 (line 5): unrecognized arguments: --frobnicate=3" in err
    assert "3 of 5 jobs failed" in err
    assert "2 rendered, 0 skipped (output exists), 3 failed" in res.stdout
    assert sorted(p.name for p in (inputs / "out").iterdir()) == ["a.png", "e.png"]


def test_shorthand_views_equal_rotated_renders(inputs, monkeypatch):
    monkeypatch.chdir(inputs)
    res = run_batch(inputs, "carve", "torus", "--models", "builtin:tetrahedron", "--views", "3",
                    "-o", "out/{model}_{technique}_{view}.png", "--set", f"size={SIZE}",
                    "--set", "rotate=20,0,0")
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in (inputs / "out").iterdir())
    # torus makes its own geometry: one job per view, not per model
    assert names == sorted([f"tetrahedron_carve_{v}.png" for v in range(3)]
                           + [f"default_torus_{v}.png" for v in range(3)])
    from wgpu_tex.apps.turntable import turntable_rotations
    for v, rot in enumerate(turntable_rotations((20.0, 0.0, 0.0), 3)):
        r = ",".join(repr(float(a)) for a in rot)
        want = reference(inputs, "carve", ["--model", "builtin:tetrahedron", f"--rotate={r}"],
                         f"c{v}.png")
        assert np.array_equal(load_image(inputs / f"out/tetrahedron_carve_{v}.png"), want)
    # the three views are different pictures
    views = [load_image(inputs / f"out/default_torus_{v}.png") for v in range(3)]
    assert not np.array_equal(views[0], views[1]) and not np.array_equal(views[1], views[2])


def test_a_rerun_removes_what_a_killed_writer_left(tmp_path):
    """A process killed inside io.atomic leaves a hidden temporary or folder probe (its
    marked name: .wgpu_tex-HOST-PID-TOKEN.tmp.png / .probe) next to its output; the next
    batch writing to that folder removes those whose writer is gone, and nothing else."""
    from wgpu_tex.io.atomic import host_tag
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])   # a pid no longer running
    dead.wait()
    mark = f".wgpu_tex-{host_tag()}-{dead.pid}-"
    left = [out / f"{mark}{'a' * 16}.tmp.png", out / f"{mark}{'b' * 16}.probe"]
    keep = [out / ".hidden_notes.txt", out / "notes.probe.txt",
            out / ".torus_0.k2j4x9.tmp.png", out / ".torus_1.q8w1e0.probe"]
    for f in left + keep:
        f.write_bytes(b"partial")
    res = run_batch(tmp_path, "torus", "--views", "2", "-o", "out/{technique}_{view}.png",
                    "--set", f"size={SIZE}")
    assert res.returncode == 0, res.stderr
    assert not any(f.exists() for f in left) and all(f.exists() for f in keep)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "notes.probe.txt", "torus_0.png", "torus_1.png"]


@pytest.mark.slow
def test_killed_run_leaves_whole_files_and_rerun_finishes(tmp_path):
    args = ["carve", "mirror", "--views", "40", "-o", "out/{technique}_{view:02d}.png",
            "--set", "size=160"]
    proc = subprocess.Popen([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", *args],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = tmp_path / "out"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and len([p for p in out.iterdir() if not p.name.startswith(".")]) >= 3:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the batch ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = [p for p in out.iterdir() if not p.name.startswith(".")]
    assert 3 <= len(done) < 80
    for p in done:                       # every output there is a whole image
        assert load_image(p).shape == (160, 160, 4)
    before = {p.name: p.stat().st_mtime_ns for p in done}
    res = run_batch(tmp_path, *args)
    assert res.returncode == 0, res.stderr
    assert f"{80 - len(done)} rendered, {len(done)} skipped" in res.stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{t}_{v:02d}.png" for t in ("carve", "mirror") for v in range(40))  # no temp left
    assert all((out / n).stat().st_mtime_ns == m for n, m in before.items())


def _images(folder):
    return {p.name: load_image(p) for p in sorted(folder.iterdir())}


SHORT = ["carve", "mirror", "torus", "--views", "2", "-o", "{technique}_{view}.png",
         "--set", f"size={SIZE}"]


@pytest.fixture(scope="module")
def local_images(tmp_path_factory):
    """The shorthand's images from one local process, to compare the executors with."""
    cwd = tmp_path_factory.mktemp("local")
    assert run_batch(cwd, *SHORT[:-3], f"one/{SHORT[-3]}", *SHORT[-2:]).returncode == 0
    return _images(cwd / "one")


def _same_as_local(local_images, cwd, name, *extra):
    res = run_batch(cwd, *SHORT[:-3], f"{name}/{SHORT[-3]}", *SHORT[-2:], *extra)
    assert res.returncode == 0, res.stderr
    assert "6 rendered" in res.stdout
    got = _images(cwd / name)
    assert got.keys() == local_images.keys() and len(got) == 6
    assert all(np.array_equal(got[k], local_images[k]) for k in got)


@pytest.mark.slow
def test_two_local_workers_same_images(tmp_path, local_images):
    _same_as_local(local_images, tmp_path, "two", "--jobs", "2")


@pytest.mark.slow
def test_dask_local_cluster_same_images(tmp_path, local_images):
    from helpers import need_module
    need_module("distributed", "pip install 'wgpu-tex[cluster]'")
    _same_as_local(local_images, tmp_path, "sent", "--executor", "dask", "--jobs", "2")
    _same_as_local(local_images, tmp_path, "shared", "--executor", "dask", "--jobs", "2",
                   "--workers-write")


def test_python_api_yields_results(inputs, monkeypatch):
    import wgpu_tex
    monkeypatch.chdir(inputs)
    jobs = [as_row(*JOBS[4]), ["carve", "--size", SIZE, "-o", "out/api.png"],
            {"technique": "nope", "output": "out/n.png"}]
    results = sorted(wgpu_tex.batch(jobs), key=lambda r: r.row)
    assert [r.status for r in results] == ["ok", "ok", "failed"]
    assert "invalid choice: 'nope'" in results[2].error
    assert np.array_equal(load_image(inputs / "out/e.png"), reference(inputs, *JOBS[4]))
    assert [r.status for r in wgpu_tex.batch(jobs[:2])] == ["skipped", "skipped"]


# -- rows to arguments (no GPU) -------------------------------------------------------------
def test_row_to_argv_generic():
    argv = B.row_to_argv({"technique": "carve", "no_light": "yes", "msaa": 1, "rotate": [-30, 0, 5],
                          "volume_size": "4 5 6", "model": "", "explain": False, "output": "o.png"})
    assert argv == ["carve", "--no-light", "--msaa=1", "--rotate=-30,0,5",
                    "--volume-size", "4", "5", "6", "--output=o.png"]
    args = B.parse_job(argv)
    assert args.no_light and args.rotate == (-30.0, 0.0, 5.0) and args.volume_size == [4, 5, 6]
    assert args.model is None and not args.explain
    with pytest.raises(Exception, match="is a flag"):
        B.row_to_argv({"technique": "carve", "no_light": "maybe"})
    # --set columns are every row's defaults; a row's own value wins, an empty cell is none
    jobs = B._rows_to_jobs([(1, "r1", {"technique": "mirror", "size": "", "zoom": "2"}),
                            (2, "r2", {"technique": "torus", "size": "16"}),
                            (3, "r3", "not a JSON object: ...")],
                           {"size": "24", "zoom": "1.5", "output": "o{row}.png"})
    args = [B.parse_job(j.argv) for j in jobs[:2]]
    assert [(a.size, a.zoom, a.output) for a in args] == [((24, 24), 2.0, "o1.png"),
                                                          ((16, 16), 1.5, "o2.png")]
    assert jobs[2].error == "not a JSON object: ..." and jobs[2].where == "r3"
    extra = B._rows_to_jobs([(1, "r1", {"technique": "carve", None: ["x"]})], {})
    assert extra[0].error.startswith("more cells than columns: ['x']")


def test_jobs_share_one_texture_upload_and_mesh_load(inputs, monkeypatch):
    from wgpu_tex.gpu.renderer import default_renderer
    monkeypatch.chdir(inputs)
    rows = [{"technique": "carve", "volume": "vol.rgb", "model": "builtin:tetrahedron",
             "size": SIZE, "rotate": f"0,{a},0", "output": f"share/{a}.png"} for a in (0, 40, 80)]
    list(B.batch(rows[:1]))                  # pipelines and the mesh made here
    r = default_renderer()
    before, loads = dict(r.counters), B._mesh.cache_info().misses
    results = list(B.batch(rows[1:]))
    assert [x.status for x in results] == ["ok", "ok"]
    assert r.counters["texture_uploads"] == before.get("texture_uploads", 0)   # shared
    assert r.counters.get("pipelines_created", 0) == before.get("pipelines_created", 0)
    assert B._mesh.cache_info().misses == loads
    os.utime(inputs / "vol.rgb", ns=(10**18, 10**18))   # a changed file is read again
    list(B.batch([dict(rows[0], output="share/again.png")]))
    assert r.counters["texture_uploads"] == before.get("texture_uploads", 0) + 1


def test_rows_take_the_extra_outputs_and_skip_only_when_all_exist(inputs):
    rows = [{"technique": "carve", "size": "32", "msaa": "1", "output": "out/t.png", "transparent": "true",
             "depth": "out/t_depth.npy", "view": "30,10"}]
    (inputs / "x.jsonl").write_text(json.dumps(rows[0]) + "\n")
    res = run_batch(inputs, "x.jsonl")
    assert res.returncode == 0, res.stderr
    img, depth = load_image(inputs / "out/t.png"), np.load(inputs / "out/t_depth.npy")
    assert np.array_equal(np.isinf(depth), img[..., 3] == 0)      # alpha 0 exactly where empty
    (inputs / "out/t_depth.npy").unlink()                          # one output missing: redone
    res = run_batch(inputs, "x.jsonl")
    assert res.returncode == 0 and "1 rendered, 0 skipped" in res.stdout
    assert (inputs / "out/t_depth.npy").is_file()
