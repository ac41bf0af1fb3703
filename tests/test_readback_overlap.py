"""Frames submitted before the last one's pixels are read (``Renderer.render_submit``, the
batch's jobs in flight): each frame in flight has its own readback buffer, pending frames
collected in any order give exactly what ``render()`` gives, and a batch with frames in
flight writes what single renders write."""
import numpy as np
import pytest

from test_batch import SIZE
from wgpu_tex.apps import batch as B
from wgpu_tex.apps.cli import main

pytestmark = pytest.mark.gpu

ROTATIONS = ((0.0, 0.0, 0.0), (30.0, -40.0, 0.0), (0.0, 90.0, 10.0))


def _scenes(technique):
    """One object (as a batch reuses it) and a scene maker turning it to a rotation."""
    from wgpu_tex import make_object, make_scene
    obj = make_object(technique)

    def turned(rot, msaa=4):
        obj.rotation = rot
        return make_scene([obj], size=48, msaa=msaa)
    return turned


@pytest.mark.parametrize("technique", ["carve", "torus"])
def test_pending_frames_collected_out_of_order_match_render(gpu, technique):
    """One object turned between submits (its uniform rewritten while the earlier frame
    is in flight), the frames collected last first: each image is the one ``render()``
    of that rotation gives, and the three differ (a shared buffer or uniform would not)."""
    from wgpu_tex.gpu.renderer import Renderer
    turned = _scenes(technique)
    r = Renderer(gpu)
    want = [r.render(turned(rot)) for rot in ROTATIONS]
    assert not np.array_equal(want[0], want[1]) and not np.array_equal(want[1], want[2])
    pending = [r.render_submit(turned(rot)) for rot in ROTATIONS]
    assert not any(p.done for p in pending)
    got = {k: pending[k].result() for k in (2, 0, 1)}
    for k in range(3):
        assert np.array_equal(got[k], want[k]), f"rotation {ROTATIONS[k]}"
        assert pending[k].result() is got[k]         # collected once
    fresh = Renderer(gpu).render(turned(ROTATIONS[1]))   # and a new renderer agrees
    assert np.array_equal(fresh, want[1])


def test_frames_in_flight_never_share_a_readback_buffer(gpu):
    from wgpu_tex.gpu.renderer import Renderer
    turned = _scenes("carve")
    r = Renderer(gpu)
    for rot in ROTATIONS:                      # one frame at a time: one buffer, reused
        r.render(turned(rot, msaa=1))
    assert r.counters["readback_buffers_created"] == 1
    pending = [r.render_submit(turned(rot, msaa=1)) for rot in ROTATIONS]
    buffers = [p._run.readbacks[0][0] for p in pending]
    assert len({id(b) for b in buffers}) == 3
    assert r.counters["readback_buffers_created"] == 3
    for p in pending:
        p.result()
    again = r.render_submit(turned(ROTATIONS[0], msaa=1))     # given back: taken again
    assert any(again._run.readbacks[0][0] is b for b in buffers)
    again.result()
    assert r.counters["readback_buffers_created"] == 3


def test_outputs_of_frames_in_flight_match_render_outputs(gpu):
    """Colour, coverage, depth and normals (two readbacks and host passes per frame) of
    frames in flight, against ``render_outputs`` one at a time."""
    from wgpu_tex.gpu.renderer import Renderer
    names = ("color", "coverage", "depth", "normal")
    turned = _scenes("carve")
    r = Renderer(gpu)
    want = [r.render_outputs(turned(rot), names) for rot in ROTATIONS[:2]]
    pending = [r.render_outputs_submit(turned(rot), names) for rot in ROTATIONS[:2]]
    got = [pending[1].result(), pending[0].result()][::-1]
    for w, g in zip(want, got):
        assert set(g) == set(names)
        for n in names:
            assert np.array_equal(w[n], g[n]), n
    assert not np.array_equal(want[0]["depth"], want[1]["depth"])


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_batch_in_flight_writes_what_single_renders_write(tmp_path, monkeypatch, depth):
    """Jobs with extra outputs (the depth image and the --float frame: a second frame in
    flight per job) through the batch with ``depth`` frames in flight, against the
    single ``render`` command's files."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(B, "IN_FLIGHT", depth)
    jobs = [("carve", f"--rotate={','.join(map(str, rot))}", k) for k, rot in enumerate(ROTATIONS)]
    jobs.append(("torus", "--rotate=10,20,0", 3))
    extra = lambda d, k: ["--depth", f"{d}/d{k}.npy", "--float", f"{d}/f{k}.npy", "--msaa", "1"]
    rows = [[t, "--size", SIZE, rot, "-o", f"out/{k}.png", *extra("out", k)] for t, rot, k in jobs]
    assert [r.status for r in B.batch(rows)] == ["ok"] * len(jobs)
    (tmp_path / "ref").mkdir()
    from wgpu_tex.io import load_image
    for t, rot, k in jobs:
        assert main(["render", t, "--size", SIZE, rot, "-o", f"ref/{k}.png", *extra("ref", k)]) == 0
        assert np.array_equal(load_image(tmp_path / "out" / f"{k}.png"),
                              load_image(tmp_path / "ref" / f"{k}.png")), k
        for f in (f"d{k}.npy", f"f{k}.npy"):
            assert np.array_equal(np.load(tmp_path / "out" / f), np.load(tmp_path / "ref" / f)), f
    assert not np.array_equal(np.load(tmp_path / "out" / "d0.npy"), np.load(tmp_path / "out" / "d1.npy"))
