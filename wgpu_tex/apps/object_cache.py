"""The batch's per-process memory of what its jobs load: scene objects kept by bytes, not by
count, and the models and textures they share kept only while an object holds them.

- :class:`ByteLRU`: entries (a job's scene objects) in least-recently-used order, each
  with the resources it holds (meshes, textures). Each numpy array of a resource is
  counted once, however many entries (or texture copies) share it, ``GPU_COPIES`` (3)
  times over: the GPU's copy of it (host memory on lavapipe) and the allocator's slack. Past the budget the oldest entries go, down to the
  newest one, which stays whatever its size (the job needs it). So what the cache keeps
  alive is at most ``max(budget, the largest single model)``, whatever the number of models;
  after an eviction the heap's free pages go back to the system (:func:`give_back_memory`).
- :class:`WeakMemo`: one load per argument tuple while its result lives (a weak
  reference): two objects of one model share one Mesh (and one GPU upload) while either is
  cached, and nothing is kept after the last of them is dropped.

The budget: ``WGPU_TEX_BATCH_CACHE`` (bytes, or with a K/M/G suffix), default
``DEFAULT_BUDGET`` (512 MiB).
"""
from __future__ import annotations

import collections
import weakref

import numpy as np


DEFAULT_BUDGET = 512 << 20
# bytes of RSS per byte of a resource's host arrays: the arrays, the GPU's copy of them
# (host memory on lavapipe) and the allocator's slack; measured 2.8 on lavapipe (a batch
# over 0.4 M-triangle models: 40 MiB of RSS each for 14.4 MiB of arrays)
GPU_COPIES = 3


def budget() -> int:
    """The cache's byte budget (``WGPU_TEX_BATCH_CACHE``, default ``DEFAULT_BUDGET``)."""
    from wgpu_tex.io.limits import env_bytes
    return env_bytes("WGPU_TEX_BATCH_CACHE", DEFAULT_BUDGET)


def arrays_of(resource) -> list:
    """The numpy arrays a mesh or texture holds (its direct attributes)."""
    return [v for v in vars(resource).values() if isinstance(v, np.ndarray)]


def resource_bytes(resource) -> int:
    """The bytes a mesh or texture keeps alive: its arrays, ``GPU_COPIES`` times over."""
    return GPU_COPIES * sum(int(a.nbytes) for a in arrays_of(resource))


def resources_of(objects) -> list:
    """The distinct meshes and textures of scene objects (``.mesh``, ``.texture``)."""
    out, seen = [], set()
    for obj in objects:
        for res in (getattr(obj, "mesh", None), getattr(obj, "texture", None)):
            if res is not None and id(res) not in seen:
                seen.add(id(res))
                out.append(res)
    return out


class ByteLRU:
    """Least-recently-used entries bounded by the bytes of the resources they hold
    (``budget``: a number, or a callable read at every insertion)."""

    def __init__(self, budget_bytes=budget):
        self.entries: collections.OrderedDict = collections.OrderedDict()
        self._budget = budget_bytes
        self._held: dict = {}        # id(array) -> [array, entries holding it, bytes]
        self._of: dict = {}          # key -> the ids of its resources' arrays
        self.total = 0               # bytes of the distinct arrays held
        self.evictions = 0

    def limit(self) -> int:
        return int(self._budget() if callable(self._budget) else self._budget)

    def get(self, key):
        """The entry's value (now the most recently used), or None."""
        hit = self.entries.get(key)
        if hit is not None:
            self.entries.move_to_end(key)
        return hit

    def put(self, key, value, resources=()) -> None:
        """Keep ``value`` under ``key``, holding ``resources``; then drop the oldest
        entries while the bytes held exceed the budget (never the new one)."""
        if key in self.entries:
            self._drop(key)
        self.entries[key] = value
        ids = []
        for arr in {id(a): a for res in resources for a in arrays_of(res)}.values():
            slot = self._held.get(id(arr))
            if slot is None:
                slot = self._held[id(arr)] = [arr, 0, GPU_COPIES * int(arr.nbytes)]
                self.total += slot[2]
            slot[1] += 1
            ids.append(id(arr))
        self._of[key] = ids
        limit = self.limit()
        dropped = False
        while self.total > limit and len(self.entries) > 1:
            self._drop(next(iter(self.entries)))
            self.evictions += 1
            dropped = True
        if dropped:
            give_back_memory()

    def _drop(self, key) -> None:
        del self.entries[key]
        for rid in self._of.pop(key, ()):
            slot = self._held[rid]
            slot[1] -= 1
            if slot[1] == 0:
                self.total -= slot[2]
                del self._held[rid]

    def clear(self) -> None:
        self.entries.clear()
        self._held.clear()
        self._of.clear()
        self.total = 0


def give_back_memory() -> None:
    """Hand the heap's free pages back to the system (glibc's ``malloc_trim``; nothing
    elsewhere): a model's arrays of a few MiB live in the heap, not in pages of their own,
    and without it the freed models' pages stay counted in the process's RSS."""
    global _trim
    if _trim is None:
        try:
            import ctypes
            _trim = ctypes.CDLL("libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _trim = False
    if _trim:
        _trim(0)


_trim = None


CacheInfo = collections.namedtuple("CacheInfo", "hits misses maxsize currsize")


class WeakMemo:
    """``fn`` memoised by its (hashable) arguments while each result lives elsewhere; a
    result that cannot be weakly referenced is not kept. ``cache_info``/``cache_clear`` as
    functools.lru_cache has them."""

    def __init__(self, fn):
        self._fn = fn
        self._map: dict = {}
        self.hits = self.misses = 0
        self.__wrapped__ = fn
        self.__doc__ = fn.__doc__

    def __call__(self, *args):
        ref = self._map.get(args)
        value = ref() if ref is not None else None
        if value is not None:
            self.hits += 1
            return value
        self.misses += 1
        value = self._fn(*args)
        try:
            self._map[args] = weakref.ref(value, lambda _r, k=args: self._forget(k, _r))
        except TypeError:
            pass
        return value

    def _forget(self, key, ref) -> None:
        if self._map.get(key) is ref:
            del self._map[key]

    def cache_info(self) -> CacheInfo:
        return CacheInfo(self.hits, self.misses, None, len(self._map))

    def cache_clear(self) -> None:
        self._map.clear()
        self.hits = self.misses = 0
