"""Big draws cut into submits (``Renderer.draw_chunk``) give the same pixels as one draw,
and the command line's heap policy (``wgpu_tex.apps.heap``) gives freed blocks back."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from wgpu_tex.scene import geometry
from wgpu_tex.scene.mesh import Mesh

OUTPUTS = ("color", "depth", "normal", "ids")


def _scene(technique, msaa, n=60, size=96):
    from wgpu_tex.api import make_object
    from wgpu_tex.scene.objects import Scene
    grid = geometry.torus_grid(1.0, 0.3, n, n)           # 2 n^2 faces
    mesh = Mesh(grid.positions, grid.triangles, name="torus")
    obj = make_object(technique, mesh, rotate=(35.0, 20.0, 0.0))
    return Scene(objects=[obj], size=(size, size), msaa=msaa)


@pytest.mark.parametrize("technique", ["carve", "mirror"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_a_draw_cut_into_submits_gives_the_same_pixels(gpu, technique, msaa):
    from wgpu_tex.gpu.renderer import Renderer
    scene = _scene(technique, msaa)
    faces = scene.objects[0].mesh.n_triangles                  # 7,200
    whole, cut = Renderer(gpu, draw_chunk=None), Renderer(gpu, draw_chunk=1000)
    a = whole.render_outputs(scene, OUTPUTS)
    b = cut.render_outputs(scene, OUTPUTS)
    pieces = -(-faces // 1000)
    # the colour draw, the aux draw (depth, normals) and the ids draw, each in 8 pieces
    assert cut.counters["draw_chunks"] == 3 * pieces
    assert cut.counters["draw_submits"] == 3 * (pieces - 1)
    assert whole.counters["draw_chunks"] == whole.counters["draw_submits"] == 0
    assert (a["color"][..., 3] > 0).mean() > 0.2             # the model fills the frame
    for name in OUTPUTS:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape
        assert a[name].tobytes() == b[name].tobytes(), name


def test_draw_chunk_follows_the_adapter_and_refuses_nonsense(gpu):
    from wgpu_tex.gpu import renderer as gpu_renderer
    r = gpu_renderer.Renderer(gpu)
    software = gpu.adapter_type.upper() == "CPU"
    assert r.draw_chunk == (gpu_renderer.SOFTWARE_DRAW_CHUNK if software else None)
    if os.environ.get("CI"):
        assert r.draw_chunk == gpu_renderer.SOFTWARE_DRAW_CHUNK    # lavapipe cuts
    assert gpu_renderer.Renderer(gpu, draw_chunk=5).draw_chunk == 5
    for bad in (0, -3):
        with pytest.raises(ValueError, match="draw_chunk"):
            gpu_renderer.Renderer(gpu, draw_chunk=bad)


def test_the_draw_chunk_variable_overrides_auto(gpu, monkeypatch):
    from wgpu_tex.errors import BadInputError
    from wgpu_tex.gpu import renderer as gpu_renderer
    monkeypatch.setenv(gpu_renderer.DRAW_CHUNK_ENV, "5000")
    assert gpu_renderer.Renderer(gpu).draw_chunk == 5000
    assert gpu_renderer.Renderer(gpu, draw_chunk=7).draw_chunk == 7     # an argument wins
    monkeypatch.setenv(gpu_renderer.DRAW_CHUNK_ENV, "0")
    assert gpu_renderer.Renderer(gpu).draw_chunk is None               # never cut
    for bad, says in (("lots", "a number of triangles"), ("-2", "0 or more")):
        monkeypatch.setenv(gpu_renderer.DRAW_CHUNK_ENV, bad)
        with pytest.raises(BadInputError, match=says):
            gpu_renderer.Renderer(gpu)


def test_a_draw_is_cut_into_at_most_max_draw_pieces(gpu):
    from wgpu_tex.gpu import executor
    from wgpu_tex.gpu.renderer import Renderer
    scene = _scene("carve", 1)                                   # 7,200 faces
    whole = Renderer(gpu, draw_chunk=None).render(scene)
    r = Renderer(gpu, draw_chunk=100)                            # 72 pieces asked for
    assert r.render(scene).tobytes() == whole.tobytes()
    assert r.counters["draw_chunks"] == executor.MAX_DRAW_PIECES  # 16 of 450
    assert r.counters["draw_submits"] == executor.MAX_DRAW_PIECES - 1


def test_a_draw_no_bigger_than_a_chunk_is_one_submit(gpu):
    from wgpu_tex.gpu.renderer import Renderer
    scene = _scene("carve", 1, n=20)                             # 800 faces
    r = Renderer(gpu, draw_chunk=800)
    r.render(scene)
    assert r.counters["draw_chunks"] == r.counters["draw_submits"] == 0


# -- the heap policy ----------------------------------------------------------------
# a child that frees a 24 MiB block (glibc's own policy then raises its threshold to 24 MiB,
# and trims a heap only when 48 MiB are free at its top), then makes, touches and frees an
# 8 MiB one: its RSS while it lives and after its free, less before
PROBE = """
import sys
import numpy as np
from wgpu_tex.apps import heap
def rss():
    for line in open('/proc/self/status'):
        if line.startswith('VmRSS'):
            return int(line.split()[1]) / 1024.0
