"""Issue 30: the batch's memory is bounded by bytes, not by the number of models: the object
cache (wgpu_tex.apps.object_cache) keeps the least recently used objects within its
budget, counting an array shared by several objects once; models and textures are kept
only while an object holds them; a batch over more models than fit keeps at most one
model beyond the budget, and what it evicts is freed."""
import gc
import weakref

import numpy as np
import pytest
import trimesh

from wgpu_tex.apps import batch as B
from wgpu_tex.apps.object_cache import GPU_COPIES, ByteLRU, WeakMemo, resources_of
from wgpu_tex.scene.mesh import Mesh


class Holder:
    def __init__(self, mesh=None, texture=None):
        self.mesh, self.texture = mesh, texture


def _mesh(n_vertices: int) -> Mesh:
    tris = np.array([[0, 1, 2]] * 1, np.int64)
    pos = np.zeros((n_vertices, 3))
    pos[:3] = np.eye(3)
    return Mesh(pos, tris)


def _bytes(mesh: Mesh) -> int:
    return GPU_COPIES * (mesh.positions.nbytes + mesh.triangles.nbytes)


def test_byte_lru_evicts_the_oldest_past_the_budget_and_counts_shared_arrays_once():
    a, b, c = _mesh(1000), _mesh(1000), _mesh(1000)
    size = _bytes(a)
    cache = ByteLRU(2 * size)
    cache.put("a", "A", resources_of([Holder(a)]))
    cache.put("a2", "A2", resources_of([Holder(a), Holder(a)]))    # the same mesh: no bytes
    assert cache.total == size and len(cache.entries) == 2
    cache.put("b", "B", resources_of([Holder(b)]))
    assert cache.total == 2 * size and list(cache.entries) == ["a", "a2", "b"]
    assert cache.get("a") == "A"                       # now the most recent
    cache.put("c", "C", resources_of([Holder(c)]))     # 3 sizes: the oldest (a2, then b) go
    assert list(cache.entries) == ["a", "c"] and cache.total == 2 * size
    assert cache.get("b") is None and cache.evictions == 2
    big = _mesh(100_000)
    cache.put("big", "BIG", resources_of([Holder(big)]))   # alone over the budget: kept
    assert list(cache.entries) == ["big"] and cache.total == _bytes(big)
    cache.clear()
    assert cache.total == 0 and not cache.entries


def test_weak_memo_shares_a_result_while_it_lives_and_loads_again_after():
    calls = []

    @WeakMemo
    def load(name):
        calls.append(name)
        return _mesh(10)

    first = load("x")
    assert load("x") is first and calls == ["x"]
    assert load.cache_info().misses == 1 and load.cache_info().hits == 1
    ref = weakref.ref(first)
    del first
    gc.collect()
    assert ref() is None and load.cache_info().currsize == 0
    load("x")
    assert calls == ["x", "x"]


def _ply(path, subdivisions: int, shift: float):
    m = trimesh.creation.icosphere(subdivisions)
    m.vertices += shift
    m.export(path)
    return len(m.faces)


@pytest.mark.gpu
def test_a_batch_over_more_models_than_fit_stays_within_its_budget(tmp_path, monkeypatch, gpu):
    monkeypatch.chdir(tmp_path)
    names = [f"m{k}.ply" for k in range(4)]
    for k, name in enumerate(names):
        _ply(tmp_path / name, 2 + (k % 2), 0.1 * k)
    meshes = {}
    load = B._mesh._fn

    def spy(spec, *rest):                     # the loaded meshes, weakly
        got = load(spec, *rest)
        meshes[spec] = weakref.ref(got)
        return got
    monkeypatch.setattr(B._mesh, "_fn", spy)
    one_model = GPU_COPIES * (642 * 24 + 1280 * 24)     # icosphere(3): 642 vertices, 1280 faces
    monkeypatch.setenv("WGPU_TEX_BATCH_CACHE", str(one_model + 1))
    B.object_cache.clear()
    rows = [["carve", "--model", name, "--size", "32", "--msaa", "1", "--rotate", f"0,{a},0",
             "-o", f"out/{k}_{a}.png"] for k, name in enumerate(names) for a in (0, 90)]
    results = list(B.batch(rows))
    assert [r.status for r in results] == ["ok"] * len(rows)
    assert B.object_cache.total <= one_model + 1
    assert len(B.object_cache.entries) <= 2
    assert sorted(meshes) == names            # each model loaded once (two jobs each)
    gc.collect()
    alive = [name for name, ref in meshes.items() if ref() is not None]
    assert alive and set(alive) <= set(names[-2:])   # the evicted models are freed
    # the same images as a batch that keeps everything
    monkeypatch.setenv("WGPU_TEX_BATCH_CACHE", "1G")
    B.object_cache.clear()
    again = [[*r[:-1], r[-1].replace("out/", "all/")] for r in rows]
    assert [r.status for r in B.batch(again)] == ["ok"] * len(rows)
    from wgpu_tex.io import load_image
    for r, s in zip(rows, again):
        assert np.array_equal(load_image(tmp_path / r[-1]), load_image(tmp_path / s[-1]))
