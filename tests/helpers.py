"""Small test helpers: simple meshes and a clamp-to-edge trilinear sampler (the shared
``wgpu_tex.truth.sampling`` one, in the volume's own units)."""
import importlib
import os

import numpy as np
import pytest

from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.truth.sampling import sample


def cube_mesh(h=1.0, center=(0.0, 0.0, 0.0)) -> Mesh:
    c = np.array(center, dtype=np.float64)
    v = np.array([[x, y, z] for z in (-h, h) for y in (-h, h) for x in (-h, h)], float) + c
    # vertex index = x + 2y + 4z (bits); faces wound counter-clockwise seen from outside
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = []
    for a, b, cc, d in quads:
        tris += [(a, b, cc), (a, cc, d)]
    return Mesh(v, np.array(tris), name="cube")


def sample_clamp_linear(vol: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """Trilinear sample of a (Z, Y, X, C) volume at tc (..., 3) = (u, v, w), clamp-to-edge,
    in the volume's own units (0..255 for uint8): ``wgpu_tex.truth.sampling.sample``."""
    return sample(vol, tc, "linear", "clamp")


def need_module(module: str, why: str = "the test extra installs it"):
    """Import ``module`` for a test: in CI a missing one fails the test (the test extra
    installs it), elsewhere the test is skipped saying so."""
    try:
        return importlib.import_module(module)
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail(f"CI: {module} is missing ({why})")
        pytest.skip(f"{module} not installed ({why})")


def frame_after_key(canvas, key: str) -> np.ndarray:
    """The jupyter_rfb canvas's next frame after ``key`` is pressed, drawn as in a kernel
    (jupyter_rfb's get_frame on the event loop, the bitmap downloaded asynchronously)."""
    import asyncio
    before = canvas.snapshot().data

    async def next_frame():
        canvas.handle_event({"event_type": "key_down", "key": key, "modifiers": [],
                             "time_stamp": 0.0})
        canvas.get_frame()
        for _ in range(3000):            # a guard, not a timing: the download lands first
            if canvas.snapshot().data is not before:
                return np.asarray(canvas.snapshot().data)
            await asyncio.sleep(0.01)
        raise AssertionError("no frame was presented")
    return asyncio.run(next_frame())