set_to = heap.map_big_blocks() if sys.argv[1] == 'policy' else 0
big = np.ones(24 << 17); del big           # 24 MiB, mapped on its own, freed
before = rss()
block = np.ones(8 << 17)                    # 8 MiB, touched
during = rss()
del block
print(set_to, during - before, rss() - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_the_heap_policy_gives_a_freed_block_back():
    def probe(mode, env=None):
        out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True,
                             text=True, check=True, env={**os.environ, **(env or {})})
        set_to, grew, kept = out.stdout.split()
        return int(set_to), float(grew), float(kept)
    from wgpu_tex.apps import heap
    set_to, grew, kept = probe("policy")
    assert set_to == heap.LOADING_THRESHOLD and grew > 7.5 and kept < 1.0
    # turned off: nothing set. (glibc's own policy then serves the 8 MiB block from the
    # heap, which keeps it: 7.9 MiB kept here, but the kernel may reclaim idle pages of a
    # process, so that is not asserted)
    set_to, _, _ = probe("policy", {heap.THRESHOLD_ENV: "0"})
    assert set_to == 0


@pytest.mark.parametrize("bad", ["lots", "-5"])
def test_a_bad_threshold_is_one_line_and_status_2(bad):
    env = {**os.environ, "WGPU_TEX_MAP_THRESHOLD": bad}
    out = subprocess.run([sys.executable, "-m", "wgpu_tex", "info"], capture_output=True,
                         text=True, env=env)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "wgpu-tex: error: WGPU_TEX_MAP_THRESHOLD must be a number of bytes (0: glibc's own "
        f"policy), not '{bad}'"]


PHASES = """
from wgpu_tex.apps import heap
print(heap.models_loaded(), heap.map_big_blocks(), heap.models_loaded(), heap.models_loaded(),
      heap.map_big_blocks(), heap.many_jobs(), heap.models_loaded())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_the_threshold_rises_once_the_models_are_loaded():
    from wgpu_tex.apps import heap
    out = subprocess.run([sys.executable, "-c", PHASES], capture_output=True, text=True,
                         check=True).stdout.split()
    # nothing set before the policy; the loading threshold; the drawing one, once; a
    # batch's settled policy, which later loads leave alone
    L, D = heap.LOADING_THRESHOLD, heap.DRAWING_THRESHOLD
    assert list(map(int, out)) == [0, L, D, 0, L, D, 0]


def test_the_command_line_calls_models_loaded_after_loading(monkeypatch):
    from wgpu_tex.apps import cli, heap, options
    calls = []
    monkeypatch.setattr(heap, "models_loaded", lambda: calls.append("loaded") or 0)
    args = cli.build_parser().parse_args(["render", "carve", "-o", "x.png"])
    objs = options.objects_from_args(args, "carve")
    assert objs and calls == ["loaded"]


def test_only_an_objects_first_frame_is_cut(gpu):
    from wgpu_tex.gpu.renderer import Renderer
    scene = _scene("carve", 4)
    whole = Renderer(gpu, draw_chunk=None).render(scene)
    r = Renderer(gpu, draw_chunk=1000)
    first = r.render(scene)
    cut = r.counters["draw_chunks"]
    assert cut == 8
    scene.objects[0].rotation = (35.0, 50.0, 0.0)
    again = r.render(scene)                                      # drawn whole
    assert r.counters["draw_chunks"] == cut
    assert first.tobytes() == whole.tobytes()
    other = Renderer(gpu, draw_chunk=None).render(scene)
    assert again.tobytes() == other.tobytes()
    # a new object (the same mesh) has a first frame of its own
    from wgpu_tex.api import make_object
    from wgpu_tex.scene.objects import Scene
    obj = make_object("carve", scene.objects[0].mesh)
    r.render(Scene(objects=[obj], size=scene.size, msaa=4))
    assert r.counters["draw_chunks"] == 2 * cut
